"""Same-run comparison of two checkouts of the package on the W2 and W4 workloads.

`python -m benchmarks.compare_commits OLD_TREE NEW_TREE [--rounds 3] [--points 20000]` runs,
alternately, a child process per tree (PYTHONPATH=tree) that times the W2 non-dimensional map
(`jit(vmap(solve_point))`, warm, median of 5) and the W4 ratio (`jax.grad` of the efficiency
with respect to `K_hat` over the forward solve), and prints the medians over rounds with the
ratio new/old. Only the public API common to both versions is used.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys

CHILD = r'''
import json, sys, time
import jax, jax.numpy as jnp, numpy as np
import springwing_jax as sw
assert sw.__file__.startswith(sys.argv[1]), sw.__file__
n = int(sys.argv[2])
rng = np.random.default_rng(0)
N = jnp.asarray(rng.uniform(0.5, 10, n)); K = jnp.asarray(rng.uniform(0.3, 3, n))
G = jnp.asarray(rng.uniform(0, 0.5, n))
def eta(k, n, g):
    return sw.solve_point(sw.NondimensionalSeries(n, k, g)).efficiency
fwd = jax.jit(jax.vmap(lambda n, k, g: eta(k, n, g)))
grad = jax.jit(jax.vmap(jax.grad(eta)))
def timed(f, *args):
    f(*args).block_until_ready()
    ts = []
    for _ in range(5):
        t = time.perf_counter(); f(*args).block_until_ready(); ts.append(time.perf_counter() - t)
    return float(np.median(ts))
tf = timed(fwd, N, K, G)
tg = timed(grad, K, N, G)
print(json.dumps(dict(points_per_s=n / tf, grad_over_forward=tg / tf)))
'''


def run_in_tree(code, tree, *args, **env):
    """Run `code` (`python -c`) in a child process that imports the package from `tree`
    (`PYTHONPATH=tree`, CPU backend, extra environment `env`), with `tree` and `args` as its
    arguments; its last stdout line, parsed as JSON. A failure exits with its last stderr line."""
    env = dict(os.environ, PYTHONPATH=tree, JAX_PLATFORMS="cpu", **env)
    out = subprocess.run([sys.executable, "-c", code, tree, *map(str, args)], env=env,
                         capture_output=True, text=True, cwd=tree)
    if out.returncode:
        raise SystemExit(f"{tree} {' '.join(map(str, args))}: "
                         f"{out.stderr.strip().splitlines()[-1]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def child(tree, points):
    return run_in_tree(CHILD, tree, points)


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m benchmarks.compare_commits")
    p.add_argument("old")
    p.add_argument("new")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--points", type=int, default=20000)
    args = p.parse_args(argv)
    runs = {"old": [], "new": []}
    for r in range(args.rounds):
        for name in ("old", "new"):
            runs[name].append(child(os.path.abspath(getattr(args, name)), args.points))
            print(f"round {r + 1} {name}: {runs[name][-1]}", flush=True)
    med = {k: {m: statistics.median(x[m] for x in v) for m in v[0]} for k, v in runs.items()}
    for m in ("points_per_s", "grad_over_forward"):
        print(f"{m}: old {med['old'][m]:.4g}  new {med['new'][m]:.4g}  "
              f"new/old {med['new'][m] / med['old'][m]:.3f}")


if __name__ == "__main__":
    main()
