"""The sweep chunk function with and without the engine's XLA:CPU compile options:
`python -m benchmarks.studies.chunk_options [N]`.

Times the sweep's own chunk function (`sweep._chunks.traced_chunk`, compiled with
`_integrate.compiler_options()`: 512-bit vectors) against the same `jit(vmap(solve_point))`
compiled with JAX's defaults, on N random points of the W2 box (default 4096), interleaved in
one process, CPU and wall time per point; and checks that every variable is bitwise equal.
"""

import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

import springwing_jax  # noqa: F401  (float64)
from springwing_jax._observable import as_array
from springwing_jax._parameters import make_model
from springwing_jax._point import solve_point
from springwing_jax._steady import SolverConfig
from springwing_jax.sweep import _chunks


def main(n=4096, rounds=2):
    rng = np.random.default_rng(0)
    values = {k: jnp.asarray(rng.uniform(lo, hi, n)) for k, (lo, hi) in dict(
        weis_fogh=(0.5, 20.0), reduced_stiffness=(0.3, 3.0), loss=(0.0, 0.4)).items()}
    tuned = _chunks.traced_chunk("steady_state", "series", "nondimensional", (), n)

    @jax.jit
    def plain(v):
        return jax.vmap(lambda m: solve_point(m, SolverConfig()))(
            make_model("series", "nondimensional", v))

    a = jax.block_until_ready(tuned(values))
    b = jax.block_until_ready(plain(values))
    same = all(np.array_equal(np.asarray(a[k]), np.asarray(as_array(getattr(b, k))),
                              equal_nan=True) for k in a)
    print(f"{len(a)} variables, bitwise equal: {same}")
    for _ in range(rounds):
        for name, fn in (("default options", plain), ("engine options", tuned)):
            cpu, wall = time.process_time(), time.perf_counter()
            for _ in range(3):
                jax.block_until_ready(fn(values))
            cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
            print(f"{name}: CPU {cpu / 3 / n * 1e6:.2f} us per point, "
                  f"wall {wall / 3 / n * 1e6:.2f} us per point", flush=True)


if __name__ == "__main__":
    from . import print_help_if_asked

    print_help_if_asked(__doc__, sys.argv)
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 4096)
