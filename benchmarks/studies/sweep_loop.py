"""A sweep's chunk loop against the bare chunk loop, per checkout:
`python -m benchmarks.studies.sweep_loop [TREE ...] [--rounds 3]`.

For each tree (a checkout of the package, put first on `PYTHONPATH`; default: this one), a
child process (`compare_commits.run_in_tree`) runs, after one small warm sweep, two
non-dimensional series sweeps over the W2 box (`w3_sweep_scaling.nondimensional_toml`; 100^3 =
1e6 and 47^3 = 103,823 points), each twice: once as the bare chunk loop (every chunk dispatched
and collected as `run_sweep` does, nothing stored), then as `run_sweep(spec, out)` with both
stores. It prints, per size, the bare loop's seconds, the stored sweep's total
and the ratios bare / total and bare / loop, where "loop" is the stored sweep's span from the
first chunk stored to the last, scaled to every point (what W3 calls "start-up apart"), and the
finishing after the last chunk. Trees run alternately, `--rounds` times, so a drifting host
shifts them alike. Nothing is asserted; the outputs are removed.

`--cli N` instead runs the real `springwing sweep` (`python -m springwing_jax.cli`) of the
`N`^3 grid per tree (with `--form dimensional`: W3's dimensional grid of `N` points, 100000 or
1000000), once to fill a compilation cache of its own and then `--rounds` times warm,
alternately (the order reversed every other round), and prints each warm run's summary line
(its wall time from the CLI's start, the first and the last chunk stored): the start-up as a
user meets it. It ends with each tree's medians and ranges of the wall time and of the span
from the first chunk stored to the last (W3's "start-up apart" span).
"""

import argparse
import statistics
import tempfile
from pathlib import Path

from ..compare_commits import run_in_tree
from ..w3_sweep_scaling import _SUMMARY, nondimensional_toml, sweep_toml

# argv: tree, then sweep files: the warm-up, then the timed ones. Prints one JSON line.
LOOP = r'''
import json, sys, tempfile, time
from pathlib import Path
from springwing_jax.sweep import _chunks, _run, load_sweep, run_sweep
assert _run.__file__.startswith(sys.argv[1]), _run.__file__

rows = []
with tempfile.TemporaryDirectory() as tmp:
    run_sweep(load_sweep(sys.argv[2]), Path(tmp) / "warm.zarr", progress=False,
              open_result=False)
    for path in sys.argv[3:]:
        s = load_sweep(path)
        t = time.perf_counter()
        _run._run_local(s, _chunks.chunk_starts(s), lambda i, r: None, _run._Stop())
        bare = time.perf_counter() - t
        tm = {}
        run_sweep(s, Path(tmp) / "o.zarr", overwrite=True, progress=False, open_result=False,
                  timings=tm)
        loop = (tm["chunks"] - tm["first_chunk"]) / (s.size - s.chunk_size) * s.size
        rows.append(dict(points=s.size, bare=bare, stored=tm["total"], loop=loop,
                         finishing=tm["total"] - tm["chunks"]))
print(json.dumps(rows))
'''

# argv: tree, sweep file, output, cache folder. The real CLI in its own interpreter; prints its
# summary line as JSON.
CLI = r'''
import json, os, subprocess, sys
res = subprocess.run([sys.executable, "-m", "springwing_jax.cli", "sweep", sys.argv[2], "--out",
                      sys.argv[3], "--overwrite", "--no-progress"], capture_output=True,
                     text=True, env={**os.environ, "SPRINGWING_CACHE_DIR": sys.argv[4]})
if res.returncode:
    sys.exit(res.stderr.strip().splitlines()[-1])
print(json.dumps(next(l for l in res.stderr.splitlines() if "wall time" in l).strip()))
'''


def _sweep_file(folder, n, form="nondimensional"):
    path = Path(folder) / f"grid{n}{form}.toml"
    path.write_text(nondimensional_toml(n, n, n) if form == "nondimensional"
                    else sweep_toml(n, form))
    return path


def _medians(trees, lines):
    for tree in trees:
        runs = [tuple(map(float, _SUMMARY.search(line).groups())) for line in lines[tree]]
        for label, values in (("wall", [w for w, _, _ in runs]),
                              ("first to last chunk stored", [b - a for _, a, b in runs])):
            print(f"{tree}: {label} {statistics.median(values):.3f} s "
                  f"[{min(values):.3f}-{max(values):.3f}]", flush=True)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("trees", nargs="*", default=[str(Path(__file__).resolve().parents[1])])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--cli", type=int, metavar="N", help="the real CLI on an N^3 grid")
    parser.add_argument("--form", choices=("nondimensional", "dimensional"),
                        default="nondimensional", help="with --cli: the grid's form")
    args = parser.parse_args(argv)
    trees = [str(Path(t).resolve()) for t in args.trees]
    with tempfile.TemporaryDirectory() as tmp:
        if args.cli:
            grid = _sweep_file(tmp, args.cli, args.form)
            lines = {tree: [] for tree in trees}
            for r in range(args.rounds + 1):  # round 0 fills each tree's cache
                for tree in (trees if r % 2 == 0 else trees[::-1]):
                    i = trees.index(tree)
                    line = run_in_tree(CLI, tree, grid, Path(tmp) / f"out{i}.zarr",
                                       Path(tmp) / f"cache{i}")
                    if r:
                        lines[tree].append(line)
                        print(f"round {r}, {tree}: {line}", flush=True)
            _medians(trees, lines)
            return
        grids = [_sweep_file(tmp, n) for n in (4, 100, 47)]
        for r in range(args.rounds):
            for tree in trees:
                rows = run_in_tree(LOOP, tree, *grids)
                print(f"round {r + 1}, {tree}: " + " | ".join(
                    f"{x['points']:>9,} points: bare {x['bare']:.2f} s, stored {x['stored']:.2f} s "
                    f"(bare/stored {x['bare'] / x['stored']:.2f}, bare/loop "
                    f"{x['bare'] / x['loop']:.2f}, finishing {x['finishing']:.2f} s)"
                    for x in rows), flush=True)


if __name__ == "__main__":
    main()
