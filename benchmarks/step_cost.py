"""Cost of the step-response sweep analysis: `python -m benchmarks.step_cost [N]`.

`jit(vmap(step_response))` with the sweeps' fixed-step transient (`SWEEP_TRANSIENT`, 64 steps
per period, 20% step) over N non-dimensional points (default 512; N in [1, 10], K_hat in
[0.8, 2], gamma 0.1), for 1 and for 40 periods after the step: compile time and the median of
3 warm runs (`_harness`). The difference of the two runs over 39 x 64 steps is the transient
loop's cost per point per step; `python -m benchmarks --only W5` times the whole 1e4-point analysis.
"""

import sys

import jax
import jax.numpy as jnp
import numpy as np

import springwing_jax as sw
from springwing_jax import dynamics as dy
from springwing_jax.dynamics._step import SWEEP_TRANSIENT

from ._harness import compile_jit, time_warm


def main(n=512):
    N, K = np.meshgrid(np.geomspace(1, 10, max(1, n // 16)), np.linspace(0.8, 2.0, 16),
                       indexing="ij")
    model = sw.NondimensionalSeries(jnp.asarray(N.ravel()), jnp.asarray(K.ravel()),
                                    jnp.full(N.size, 0.1))
    runs = {}
    for periods in (1, 40):
        fn = jax.jit(jax.vmap(lambda s, p=periods: dy.step_response(
            s, amplitude_ratio=1.2, periods=p, transient_config=SWEEP_TRANSIENT)))
        compiled, ctime = compile_jit(fn, model)
        _, timing = time_warm(compiled, model, repeats=3)
        runs[periods] = timing["median_s"]
        print(f"periods={periods} points={N.size} compile={ctime['total_s']:.1f} s "
              f"run={runs[periods]:.3f} s ({runs[periods] / N.size * 1e3:.3f} ms per point)",
              flush=True)
    steps = 39 * SWEEP_TRANSIENT.steps_per_period
    per_step = (runs[40] - runs[1]) / (N.size * steps)
    print(f"transient loop: {per_step * 1e6:.2f} us per point per step; "
          f"1e4 points, 40 periods: about {runs[40] / N.size * 1e4:.0f} s plus compile")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 512)
