"""W3: end-to-end throughput and peak memory of `springwing sweep FILE --out X.zarr`.

Non-dimensional series grids of 1e2 ... 1e6 points (`N` x `K_hat` x `gamma`, over the W2 box)
are written to temporary TOML files and run as subprocesses with the default chunk size. Each
subprocess is started by a small Python wrapper that reports `getrusage(RUSAGE_CHILDREN)`
(the sweep process's own peak RSS, exact), and the benchmark also polls the process tree's RSS
with psutil. The compilation cache is a temporary folder (`SPRINGWING_CACHE_DIR`): the first,
smallest sweep compiles into it (reported as the cold run), and every size is then timed with the
cache warm, as a user's second sweep would run.

If the non-dimensional sweep fails (an earlier version could not write a non-dimensional grid:
its output variables `weis_fogh` and `reduced_stiffness` collided with the grid's coordinates of
the same names), the failure is recorded and the scaling is measured on dimensional series grids
of the same sizes instead (the W1 box: inertia x stiffness x motor amplitude x frequency), which
run the same chunked `jit(vmap(solve_point))` path.

Targets: 1e6 points end to end in < 60 s; peak memory < 2 GiB and flat in the grid size.
"""

import json
import os
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

from ._harness import target

NAME = "W3"
SIZES = {100: (5, 5, 4), 1_000: (10, 10, 10), 10_000: (25, 20, 20), 100_000: (50, 100, 20),
         1_000_000: (100, 100, 100)}
QUICK_SIZES = (100, 1_000)
WORKERS_SIZE = 100_000
QUICK_CHUNK = 512

_WRAPPER = textwrap.dedent("""
    import json, resource, subprocess, sys, time
    t0 = time.perf_counter()
    p = subprocess.run(sys.argv[1:], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    print(json.dumps(dict(rc=p.returncode, wall_s=wall, maxrss_kib=r.ru_maxrss,
                          cpu_s=r.ru_utime + r.ru_stime, stderr=p.stderr[-2000:])))
""")


DIMENSIONAL_SIZES = {100: (1, 1, 10, 10), 1_000: (1, 10, 10, 10), 10_000: (10, 10, 10, 10),
                     100_000: (10, 10, 10, 100), 1_000_000: (10, 10, 100, 100)}


class SweepFailed(RuntimeError):
    pass


def sweep_toml(n, form, chunk_size=None):
    if form == "nondimensional":
        n_n, n_k, n_g = SIZES[n]
        text = textwrap.dedent(f"""\
            model = "series"
            form = "nondimensional"

            [grid]
            weis_fogh = {{ geomspace = [0.5, 10, {n_n}] }}
            reduced_stiffness = {{ linspace = [0.3, 3, {n_k}] }}
            loss = {{ linspace = [0.0, 0.5, {n_g}] }}
            """)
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


