"""Cost and accuracy of the step-response sweep analysis.

`python -m benchmarks.studies.step_cost [N]`: `jit(vmap(step_response))` with the sweeps' fixed-step
transient (`SWEEP_TRANSIENT`, 64 steps per period, 20% step) over N non-dimensional points
(default 512; N in [1, 10], K_hat in [0.8, 2], gamma 0.1), for 1 and for 40 periods after the
step: compile time and the median of 3 warm runs (`_harness`). The difference of the two runs
over 39 x 64 steps is the transient loop's cost per point per step; the 40-period run gives the
projected time of 1e4 points. With `N >= 10000` it also times the whole thing cold, compile
included, once: the W5 target (`python -m benchmarks --only W5` runs the same analysis).

`python -m benchmarks.studies.step_cost --accuracy`: the figures of `step_response`'s accuracy
paragraph: on 60 points (`N` 1..10, `K_hat` 0.8..2, `gamma` 0..0.3, 40 periods, 20% step), the
largest relative error of a per-period amplitude and of `transient_energy` against the adaptive
rtol-1e-10 transient (`TransientConfig()`, diffrax), and at how many points the rise periods
agree, for 32 to 256 fixed steps per period; the same for 64 parallel points; and the paper's
wing (30 -> 40 deg) against a scipy DOP853 transient.

`python -m benchmarks.studies.step_cost --baseline [N]`: the transient loop's cost per point per
step on the engine's scan against the fixed-step `diffrax.diffeqsolve` path (`transient`), same
process, N points (default 64).
"""

import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

import springwing_jax as sw
from springwing_jax import dynamics as dy
from springwing_jax.dynamics._step import SWEEP_TRANSIENT

from .._harness import compile_jit, time_warm

RATIO = 1.2


def _batch(config, periods=40):
    return jax.jit(jax.vmap(lambda s: dy.step_response(
        s, amplitude_ratio=RATIO, periods=periods, transient_config=config)))


