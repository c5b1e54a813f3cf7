"""W3: `springwing sweep FILE --out X.zarr` end to end, as a ratio of the in-process rate.

For each grid (non-dimensional series `N x K_hat x gamma` over the W2 box, and dimensional series
`I x k x motor amplitude x frequency` over the W1 box), the benchmark first times the chunk
function in its own process (`jit(vmap(solve_point))` on `chunk_size` points, warm), called on
every full chunk of the grid one after another: points over the summed time is the in-process
rate (`in_process_rate`; rounds up to 10 took the median of a few chunks, which reads above the
grid's mean). Beside it, the sweep's own two-stream loop in process (nothing stored). It then
runs the real CLI as a subprocess, and reports

- the end-to-end rate `points / wall` (interpreter start, imports, loading the exported
  function and its compilation, every chunk, the final Dataset) over the in-process rate;
- the same with the start-up apart: the rate between the first and the last chunk stored
  (from the CLI's summary line), over the in-process rate;
- both also against the two-stream loop in process: what the CLI and the stores cost;
- the start-up itself (to the first chunk stored) and the finishing after the last chunk;
- the sweep process's peak RSS (`getrusage(RUSAGE_CHILDREN)` of a small wrapper, exact).

The in-process rate is measured right before each subprocess, in the same run, so the ratio
holds on a shared, noisy machine where absolute rates do not. The compilation cache is a
temporary folder: the smallest sweep fills it (the cold run), then every size runs warm.

`SPRINGWING_W3_LARGE=1` adds a 1e7-point non-dimensional sweep and the memory-only check;
`SPRINGWING_W3_MEMORY=1` adds the memory-only check alone. It runs the real CLI, work store and
block-by-block final Zarr store with the solver replaced by a stand-in that returns at once
(1e8 real points take hours on 2 cores): a 1e5-point sweep whole (finalisation included), and
a 1e8-point sweep whose first `MEMORY_CHUNKS` chunks are solved, stored and written into the
full-size final store before the stand-in stops the run with SIGINT (exit 130, chunks kept),
as a user's Ctrl-C would. Everything grid-sized that a sweep sets up (the chunk list, the
final store's layout and block table, the work store) is set up at the full 1e8 size; writing
all 1e8 points would need about 12 GB of disk twice, so the finalisation's last rename is
measured at 1e5 only. Peak memory must stay flat in the grid size because nothing grid-sized
is ever held in memory.

Targets: end to end >= 80% of the in-process rate at 1e5 and 1e6 points (start-up apart at
1e5, included at 1e6); peak RSS flat (<= 1.25x from the smallest to the largest sweep, and
from the stand-in's 1e5 to its 1e8 points).

The start-up has a floor no sweep code can remove: a fresh interpreter importing JAX
(`python -c "import jax"`, timed in the same run, median of 3). Even with every other second
of start-up gone and the chunks running at the in-process rate, a sweep of `n` points cannot
beat `(n / rate) / (n / rate + floor)` of the in-process rate; each 1e6-point target line
reports that bound next to the ratio measured. It reports a second, tighter one from the load
floor: a fresh interpreter that imports JAX and runs the sweep's exported chunk program once
from the warm persistent cache, with no package, sweep file or store (`load_floor`, median of
3). Any process that computes a chunk without compiling it pays that much first.
"""

import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import textwrap
import threading
import time
import tomllib
from pathlib import Path

import jax

from ._harness import row, target

NAME = "W3"
SIZES = {100: (5, 5, 4), 1_000: (10, 10, 10), 100_000: (50, 100, 20),
         1_000_000: (100, 100, 100), 10_000_000: (250, 200, 200),
         100_000_000: (500, 500, 400)}
DIMENSIONAL_SIZES = {100: (1, 1, 10, 10), 1_000: (1, 10, 10, 10),
                     100_000: (10, 10, 10, 100), 1_000_000: (10, 10, 100, 100)}
QUICK_SIZES = (100, 1_000)
RATIO_SIZES = (100_000, 1_000_000)
QUICK_CHUNK = 512

_WRAPPER = textwrap.dedent("""
    import json, resource, subprocess, sys, time
    t0 = time.perf_counter()
    p = subprocess.run(sys.argv[1:], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    print(json.dumps(dict(rc=p.returncode, wall_s=wall, maxrss_kib=r.ru_maxrss,
                          cpu_s=r.ru_utime + r.ru_stime, stderr=p.stderr[-4000:])))
""")

