"""A sweep's chunk loop against the bare chunk loop, per checkout:
`python -m benchmarks.sweep_loop [TREE ...] [--rounds 3]`.

For each tree (a checkout of the package, put first on `PYTHONPATH`; default: this one), a
child process runs, after one small warm sweep, two non-dimensional series sweeps over the W2
box (100^3 = 1e6 and 47^3 = 103,823 points), each twice: once as the bare chunk loop (every
chunk dispatched and collected as `run_sweep` does, nothing stored), then as `run_sweep(spec,
out)` with both stores. It prints, per size, the bare loop's seconds, the stored sweep's total
and the ratios bare / total and bare / loop, where "loop" is the stored sweep's span from the
first chunk stored to the last, scaled to every point (what W3 calls "start-up apart"), and the
finishing after the last chunk. Trees run alternately, `--rounds` times, so a drifting host
shifts them alike. Nothing is asserted; the outputs are removed.

`--cli N` instead runs the real `springwing sweep` (`python -m springwing_jax.cli`) of the
`N`^3 grid per tree, once to fill a compilation cache of its own and then `--rounds` times warm,
alternately, and prints each warm run's summary line (its wall time from the CLI's start, the
first and the last chunk stored): the start-up as a user meets it.
"""

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

CHILD = r'''
import sys, tempfile, time
from pathlib import Path
from springwing_jax.sweep import _chunks, _run, parse_sweep, run_sweep
assert _run.__file__.startswith(sys.argv[1]), _run.__file__

def spec(n):
    return parse_sweep(dict(model="series", form="nondimensional", grid=dict(
        weis_fogh=dict(geomspace=[0.5, 10, n]), reduced_stiffness=dict(linspace=[0.3, 3, n]),
        loss=dict(linspace=[0.0, 0.5, n]))))

with tempfile.TemporaryDirectory() as tmp:
    run_sweep(spec(4), Path(tmp) / "warm.zarr", progress=False, open_result=False)
    parts = []
    for n in (100, 47):
        s = spec(n)
        t = time.perf_counter()
        _run._run_local(s, _chunks.chunk_starts(s), lambda i, r: None, _run._Stop())
        bare = time.perf_counter() - t
        tm = {}
        run_sweep(s, Path(tmp) / "o.zarr", overwrite=True, progress=False, open_result=False,
                  timings=tm)
        loop = (tm["chunks"] - tm["first_chunk"]) / (s.size - s.chunk_size) * s.size
        parts.append(f"{s.size:>9,} points: bare {bare:.2f} s, stored {tm['total']:.2f} s "
                     f"(bare/stored {bare / tm['total']:.2f}, bare/loop {bare / loop:.2f}, "
                     f"finishing {tm['total'] - tm['chunks']:.2f} s)")
    print(" | ".join(parts), flush=True)
'''


def _cli(trees, n, rounds):
    from .w3_sweep_scaling import nondimensional_toml

    with tempfile.TemporaryDirectory() as tmp:
        toml = Path(tmp) / "grid.toml"
        toml.write_text(nondimensional_toml(n, n, n))
        for r in range(rounds + 1):  # round 0 fills each tree's cache
            for i, tree in enumerate(trees):
                env = {**os.environ, "PYTHONPATH": tree,
                       "SPRINGWING_CACHE_DIR": str(Path(tmp) / f"cache{i}")}
                res = subprocess.run(
                    [sys.executable, "-m", "springwing_jax.cli", "sweep", str(toml), "--out",
                     str(Path(tmp) / f"out{i}.zarr"), "--overwrite", "--no-progress"],
                    capture_output=True, text=True, cwd=tree, env=env)
                if res.returncode:
                    sys.exit(f"{tree}: {res.stderr.strip().splitlines()[-1]}")
                if r:
                    summary = next(line for line in res.stderr.splitlines()
                                   if "wall time" in line)
                    print(f"round {r}, {tree}: {summary.strip()}", flush=True)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("trees", nargs="*", default=[str(Path(__file__).resolve().parents[1])])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--cli", type=int, metavar="N", help="the real CLI on an N^3 grid")
    args = parser.parse_args(argv)
    trees = [str(Path(t).resolve()) for t in args.trees]
    if args.cli:
        return _cli(trees, args.cli, args.rounds)
    for r in range(args.rounds):
        for tree in trees:
            res = subprocess.run([sys.executable, "-c", CHILD, tree], capture_output=True, cwd=tree,
                                 text=True, env={**os.environ, "PYTHONPATH": tree})
            if res.returncode:
                sys.exit(f"{tree}: {res.stderr.strip().splitlines()[-1]}")
            print(f"round {r + 1}, {tree}: {res.stdout.strip()}", flush=True)


if __name__ == "__main__":
    main()
