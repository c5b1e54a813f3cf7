"""A sweep's chunks solved one call after another against several at once, in process:
`python -m benchmarks.studies.streams [--points 100000] [--form nondimensional] [--streams 1,2,3]
[--rounds 3]`.

Over W3's grid of that size and form (`w3_sweep_scaling.sweep_toml`), every chunk of the grid
is solved by the sweep's chunk function (`_chunks.traced_chunk`: `jit(vmap(solve_point))` with
the engine's compile options), nothing stored:

- **serial**: one call after another, each waited for before the next (the in-process rate that
  W3's targets compare against, here over every chunk instead of a sample);
- **streams=k**: the sweep's own in-process loop (`_run._run_local`) with `_run.STREAMS = k`:
  `k` chunks computing at once, each on a solver thread of its own.

Variants run alternately, `--rounds` times, so a drifting host shifts them alike. It prints each
variant's points/s, its ratio to the serial calls of the same round (median and range over the
rounds) and its process CPU per point, and checks every variant's results against the serial
ones bitwise (the same executable on the same inputs). Nothing is asserted on the timings.
"""

import argparse
import statistics
import time
import tomllib

import jax
import numpy as np

from springwing_jax.sweep import _chunks, _run, parse_sweep

from ..w3_sweep_scaling import sweep_toml


def _serial(spec, fn, todo):
    out = {}
    for index, start in todo:
        values, valid = _chunks.chunk_values(spec, start, spec.chunk_size)
        result = jax.block_until_ready(fn(values))
        out[index] = {n: np.asarray(result[n])[:valid] for n in _chunks.output_variables(spec)}
    return out


def _streams(spec, k, todo):
    out = {}
    _run.STREAMS, saved = k, _run.STREAMS
    try:
        _run._run_local(spec, todo, out.__setitem__, _run._Stop())
    finally:
        _run.STREAMS = saved
    return out


def _same(a, b):
    return all(np.array_equal(a[i][n], b[i][n], equal_nan=True) for i in a for n in a[i])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=100_000, choices=(100_000, 1_000_000))
    parser.add_argument("--form", default="nondimensional",
                        choices=("nondimensional", "dimensional"))
    parser.add_argument("--streams", default="1,2,3")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args(argv)
    ks = [int(k) for k in args.streams.split(",")]
    spec = parse_sweep(tomllib.loads(sweep_toml(args.points, args.form)))
    todo = _chunks.chunk_starts(spec)
    fn = _chunks.traced_chunk(spec.analysis, spec.model, spec.form,
                              tuple(sorted(spec.solver.items())), spec.chunk_size)
    _chunks._solver(spec)  # the loop's function, resolved (traced) before any timing
    print(f"{spec.size:,} {args.form} points, {len(todo)} chunks of {spec.chunk_size}; "
          f"devices {jax.devices()}", flush=True)
    reference = _serial(spec, fn, todo[:2])  # warm-up of both paths
    _streams(spec, 2, todo[:2])
    variants = ["serial"] + [f"streams={k}" for k in ks]
    rates = {v: [] for v in variants}
    cpu = {v: [] for v in variants}
    ratios = {v: [] for v in variants[1:]}
    same = {v: True for v in variants[1:]}
    for r in range(args.rounds):
        for v in variants:
            t, c = time.perf_counter(), time.process_time()
            out = (_serial(spec, fn, todo) if v == "serial"
                   else _streams(spec, int(v.split("=")[1]), todo))
            wall, used = time.perf_counter() - t, time.process_time() - c
            rates[v].append(spec.size / wall)
            cpu[v].append(used / spec.size * 1e6)
            if v == "serial":
                reference = out
            else:
                same[v] &= _same(out, reference)
                ratios[v].append(rates[v][-1] / rates["serial"][-1])
        print(f"round {r + 1}: " + ", ".join(f"{v} {rates[v][-1]:,.0f}" for v in variants)
              + " points/s", flush=True)
    for v in variants:
        line = (f"{v:>10}: {statistics.median(rates[v]):>9,.0f} points/s, "
                f"{statistics.median(cpu[v]):.2f} us CPU per point")
        if v in ratios:
            line += (f", x{statistics.median(ratios[v]):.2f} "
                     f"[{min(ratios[v]):.2f}-{max(ratios[v]):.2f}] of serial, results "
                     + ("bitwise equal" if same[v] else "DIFFER"))
        print(line)


if __name__ == "__main__":
    main()