# The CLI with the solver replaced by a stand-in (memory-only check): same store, same final
# Dataset, same number and size of chunks; the values are the chunk's first parameter. With
# SPRINGWING_W3_STOP_AFTER=K it interrupts itself (SIGINT) after dispatching K chunks.
MEMORY_CHUNKS = 64
_STANDIN = textwrap.dedent("""
    import os, signal, sys
    import numpy as np
    from springwing_jax.sweep import _chunks

    STOP = int(os.environ.get("SPRINGWING_W3_STOP_AFTER", "0"))
    calls = [0]

    def standin(analysis, model, form, solver_items, chunk_size):
        names = _chunks.variables(analysis, model, form)
        def run(values):
            calls[0] += 1
            if STOP and calls[0] == STOP + 1:
                signal.raise_signal(signal.SIGINT)
            x = next(iter(values.values()))
            return {n: np.asarray(x, dtype=o.dtype) for n, o in names.items()}
        return run

    _chunks.compiled_chunk = standin
    _chunks.prepare = lambda spec: (lambda: None)  # nothing to lower or load
    from springwing_jax.cli import main
    main(sys.argv[1:])
""")

_SUMMARY = re.compile(r"wall time ([\d.]+) s \(first chunk stored after ([\d.]+) s, "
                      r"all after ([\d.]+) s\)")


class SweepFailed(RuntimeError):
    pass


def nondimensional_toml(n_n, n_k, n_g):
    """A non-dimensional series sweep file over the W2 box, `n_n x n_k x n_g` points."""
    return textwrap.dedent(f"""\
        model = "series"
        form = "nondimensional"

        [grid]
        weis_fogh = {{ geomspace = [0.5, 10, {n_n}] }}
        reduced_stiffness = {{ linspace = [0.3, 3, {n_k}] }}
        loss = {{ linspace = [0.0, 0.5, {n_g}] }}
        """)


def sweep_toml(n, form, chunk_size=None):
    if form == "nondimensional":
        text = nondimensional_toml(*SIZES[n])
    else:
        n_i, n_k, n_a, n_f = DIMENSIONAL_SIZES[n]
        text = textwrap.dedent(f"""\
            model = "series"
            form = "dimensional"

            [grid]
            inertia = {{ geomspace = [7.0e-3, 23.0e-3, {n_i}] }}
            stiffness = {{ linspace = [0.163, 0.632, {n_k}] }}
            drag = 1.07e-3
            loss = 0.1
            motor_amplitude = {{ linspace = [10, 65, {n_a}] }}
            frequency = {{ linspace = [0.5, 3.9, {n_f}] }}
            """)
    if chunk_size:
        text += f"\n[output]\nchunk_size = {chunk_size}\n"
    return text


def _springwing():
    exe = Path(sys.executable).with_name("springwing")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "springwing_jax.cli"]


def _poll_rss(pid, stop, out):
    try:
        import psutil
    except ImportError:
        return
    try:
        root = psutil.Process(pid)
    except psutil.Error:
        return
    peak = 0
    while not stop.is_set():
        total = 0
        try:
            procs = [root] + root.children(recursive=True)
        except psutil.Error:
            break
        for p in procs:
            try:
                if p.pid != pid:  # the wrapper itself is not the sweep
                    total += p.memory_info().rss
            except psutil.Error:
                pass
        peak = max(peak, total)
        time.sleep(0.05)
    out["psutil_peak_rss_bytes"] = peak


def run_sweep_cli(toml_path, out_path, cache_dir, extra=(), standin=False, stop_after=None):
    env = dict(os.environ, SPRINGWING_CACHE_DIR=str(cache_dir))
    if stop_after:
        env["SPRINGWING_W3_STOP_AFTER"] = str(stop_after)
    cli = [sys.executable, "-c", _STANDIN] if standin else _springwing()
    cmd = [sys.executable, "-c", _WRAPPER, *cli, "sweep", str(toml_path),
           "--out", str(out_path), "--overwrite", "--no-progress", *extra]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env)
    stop, polled = threading.Event(), {}
    poller = threading.Thread(target=_poll_rss, args=(proc.pid, stop, polled), daemon=True)
    poller.start()
    stdout, stderr = proc.communicate()
    stop.set()
    poller.join()
    if proc.returncode != 0:
        raise RuntimeError(f"sweep wrapper failed: {stderr[-2000:]}")
    res = json.loads(stdout.strip().splitlines()[-1])
    if res["rc"] != (130 if stop_after else 0):
        raise SweepFailed(f"springwing sweep failed (rc {res['rc']}): {res['stderr']}")
    res.update(polled)
    res["peak_rss_mib"] = res["maxrss_kib"] / 1024
    m = _SUMMARY.search(res["stderr"])
    if m:
        cli_wall, first, last = map(float, m.groups())
        res.update(cli_wall_s=cli_wall, startup_s=res["wall_s"] - cli_wall + first,
                   chunks_s=last - first, finish_s=cli_wall - last)
    return res


