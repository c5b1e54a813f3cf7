"""Why did the error estimate miss the rectified work's error at some points, and what does not?

`python -m benchmarks.studies.estimate_cancellation [--steps 16] [--reference-steps 1024]`

The error estimate's quadrature part (`PeriodObservables.quadrature_residual`, docs/model.md
§5.10) compares, interval by interval, the NET motor work by the rectified work's quintic
Hermite quadrature with the integrator's. Until round 19 of benchmarks/README.md it summed the
differences `d_i` over the whole half period. The interpolant's error on one interval has the
sign of the solution's sixth derivative there, which changes sign over a period, so that sum
cancels the errors where the power is negative, which the rectified work does not take,
against those where it is positive. This study measures, at the floor resolution (`--steps`,
no refinement) and for a few points (round 15's exception, `N = 16.5, K_hat = 8.9, gamma =
0`, and comfortable points of the paper's region):

- the rectified motor work's true relative error (against the same engine at
  `--reference-steps`);
- `|sum_i d_i| / W+`, the signed sum over every interval (the estimate before round 19);
- `sum_i |d_i| / W+`, every interval without the cancellation;
- the engine's since round 19: `|sum_{P > 0 on i} d_i| + sum_{P changes sign on i} |d_i|`,
  over `W+` (`_rectified._piecewise_works`).

One process, non-dimensional series points, float64. Nothing is timed.
"""

import argparse

import jax.numpy as jnp
import numpy as np

import springwing_jax as sw
from springwing_jax import _rectified as rect
from springwing_jax._canonical import WORK_MOTOR
from springwing_jax._floquet import variations_start, with_variations
from springwing_jax._flow import tableau
from springwing_jax._integrate import integrate
from springwing_jax._steady import steady_state

POINTS = [(16.5, 8.9, 0.0), (3.6, 1.2, 0.0), (1.0, 0.5, 0.3), (30.0, 3.0, 0.0)]


def per_interval(point, steps):
    """`(W+, |sum d_i|, sum |d_i|, the engine's check)` of the half period of `point = (N,
    K_hat, gamma)` solved at `steps` steps per half period, no refinement. Each interval's
    works are the engine's own quadrature on it (`_interval_works`, the quintic Hermite
    interpolant between its nodes)."""
    model = sw.NondimensionalSeries(*map(jnp.asarray, point))
    ss = steady_state(model, sw.SolverConfig(steps=steps, max_substeps=1))
    p0 = ss.angle_start
    osc = ss.oscillator.from_reversal(p0)
    y0 = (p0,) + (jnp.zeros_like(p0),) * (osc.state_size - 1) + variations_start(p0)
    _, nodes = integrate(with_variations(osc, osc.rates), ss.phase_start, y0, float(np.pi),
                         steps, tableau(), save_nodes=True)
    params, at_nodes = rect._interval_parameters(osc, ss.phase_start, nodes)
    positive, net = (u[:, 0] for u in rect._interval_works(params, at_nodes, np.pi / steps))
    d = net - jnp.diff(nodes[WORK_MOTOR])
    _, engine = rect._piecewise_works(params, at_nodes, np.pi / steps, jnp.diff(nodes[WORK_MOTOR]))
    return (float(jnp.sum(positive)), float(jnp.abs(jnp.sum(d))), float(jnp.sum(jnp.abs(d))),
            float(engine))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=16)
    parser.add_argument("--reference-steps", type=int, default=1024)
    args = parser.parse_args(argv)
    print(f"floor: {args.steps} steps per half period; reference: {args.reference_steps}")
    print(f"{'N':>6} {'K_hat':>6} {'gamma':>5}  {'W+ error':>9}  {'|sum d|/W+':>10}  "
          f"{'sum|d|/W+':>9}  {'engine/W+':>9}")
    for point in POINTS:
        reference = per_interval(point, args.reference_steps)[0]
        work, signed, absolute, engine = per_interval(point, args.steps)
        print(f"{point[0]:6.3g} {point[1]:6.3g} {point[2]:5.2g}  {abs(work / reference - 1):9.2e}"
              f"  {signed / work:10.2e}  {absolute / work:9.2e}  {engine / work:9.2e}")


if __name__ == "__main__":
    main()
