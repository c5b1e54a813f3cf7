"""Do XLA:CPU flags buy back the refined solve's compile time?

`python -m benchmarks.studies.xla_flags [--flags "--xla_llvm_disable_expensive_passes=true"]`

Compiles, from its lowering, `jax.grad` of the efficiency through `solve_point` (the paper's
series rig) and `jit(vmap(solve_point))` of a 40 x 40 non-dimensional (N, K_hat) map, once
in a child process with `XLA_FLAGS` empty and once with `--flags`, and prints each compile's
wall time, the map's warm run and the results (so that a flag that changes the numbers shows).
Interleave several calls on a quiet host: the compile times drift with the host's load.
"""

import argparse
import os
import subprocess
import sys

CHILD = r'''
import time, jax, jax.numpy as jnp, numpy as np
import springwing_jax as sw

def efficiency(k):
    return sw.solve_point(sw.SeriesSpringWing(11.5e-3, k, 1.07e-3, 0.1, jnp.deg2rad(30.0),
                                              1.0)).efficiency

lowered = jax.jit(jax.grad(efficiency)).trace(0.416).lower()
t = time.perf_counter(); grad = lowered.compile(); t_grad = time.perf_counter() - t
g = grad(0.416)
N, K = np.meshgrid(np.linspace(0.5, 10, 40), np.linspace(0.3, 3, 40))
m = sw.NondimensionalSeries(jnp.asarray(N.ravel()), jnp.asarray(K.ravel()), jnp.full(N.size, 0.1))
lowered = jax.jit(jax.vmap(sw.solve_point)).trace(m).lower()
t = time.perf_counter(); solve = lowered.compile(); t_map = time.perf_counter() - t
jax.block_until_ready(solve(m))
t = time.perf_counter(); r = solve(m); jax.block_until_ready(r); t_run = time.perf_counter() - t
print(f"grad compile {t_grad:.1f} s  map compile {t_map:.1f} s  map run {t_run:.3f} s  "
      f"grad {float(g)!r}  sum of efficiencies {float(np.sum(r.efficiency))!r}")
'''


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--flags", default="--xla_llvm_disable_expensive_passes=true")
    args = parser.parse_args(argv)
    for flags in ("", args.flags):
        env = dict(os.environ, XLA_FLAGS=flags)
        out = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True,
                             text=True, check=True).stdout.strip().splitlines()[-1]
        print(f"XLA_FLAGS={flags!r}: {out}")


if __name__ == "__main__":
    main()