def import_floor(repeats=3):
    """Median wall seconds of `python -c "import jax"` in a fresh interpreter: the part of any
    sweep's start-up that precedes the package's own code."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", "import jax"], check=True, capture_output=True)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


# A fresh process that only imports JAX and runs the sweep's exported chunk program once, from
# the warm persistent cache: no package, no sweep file, no store. Prints nothing; timed outside.
_LOAD_FLOOR = textwrap.dedent("""
    import json, sys
    import jax
    import numpy as np
    jax.config.update("jax_enable_x64", True)
    jax.config.update("jax_compilation_cache_dir", sys.argv[1])
    exported = jax.export.deserialize(open(sys.argv[2], "rb").read())
    values = dict(np.load(sys.argv[4]))
    jax.block_until_ready(jax.jit(exported.call, compiler_options=json.loads(sys.argv[3]))(values))
""")


def load_floor(text, cache, work, repeats=3):
    """Median wall seconds of a fresh process that imports JAX and runs the sweep's chunk
    program once from the warm persistent cache (`_LOAD_FLOOR`): the start-up of any process
    that computes a chunk, before any sweep code. None if the cache holds no exported chunk
    program for this sweep."""
    import numpy as np

    from springwing_jax import compiler_options
    from springwing_jax.sweep import _chunks, parse_sweep

    spec = parse_sweep(tomllib.loads(text))
    values = _chunks.chunk_values(spec, 0, spec.chunk_size)[0]
    found = None
    for path in sorted(Path(cache).glob("sweep-chunk-*.jaxexport")):
        exported = jax.export.deserialize(path.read_bytes())
        (args, kwargs) = jax.tree.unflatten(exported.in_tree, exported.in_avals)
        if not kwargs and len(args) == 1 and set(args[0]) == set(values) and all(
                a.shape == (spec.chunk_size,) for a in args[0].values()):
            found = path
    if found is None:
        return None
    inputs = Path(work) / "floor_values.npz"
    np.savez(inputs, **values)
    cmd = [sys.executable, "-c", _LOAD_FLOOR, str(cache), str(found),
           json.dumps(compiler_options()), str(inputs)]
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


# At most this many chunks are timed for the in-process rate (a 1e7 grid has 1221: those are
# spread evenly over it); grids of up to about 1.6e6 points are timed whole.
RATE_CHUNKS = 200
RATE_SECONDS = 2.0  # grids faster than this are timed over several passes


def in_process_rate(text):
    """The in-process rates of a sweep's grid, warm, as a dict of points/s:

    - `serial`: the sweep's chunk function (`jit(vmap(solve_point))` with the engine's compile
      options) called on every full chunk of the grid one after another, each waited for:
      points over the summed time (the grid's mean; every W3 target's baseline);
    - `median_chunk`: the same calls' median chunk (rounds <= 10's baseline, over a few chunks:
      chunk costs are right-skewed, so it reads above the grid's mean);
    - `streams`: the sweep's own in-process loop (`_run._run_local`, `_run.STREAMS` chunks at
      once on solver threads) over the same chunks, nothing stored.

    Grids with more than `RATE_CHUNKS` full chunks are sampled evenly; grids that take under
    `RATE_SECONDS` are timed over several passes (at most 5)."""
    from springwing_jax.sweep import _chunks, _run, parse_sweep

    spec = parse_sweep(tomllib.loads(text))
    # The sweep's own chunk function (with the engine's compile options), traced here.
    fn = _chunks.traced_chunk(spec.analysis, spec.model, spec.form,
                              tuple(sorted(spec.solver.items())), spec.chunk_size)
    starts = _chunks.chunk_starts(spec)
    full = starts[:-1] if spec.size % spec.chunk_size else starts  # the padded one left out
    full = full or starts
    if len(full) > RATE_CHUNKS:
        full = [full[i * len(full) // RATE_CHUNKS] for i in range(RATE_CHUNKS)]
    values = [_chunks.chunk_values(spec, start, spec.chunk_size)[0] for _, start in full]
    jax.block_until_ready(fn(values[0]))
    _run._run_local(spec, full[:2], lambda i, r: None, _run._Stop())  # warm
    times, loops = [], []
    while True:
        for v in values:
            t0 = time.perf_counter()
            jax.block_until_ready(fn(v))
            times.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        _run._run_local(spec, full, lambda i, r: None, _run._Stop())
        loops.append(time.perf_counter() - t0)
        if sum(times) >= RATE_SECONDS or len(loops) >= 5:
            break
    c = spec.chunk_size
    return dict(serial=c * len(times) / sum(times), median_chunk=c / statistics.median(times),
                streams=c * len(full) * len(loops) / sum(loops), chunks=len(full),
                passes=len(loops))


def run(ctx):
    quick = ctx.quick
    large = os.environ.get("SPRINGWING_W3_LARGE") == "1" and not quick
    memory = (large or os.environ.get("SPRINGWING_W3_MEMORY") == "1") and not quick
    chunk = QUICK_CHUNK if quick else None
    work = Path(ctx.tmpdir) / "w3"
    work.mkdir(parents=True, exist_ok=True)
    cache = work / "cache"
    runs = []

    def one(n, form, label, standin=False, stop_after=None):
        text = sweep_toml(n, form, chunk)
        toml = work / f"grid_{form}_{n}.toml"
        toml.write_text(text)
        rates = None if standin else in_process_rate(text)
        rate = rates and rates["serial"]
        what = "memory-only (stand-in solver)" if standin else f"{label} cache"
        if stop_after:
            what += f", first {stop_after} chunks, then SIGINT"
        ctx.log(f"W3: springwing sweep, {n:,} {form} points ({what}) ...")
        out = work / f"out_{form}_{n}.zarr"
        load = os.getloadavg()[0]
        res = run_sweep_cli(toml, out, cache, standin=standin, stop_after=stop_after)
        res["load_before"] = load
        for p in work.glob(f"out_{form}_{n}.zarr*"):  # keep the disk use bounded
            shutil.rmtree(p, ignore_errors=True) if p.is_dir() else p.unlink()
        res.update(points=n, form=form, cache=label, standin=standin, stop_after=stop_after,
                   points_per_s=n / res["wall_s"], in_process_points_per_s=rate,
                   in_process=rates,
                   stderr=res["stderr"].strip().splitlines()[-1:])
        if rate and "chunks_s" in res:
            res["ratio_end_to_end"] = res["points_per_s"] / rate
            steady = n - _chunk_size(text)
            res["ratio_startup_apart"] = (steady / res["chunks_s"] / rate
                                          if steady > 0 and res["chunks_s"] > 0 else None)
            # Against the same two-stream loop in process: what the CLI and the stores cost.
            res["streams_end_to_end"] = res["points_per_s"] / rates["streams"]
            res["streams_startup_apart"] = (res["ratio_startup_apart"] * rate / rates["streams"]
                                            if res["ratio_startup_apart"] else None)
        ctx.log(f"W3:   {res['wall_s']:.1f} s, {res['points_per_s']:,.0f} points/s"
                + (f" = {res['ratio_end_to_end']:.2f} x in-process {rate:,.0f} (median chunk "
                   f"{rates['median_chunk']:,.0f}, {_run_streams()} streams "
                   f"{rates['streams']:,.0f})" if res.get("ratio_end_to_end") else "")
                + (f", start-up apart {res['ratio_startup_apart']:.2f} x"
                   if res.get("ratio_startup_apart") else "")
                + f", start-up {res.get('startup_s', float('nan')):.1f} s, "
                  f"peak RSS {res['peak_rss_mib']:.0f} MiB")
        runs.append(res)
        return res

    sizes = QUICK_SIZES[1:] if quick else RATIO_SIZES
    for form in ("nondimensional", "dimensional"):
        one(100, form, "cold")
        for n in sizes:
            one(n, form, "warm")
    if large:
        one(10_000_000, "nondimensional", "warm")
    if memory:
        one(100_000, "nondimensional", "warm", standin=True)  # the stand-in's own baseline
        one(100_000_000, "nondimensional", "warm", standin=True, stop_after=MEMORY_CHUNKS)

    floor = import_floor()
    ctx.log(f"W3: python -c 'import jax' (start-up floor): {floor:.2f} s")
    rows, targets = [], []
    for r in runs:
        note = f"peak RSS {r['peak_rss_mib']:.0f} MiB"
        if r.get("ratio_end_to_end"):
            rate = r["in_process_points_per_s"]
            apart = r.get("ratio_startup_apart")  # None for a one-chunk sweep
            loop = r["in_process"]["streams"]
            s_apart = r.get("streams_startup_apart")
            note += (f"; {r['ratio_end_to_end']:.2f}x in-process ({rate:,.0f} points/s), "
                     f"start-up apart {'-' if apart is None else format(apart, '.2f')}x; "
                     f"against the {_run_streams()}-stream loop in process ({loop:,.0f} "
                     f"points/s) {r['streams_end_to_end']:.2f}x, start-up apart "
                     f"{'-' if s_apart is None else format(s_apart, '.2f')}x; "
                     f"start-up {r['startup_s']:.1f} s, finishing {r['finish_s']:.1f} s")
        note += f"; load {r['load_before']:.1f}"
        label = "memory only, stand-in solver" if r["standin"] else f"{r['cache']} cache"
        if r.get("stop_after"):
            label += f", first {r['stop_after']} chunks"
        rows.append(row(NAME, f"springwing sweep, {r['points']:,} {r['form']} points ({label})",
                        points=r["points"], seconds=r["wall_s"], note=note,
                        peak_rss_mib=r["peak_rss_mib"], cores_busy=r["cpu_s"] / r["wall_s"],
                        ratio_end_to_end=r.get("ratio_end_to_end"),
                        ratio_startup_apart=r.get("ratio_startup_apart"),
                        startup_s=r.get("startup_s"), finish_s=r.get("finish_s")))
    if not quick:
        for r in runs:
            if r["standin"]:
                continue
            if r["points"] == 100_000:
                targets.append(target(
                    f"W3 1e5 {r['form']} end to end / in-process, start-up apart", ">= 0.80",
                    r["ratio_startup_apart"], r["ratio_startup_apart"] >= 0.8))
            if r["points"] == 1_000_000:
                ideal = r["points"] / r["in_process_points_per_s"]
                bound = ideal / (ideal + floor)
                loaded = r["load_floor_s"] = load_floor(sweep_toml(r["points"], r["form"], chunk),
                                                        cache, work)
                note = (f"start-up {r['startup_s']:.1f} s; bound from the import floor alone "
                        f"({floor:.2f} s): {bound:.2f}")
                if loaded is not None:
                    note += (f"; from the load floor ({loaded:.2f} s: import JAX, run the chunk "
                             f"program once from the cache): {ideal / (ideal + loaded):.2f}; "
                             f"0.80 needs a start-up under {ideal / 0.8 - ideal:.2f} s")
                targets.append(target(
                    f"W3 1e6 {r['form']} end to end / in-process, start-up included", ">= 0.80",
                    r["ratio_end_to_end"], r["ratio_end_to_end"] >= 0.8, note=note))
    real = [r for r in runs if r["cache"] == "warm" and not r["standin"]]
    peaks = [r["peak_rss_mib"] for r in real]
    flat = max(peaks) / min(peaks) if peaks else None
    if not quick:
        span = f"{min(r['points'] for r in real):,}..{max(r['points'] for r in real):,}"
        targets.append(target(f"W3 peak RSS flat in grid size (max/min over {span} points)",
                              "<= 1.25", flat, flat <= 1.25))
    standin = [r["peak_rss_mib"] for r in runs if r["standin"]]
    flat_standin = max(standin) / min(standin) if len(standin) > 1 else None
    if flat_standin is not None:
        targets.append(target("W3 memory-only: peak RSS at 1e8 / at 1e5 points (stand-in "
                              f"solver; 1e8: first {MEMORY_CHUNKS} chunks)", "<= 1.25",
                              flat_standin, flat_standin <= 1.25,
                              note=" / ".join(f"{x:.0f}" for x in standin) + " MiB"))
    details = dict(runs=runs, chunk_size=chunk or "default", peak_rss_ratio_max_min=flat,
                   import_floor_s=floor,
                   peak_rss_ratio_standin=flat_standin, large=large, memory=memory)
    return dict(rows=rows, details=details, targets=targets)


def _run_streams():
    from springwing_jax.sweep import _run

    return _run.STREAMS


def _chunk_size(text):
    from springwing_jax.sweep import parse_sweep

    return parse_sweep(tomllib.loads(text)).chunk_size
