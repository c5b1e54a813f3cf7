"""What does the error estimate's per-interval quadrature check cost W2? In one process.

`python -m benchmarks.studies.estimate_cost [--points 20000] [--rounds 9]`

Times, alternately in the same process, W2's workload (`jit(vmap(solve_point))` of the
non-dimensional series model, `N` in [0.5, 10], `K_hat` in [0.3, 3], `gamma` in [0, 0.5], the
points of `benchmarks.compare_commits`) with the engine as shipped, and with the check's
integrator side removed (`_rectified._integrator_net_work` replaced by zeros and the check by
zero, so XLA drops its computation): the price of the check, with nothing else different.
Both are traced from the same modules; the second's estimates are not the engine's (only its
time is used). Prints the medians and the ratio.
"""

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

import springwing_jax as sw
from springwing_jax import _rectified as rect


def _without_check(params, at_nodes, h, integrator_net, factors=rect._factors):
    total, net = rect._interval_works(params, at_nodes, h, factors)
    return rect._sum_rows(total), jax.lax.stop_gradient(0.0 * rect._sum_rows(net))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=20000)
    parser.add_argument("--rounds", type=int, default=9)
    args = parser.parse_args(argv)
    rng = np.random.default_rng(0)
    n = args.points
    args_ = (jnp.asarray(rng.uniform(0.5, 10, n)), jnp.asarray(rng.uniform(0.3, 3, n)),
             jnp.asarray(rng.uniform(0, 0.5, n)))
    shipped = (rect._piecewise_works, rect._integrator_net_work)
    variants = {}
    for name, patch in (("with the check", shipped),
                        ("without", (_without_check,
                                     lambda osc, tau0, nodes: jnp.zeros_like(nodes[0][:-1])))):
        rect._piecewise_works, rect._integrator_net_work = patch
        f = jax.jit(jax.vmap(
            lambda a, b, c: sw.solve_point(sw.NondimensionalSeries(a, b, c)).efficiency))
        f(*args_).block_until_ready()  # traced and compiled with this variant's functions
        variants[name] = f
    rect._piecewise_works, rect._integrator_net_work = shipped
    times = {name: [] for name in variants}
    for _ in range(args.rounds):
        for name, f in variants.items():
            t = time.perf_counter()
            f(*args_).block_until_ready()
            times[name].append(time.perf_counter() - t)
    for name, ts in times.items():
        print(f"{name:>15}: {n / np.median(ts):9,.0f} points/s  "
              + " ".join(f"{t:.3f}" for t in ts))
    ratio = np.median(times["without"]) / np.median(times["with the check"])
    print(f"speed with the check / without: {ratio:.3f}")


if __name__ == "__main__":
    main()
