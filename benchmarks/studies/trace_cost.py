"""Tracing and compile cost of the package's programs, two checkouts side by side.

`python -m benchmarks.studies.trace_cost OLD_TREE NEW_TREE [--rounds 2] [--programs a,b]` runs,
alternately, one child process per tree and program (PYTHONPATH=tree). Each child traces and
lowers one vmapped program (`jax.jit(...).lower`) and compiles it with XLA, and reports the
process CPU seconds of each phase: CPU time, unlike wall time, does not count the time a shared
virtual machine's host takes the CPU away (steal), so the ratio stays meaningful on a noisy
host. Printed: the median over rounds per tree and the ratio new/old.

The programs are what the test suite and the analyses compile (2 points each, the non-
dimensional series model unless named): `point` (the steady state), `grad` (`jax.grad` of the
efficiency in `K_hat`), `optimal` (`optimal_stiffness`), `resonance` (`resonance` of a
dimensional series wing), `minimum_gradient` (`minimum_gradient_stiffness`: second
derivatives). Only the public API common to both trees is used.
"""

import argparse
import os
import statistics
import sys

from ..compare_commits import run_in_tree

PROGRAMS = ("point", "grad", "optimal", "resonance", "minimum_gradient")

CHILD = r'''
import json, sys, time
import jax, jax.numpy as jnp
import springwing_jax as sw
assert sw.__file__.startswith(sys.argv[1]), sw.__file__
which = sys.argv[2]
n, k, g = jnp.array([3.0, 4.0]), jnp.array([1.2, 1.1]), jnp.array([0.1, 0.2])
def m(a, b, c):
    return sw.NondimensionalSeries(a, b, c)
fns = dict(
    point=lambda a, b, c: sw.solve_point(m(a, b, c)).efficiency,
    grad=jax.grad(lambda a, b, c: sw.solve_point(m(a, b, c)).efficiency, argnums=1),
    optimal=lambda a, b, c: sw.optimal_stiffness(m(a, b, c)).efficiency,
    resonance=lambda a, b, c: sw.resonance(sw.SeriesSpringWing(1.0, a, b, c, 0.5, 1.0)).peak_gain,
    minimum_gradient=lambda a, b, c: sw.minimum_gradient_stiffness(m(a, b, c)).efficiency,
)
fn = jax.jit(jax.vmap(fns[which]))
c0 = time.process_time()
lowered = fn.lower(n, k, g)
c1 = time.process_time()
compiled = lowered.compile()
c2 = time.process_time()
compiled(n, k, g).block_until_ready()
print(json.dumps(dict(trace_lower_cpu_s=c1 - c0, compile_cpu_s=c2 - c1)))
'''


def child(tree, program):
    # No persistent compilation cache: every child compiles from scratch.
    return run_in_tree(CHILD, tree, program, JAX_ENABLE_COMPILATION_CACHE="0")


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m benchmarks.studies.trace_cost")
    p.add_argument("old")
    p.add_argument("new")
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--programs", default=",".join(PROGRAMS))
    args = p.parse_args(argv)
    programs = [x.strip() for x in args.programs.split(",") if x.strip()]
    bad = [x for x in programs if x not in PROGRAMS]
    if bad:
        p.error(f"--programs: unknown program {bad[0]!r} (choose from {', '.join(PROGRAMS)})")
    runs = {(t, prog): [] for t in ("old", "new") for prog in programs}
    for r in range(args.rounds):
        for prog in programs:
            for t in ("old", "new"):
                runs[t, prog].append(child(os.path.abspath(getattr(args, t)), prog))
                print(f"round {r + 1} {prog} {t}: {runs[t, prog][-1]}", flush=True)
    print("\n| program | trace+lower CPU s old / new | ratio "
          "| XLA compile CPU s old / new | ratio |")
    print("|---|---:|---:|---:|---:|")
    totals = {"old": [0.0, 0.0], "new": [0.0, 0.0]}
    for prog in programs:
        cells = []
        for key_i, key in enumerate(("trace_lower_cpu_s", "compile_cpu_s")):
            old = statistics.median(x[key] for x in runs["old", prog])
            new = statistics.median(x[key] for x in runs["new", prog])
            totals["old"][key_i] += old
            totals["new"][key_i] += new
            cells.append(f"{old:.1f} / {new:.1f} | {new / old:.2f}")
        print(f"| {prog} | {' | '.join(cells)} |")
    (to, co), (tn, cn) = totals["old"], totals["new"]
    print(f"| all | {to:.1f} / {tn:.1f} | {tn / to:.2f} | {co:.1f} / {cn:.1f} | {cn / co:.2f} |")


if __name__ == "__main__":
    main(sys.argv[1:])