def main(n=512):
    N, K = np.meshgrid(np.geomspace(1, 10, max(1, n // 16)), np.linspace(0.8, 2.0, 16),
                       indexing="ij")
    model = sw.NondimensionalSeries(jnp.asarray(N.ravel()), jnp.asarray(K.ravel()),
                                    jnp.full(N.size, 0.1))
    if N.size >= 10_000:
        # Cold: trace, compile and run once, as a sweep does (W5's target: under 60 s).
        t0 = time.perf_counter()
        out = jax.block_until_ready(_batch(SWEEP_TRANSIENT)(model))
        wall = time.perf_counter() - t0
        ok = int(np.asarray(out.converged).sum())
        print(f"cold, compile included: {N.size} points, 40 periods: {wall:.1f} s "
              f"({ok}/{N.size} converged; target < 60 s: {'met' if wall < 60 else 'missed'})",
              flush=True)
    runs = {}
    for periods in (1, 40):
        compiled, ctime = compile_jit(_batch(SWEEP_TRANSIENT, periods), model)
        _, timing = time_warm(compiled, model, repeats=3)
        runs[periods] = timing["median_s"]
        print(f"periods={periods} points={N.size} compile={ctime['total_s']:.1f} s "
              f"run={runs[periods]:.3f} s ({runs[periods] / N.size * 1e3:.3f} ms per point)",
              flush=True)
    steps = 39 * SWEEP_TRANSIENT.steps_per_period
    per_step = (runs[40] - runs[1]) / (N.size * steps)
    print(f"transient loop: {per_step * 1e9:.0f} ns per point per step; "
          f"1e4 points, 40 periods: about {runs[40] / N.size * 1e4:.1f} s plus compile")


def accuracy():
    for cls, label in ((sw.NondimensionalSeries, "series"), (sw.NondimensionalParallel,
                                                             "parallel")):
        if label == "series":
            grid = np.meshgrid(np.geomspace(1, 10, 5), np.linspace(0.8, 2.0, 4),
                               np.array([0.0, 0.15, 0.3]), indexing="ij")
        else:
            grid = np.meshgrid(np.geomspace(1, 10, 4), np.linspace(0.8, 2.0, 4),
                               np.array([0.0, 0.1, 0.2, 0.3]), indexing="ij")
        n, k, g = (jnp.asarray(x.ravel()) for x in grid)
        model = cls(n, k, g)
        ref = jax.block_until_ready(_batch(dy.TransientConfig())(model))
        ok = np.asarray(ref.converged)
        print(f"{label}: {n.size} points, adaptive reference converged at {ok.sum()}",
              flush=True)
        for spp in (32, 64, 96, 128, 192, 256):
            out = jax.block_until_ready(_batch(dy.TransientConfig(steps_per_period=spp))(model))
            amp = np.abs(np.asarray(out.amplitudes) / np.asarray(ref.amplitudes) - 1)[ok]
            energy = np.abs(np.asarray(out.transient_energy)
                            / np.asarray(ref.transient_energy) - 1)[ok]
            same = np.sum((np.asarray(out.rise_periods_63) == np.asarray(ref.rise_periods_63))
                          & (np.asarray(out.rise_periods_90) == np.asarray(ref.rise_periods_90)))
            print(f"  {spp:3d} steps/period: amplitudes {np.max(amp):.1e} rel, transient_energy "
                  f"{np.max(energy):.1e} rel, rise periods equal at {same}/{n.size}, converged "
                  f"{int(np.asarray(out.converged).sum())}", flush=True)


    _paper_wing()


def _paper_wing():
    """The paper's wing stepped from 30 to 40 deg of motor amplitude against a scipy DOP853
    transient (rtol 1e-12) of the scipy baselines' equation (`_baselines._scipy_rhs`, no package
    code): the old orbit reached by 80 periods from rest, each period's first harmonic a
    Simpson quadrature of 4001 dense samples."""
    from scipy.integrate import simpson, solve_ivp

    from .._baselines import _scipy_rhs

    inertia, k, drag, loss, f = 11.5e-3, 0.416, 1.07e-3, 0.1, 1.0
    a0, a1, periods = np.deg2rad(30.0), np.deg2rad(40.0), 40
    w = 2 * np.pi * f

    def scipy_run(amplitude, y0, t_end):
        _, rhs, _ = _scipy_rhs(dict(inertia=inertia, stiffness=k, drag=drag, loss=loss,
                                    motor_amplitude=amplitude, frequency=f))
        return solve_ivp(rhs, (0.0, t_end), y0, method="DOP853", rtol=1e-12, atol=1e-13,
                         dense_output=True)

    def harmonic(run, k0):
        t = np.linspace(k0, k0 + 1, 4001)
        th = run.sol(t)[0]
        return np.hypot(2 * simpson(th * np.sin(w * t), x=t), 2 * simpson(th * np.cos(w * t), x=t))

    settle = scipy_run(a0, [0.0, 0.0], 80.0)
    run = scipy_run(a1, settle.y[:, -1], float(periods))
    ref = np.array([harmonic(run, j) for j in range(periods)])
    wing = sw.SeriesSpringWing(inertia, k, drag, loss, a0, f)
    for spp in (64, 256):
        r = dy.step_response_jit(wing, a1, periods=periods,
                                 transient_config=dy.TransientConfig(steps_per_period=spp))
        err = np.max(np.abs(np.asarray(r.amplitudes) / ref - 1))
        print(f"paper's wing 30 -> 40 deg, {spp} steps/period: amplitudes {err:.1e} rel of the "
              f"scipy DOP853 transient", flush=True)


def baseline(n=64):
    """The transient loop's cost per point per step on the engine's scan against the fixed-step
    `diffrax.diffeqsolve` of `transient` (the step response's path before), same process,
    same points, same steady states."""
    from springwing_jax.dynamics._step import (
        _diffrax_transient,
        _steady_pair,
        _tableau,
        fixed_step_transient,
    )

    N, K = np.meshgrid(np.geomspace(1, 10, max(1, n // 8)), np.linspace(0.8, 2.0, 8),
                       indexing="ij")
    model = sw.NondimensionalSeries(jnp.asarray(N.ravel()), jnp.asarray(K.ravel()),
                                    jnp.full(N.size, 0.1))
    config, spp = sw.SolverConfig(), SWEEP_TRANSIENT.steps_per_period

    def transient_of(path, periods):
        def one(m):
            system, old, new, (phase0, p0), _, _, _ = _steady_pair(m, None, RATIO, config)
            tau0 = jnp.mod(phase0, 2 * jnp.pi) - 2 * jnp.pi
            if path == "scan":
                return fixed_step_transient(system.canonical(), new / old, tau0, p0, periods,
                                            spp, _tableau("dopri8"))
            return _diffrax_transient(system, new, tau0, p0, periods, SWEEP_TRANSIENT, config)
        return jax.jit(jax.vmap(one))

    cost = {}
    for path in ("scan", "diffeqsolve"):
        runs = {}
        for periods in (1, 40):
            compiled, ctime = compile_jit(transient_of(path, periods), model)
            _, timing = time_warm(compiled, model, repeats=3)
            runs[periods] = timing["median_s"]
        cost[path] = (runs[40] - runs[1]) / (N.size * 39 * spp)
        print(f"{path}: {cost[path] * 1e9:.0f} ns per point per step ({N.size} points)",
              flush=True)
    print(f"diffeqsolve / scan: {cost['diffeqsolve'] / cost['scan']:.0f}x")


if __name__ == "__main__":
    from . import print_help_if_asked

    print_help_if_asked(__doc__, sys.argv)
    if sys.argv[1:] == ["--accuracy"]:
        accuracy()
    elif sys.argv[1:2] == ["--baseline"]:
        baseline(*(int(a) for a in sys.argv[2:3]))
    else:
        main(int(sys.argv[1]) if len(sys.argv) > 1 else 512)