def run_sweep_cli(toml_path, out_path, cache_dir, extra=()):
    env = dict(os.environ, SPRINGWING_CACHE_DIR=str(cache_dir))
    cmd = [sys.executable, "-c", _WRAPPER, *_springwing(), "sweep", str(toml_path),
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
    if res["rc"] != 0:
        raise SweepFailed(f"springwing sweep failed (rc {res['rc']}): {res['stderr']}")
    res.update(polled)
    res["peak_rss_mib"] = res["maxrss_kib"] / 1024
    return res


def run(ctx):
    sizes = QUICK_SIZES if ctx.quick else tuple(SIZES)
    chunk = QUICK_CHUNK if ctx.quick else None
    work = Path(ctx.tmpdir) / "w3"
    work.mkdir(parents=True, exist_ok=True)
    cache = work / "cache"
    runs = []

    form = "nondimensional"
    failure = None

    def one(n, label, extra=()):
        toml = work / f"grid_{form}_{n}.toml"
        toml.write_text(sweep_toml(n, form, chunk))
        ctx.log(f"W3: springwing sweep{''.join(' ' + e for e in extra)}, {n:,} {form} points "
                f"({label} cache) ...")
        res = run_sweep_cli(toml, work / f"out_{n}.zarr", cache, extra)
        res.update(points=n, form=form, cache=label, points_per_s=n / res["wall_s"],
                   options=" ".join(extra),
                   stderr=res["stderr"].strip().splitlines()[-1:])
        ctx.log(f"W3:   {res['wall_s']:.1f} s, {res['points_per_s']:,.0f} points/s, "
                f"peak RSS {res['peak_rss_mib']:.0f} MiB")
        runs.append(res)
        return res

    try:
        one(sizes[0], "cold")
    except SweepFailed as err:
        failure = str(err)
        ctx.log("W3: the non-dimensional sweep FAILED; measuring dimensional grids instead")
        form = "dimensional"
        one(sizes[0], "cold")
    # (--quick: the cold run is the smallest size's, so only the larger one is repeated warm.)
    for n in sizes[1:] if ctx.quick else sizes:
        one(n, "warm")
        for p in work.glob(f"out_{n}.zarr*"):  # keep the disk use bounded
            _rmtree(p)
    if not ctx.quick:
        # Both cores: the dask backend with two worker processes (each compiles for itself:
        # the CLI's persistent cache setting is not passed to the workers).
        one(WORKERS_SIZE, "warm", ("--workers", "2"))
        for p in work.glob(f"out_{WORKERS_SIZE}.zarr*"):
            _rmtree(p)
    warm = [r for r in runs if r["cache"] == "warm" and not r["options"]]
    rows = []
    from ._harness import row

    for r in runs:
        opts = f" {r['options']}" if r["options"] else ""
        rss = r["peak_rss_mib"] if not opts else r.get("psutil_peak_rss_bytes", 0) / 2**20
        rows.append(row(NAME, f"springwing sweep{opts}, {r['points']:,} {r['form']} points "
                              f"({r['cache']} cache)",
                        points=r["points"], seconds=r["wall_s"],
                        note=f"peak RSS {rss:.0f} MiB" + (" (all processes)" if opts else ""),
                        peak_rss_mib=r["peak_rss_mib"],
                        psutil_peak_rss_mib=r.get("psutil_peak_rss_bytes", 0) / 2**20,
                        cores_busy=r["cpu_s"] / r["wall_s"]))
    # Marginal throughput between the two largest runs: the cost of the points themselves.
    if len(warm) >= 2:
        a, b = warm[-2], warm[-1]
        marginal = (b["points"] - a["points"]) / (b["wall_s"] - a["wall_s"])
    else:
        marginal = None
    peaks = [r["peak_rss_mib"] for r in warm]
    biggest = warm[-1]
    flat = max(peaks) / min(peaks) if peaks else None
    targets = []
    if not ctx.quick:
        targets = [
            target("W3 1e6-point sweep end to end (s)", "< 60", biggest["wall_s"],
                   biggest["points"] == 1_000_000 and biggest["wall_s"] < 60),
            target("W3 peak RSS (MiB), largest sweep", "< 2048", max(peaks), max(peaks) < 2048),
            target("W3 peak RSS flat in grid size (max/min over 1e2..1e6)", "flat (<= 1.25)",
                   flat, flat <= 1.25),
        ]
    if failure:
        targets.insert(0, target("W3 `springwing sweep` of a non-dimensional grid runs", "runs",
                                 "fails", False, failure.strip().splitlines()[-1][:300]))
    details = dict(runs=runs, marginal_points_per_s=marginal, chunk_size=chunk or "default",
                   peak_rss_ratio_max_min=flat, form=form, nondimensional_failure=failure)
    return dict(rows=rows, details=details, targets=targets)


def _rmtree(p):
    import shutil

    if p.is_dir():
        shutil.rmtree(p, ignore_errors=True)
    else:
        p.unlink(missing_ok=True)
