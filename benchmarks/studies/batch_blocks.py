"""One large `jit(vmap(solve_point))` call against the same points solved in blocks:
`python -m benchmarks.studies.batch_blocks [--points 100000] [--blocks 100000,50000,25000,10000]
[--rounds 5]`.

Solves W2's non-dimensional map (the first `--points` of it, ordered N, K_hat, gamma) with the
W2 benchmark's compiled function (`_problems.solve_batch_tuned`), once per block size: the
points cut into consecutive blocks of that size (each size must divide `--points`), the blocks
called one after another, each waited for. Every variant is compiled and warmed first, then
timed in `--rounds` interleaved rounds; it prints each block size's median points/s (range over
the rounds) and CPU us per point, and checks that every block size gives bitwise the same
results as the single call. Nothing is asserted about speed.
"""

import argparse

import jax
import numpy as np

from .. import _harness, _problems

_FIELDS = ("gain", "efficiency", "phase", "floquet_modulus", "work_motor_positive", "iterations")


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks.studies.batch_blocks")
    ap.add_argument("--points", type=int, default=100_000)
    ap.add_argument("--blocks", default="100000,50000,25000,10000")
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args(argv)
    n = args.points
    if n <= 0:
        ap.error(f"--points must be positive, got {n}")
    sizes = [int(b) for b in args.blocks.split(",")]
    bad = [b for b in sizes if b <= 0 or n % b]
    if bad:
        ap.error(f"--blocks: {bad} do not divide --points {n}")
    fields = {k: v[:n] for k, v in _problems.efficiency_map().items()}
    if len(fields["weis_fogh"]) < n:
        ap.error(f"--points: the W2 map has only {len(fields['weis_fogh'])} points")
    model = _problems.nondimensional_model(fields)
    solve = _problems.solve_batch_tuned

    def blocked(size):
        parts = [jax.tree.map(lambda x, i=i: x[i:i + size], model) for i in range(0, n, size)]
        return lambda: [solve(p) for p in parts]

    runs = {b: blocked(b) for b in sizes}
    results = {}
    for b, run in runs.items():  # compile and warm every variant, keep its results
        out = jax.block_until_ready(run())
        results[b] = {f: np.concatenate([np.asarray(getattr(r, f)) for r in out]) for f in _FIELDS}
    first = sizes[0]
    for b in sizes[1:]:
        same = all(np.array_equal(results[b][f], results[first][f], equal_nan=True)
                   for f in _FIELDS)
        print(f"blocks of {b:,}: results bitwise equal to blocks of {first:,}: {same}")
    times = _harness.time_rounds(runs, {b: () for b in sizes}, args.rounds)
    wall = {b: [w for w, _ in times[b]] for b in sizes}
    cpu = {b: [c for _, c in times[b]] for b in sizes}
    print(f"{n:,} points of the W2 map, {args.rounds} interleaved rounds:")
    base = np.median(wall[first])
    for b in sizes:
        w = np.asarray(wall[b])
        print(f"  blocks of {b:>7,}: {n / np.median(w):>9,.0f} points/s "
              f"[{n / w.max():,.0f}-{n / w.min():,.0f}], CPU {np.median(cpu[b]) / n * 1e6:.2f} "
              f"us per point, x{base / np.median(w):.2f} the blocks of {first:,}")


if __name__ == "__main__":
    main()
