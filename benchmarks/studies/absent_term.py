"""Does an optional term that is absent leave the program as it was? Two checkouts side by side.

`python -m benchmarks.studies.absent_term OLD_TREE NEW_TREE` runs one child process per tree
(PYTHONPATH=tree) that traces the package's programs for models WITHOUT the optional terms
(a friction: `docs/model.md` §2.5) and prints, per program, a hash of its jaxpr, a hash of its
lowered StableHLO text and a hash of the bytes of its results; the parent prints which agree.
The point programs return the observables the old tree has (the new `work_friction`, a
constant zero without friction, left out), and the jaxprs are compared after dead-code
elimination. Equal jaxprs mean that the new tree traces exactly the old program (nothing of
the absent term is in it), and equal result bytes that the values are bitwise the same.

Make the old tree from a commit with `git archive COMMIT | tar -x -C OLD_TREE`. The programs:
`solve_point` of two points of each of the four model kinds, at the default configuration
and at `SolverConfig(refinements=0)`, `jax.grad` of the efficiency, `point_timeseries`,
`floquet_multipliers`, and a short adaptive `transient`. Only the public API common to both
trees is used.
"""

import argparse
import sys

from ..compare_commits import run_in_tree

CHILD = r'''
import hashlib, json, sys
import jax, jax.numpy as jnp, numpy as np
import springwing_jax as sw
assert sw.__file__.startswith(sys.argv[1]), sw.__file__

def h(text):
    return hashlib.sha256(text.encode()).hexdigest()[:16]

from jax._src.interpreters import partial_eval as pe

def program(fn, *args):
    """The jaxpr of `fn` with dead code removed (the new observable `work_friction` of the new
    tree is left out of the outputs, so its constant zeros are dead code)."""
    closed = jax.make_jaxpr(fn)(*args)
    jaxpr, _ = pe.dce_jaxpr(closed.jaxpr, [True] * len(closed.jaxpr.outvars))
    return str(jaxpr)

def common(r):
    return {k: getattr(r, k) for k in sw.observables(sw.PointResult) if k != "work_friction"}

FLOOR = sw.SolverConfig(refinements=0)
a, b = jnp.array([0.011, 0.0115]), jnp.array([0.9, 1.4])
models = dict(
    series=lambda x, f: sw.SeriesSpringWing(x, 0.416, 1.07e-3, 0.1, 0.5, f),
    parallel=lambda x, f: sw.ParallelSpringWing(x, 0.416, 1.07e-3, 0.1, 0.05, f),
    nd_series=lambda x, f: sw.NondimensionalSeries(300 * x, f, 0.1),
    nd_parallel=lambda x, f: sw.NondimensionalParallel(300 * x, f, 0.1),
)
programs = {}
for name, m in models.items():
    for cname, cfg in (("default", sw.SolverConfig()), ("floor", FLOOR)):
        programs[f"point/{name}/{cname}"] = jax.vmap(
            lambda x, f, m=m, cfg=cfg: common(sw.solve_point(m(x, f), cfg)))
programs["grad/series/floor"] = jax.vmap(jax.grad(
    lambda x, f: sw.solve_point(models["series"](x, f), FLOOR).efficiency, argnums=1))
programs["timeseries/parallel/floor"] = jax.vmap(
    lambda x, f: sw.point_timeseries(models["parallel"](x, f), FLOOR))
programs["floquet/series/floor"] = jax.vmap(
    lambda x, f: sw.floquet_multipliers(models["series"](x, f), FLOOR))
programs["transient/series"] = jax.vmap(
    lambda x, f: sw.transient(models["series"](x, f), jnp.linspace(0.0, 2.0, 5)).wing_angle)
out = {}
for name, fn in programs.items():
    jaxpr = program(fn, a, b)
    hlo = jax.jit(fn).lower(a, b).as_text()
    values = jax.tree.map(np.asarray, jax.jit(fn)(a, b))
    data = b"".join(np.ascontiguousarray(v).tobytes() for v in jax.tree.leaves(values))
    out[name] = dict(jaxpr=h(jaxpr), hlo=h(hlo), values=hashlib.sha256(data).hexdigest()[:16])
print(json.dumps(out))
'''


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m benchmarks.studies.absent_term")
    p.add_argument("old")
    p.add_argument("new")
    args = p.parse_args(argv)
    old = run_in_tree(CHILD, args.old, JAX_ENABLE_COMPILATION_CACHE="0")
    new = run_in_tree(CHILD, args.new, JAX_ENABLE_COMPILATION_CACHE="0")
    same = True
    for name in old:
        row = {k: old[name][k] == new[name][k] for k in ("jaxpr", "hlo", "values")}
        same &= all(row.values())
        print(f"{name:32s} " + "  ".join(f"{k} {'same' if v else 'DIFFERENT'}"
                                          for k, v in row.items()))
    print("all the same" if same else "some differ")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
