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
"""

import argparse
import os
import subprocess
import sys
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


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("trees", nargs="*", default=[str(Path(__file__).resolve().parents[1])])
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args(argv)
    for r in range(args.rounds):
        for tree in args.trees:
            tree = str(Path(tree).resolve())
            res = subprocess.run([sys.executable, "-c", CHILD, tree], capture_output=True, cwd=tree,
                                 text=True, env={**os.environ, "PYTHONPATH": tree})
            if res.returncode:
                sys.exit(f"{tree}: {res.stderr.strip().splitlines()[-1]}")
            print(f"round {r + 1}, {tree}: {res.stdout.strip()}", flush=True)


if __name__ == "__main__":
    main()
