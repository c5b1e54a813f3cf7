"""Do W1 and W2 come back as before? Two checkouts, the paper's region, default configuration.

`python -m benchmarks.studies.floor_bitwise OLD_TREE NEW_TREE`

Solves W1's 1,944-point paper grid and W2's 1e5-point non-dimensional map with
`jit(vmap(solve_point))` and the default `SolverConfig()` in one child process per tree
(`PYTHONPATH=tree`), and prints, per workload, the resolutions chosen by each tree, the
largest `error_estimate` of each, and the result fields that are not bitwise equal between
them (NaN equal to NaN). Nothing is timed.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

CHILD = r'''
import sys, numpy as np, jax
import springwing_jax as sw
assert sw.__file__.startswith(sys.argv[1]), sw.__file__
from benchmarks._problems import (efficiency_map, nondimensional_model, paper_grid,
                                  series_model, solve_batch)
out = {}
for name, model in (("W1", series_model(paper_grid())),
                    ("W2", nondimensional_model(efficiency_map()))):
    r = solve_batch(model)
    for path, leaf in jax.tree_util.tree_flatten_with_path(r)[0]:
        out[name + jax.tree_util.keystr(path)] = np.asarray(leaf)
np.savez(sys.argv[2], **out)
'''


def solve_in(tree, path):
    env = dict(os.environ, PYTHONPATH=tree, JAX_PLATFORMS="cpu")
    run = subprocess.run([sys.executable, "-c", CHILD, tree, path], env=env, cwd=tree,
                         capture_output=True, text=True)
    if run.returncode:
        raise SystemExit(f"{tree}: {run.stderr.strip().splitlines()[-1]}")
    return dict(np.load(path))


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m benchmarks.studies.floor_bitwise")
    p.add_argument("old")
    p.add_argument("new")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        old = solve_in(os.path.abspath(args.old), os.path.join(tmp, "old.npz"))
        new = solve_in(os.path.abspath(args.new), os.path.join(tmp, "new.npz"))
    report = {}
    for work in ("W1", "W2"):
        keys = sorted(k for k in new if k.startswith(work))
        steps = {tree: {int(s): int(c) for s, c in zip(*np.unique(r[work + ".steps"],
                                                                  return_counts=True))}
                 for tree, r in (("old", old), ("new", new)) if work + ".steps" in r}
        differ = [k[len(work) + 1:] for k in keys if k in old and not np.array_equal(
            old[k], new[k], equal_nan=new[k].dtype.kind == "f")]
        report[work] = dict(
            points=int(new[work + ".converged"].size),
            converged={t: int(r[work + ".converged"].sum()) for t, r in (("old", old),
                                                                          ("new", new))},
            steps_chosen=steps,
            max_error_estimate={t: float(np.nanmax(r[work + ".error_estimate"]))
                                for t, r in (("old", old), ("new", new))
                                if work + ".error_estimate" in r},
            fields_not_bitwise_equal=differ)
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
