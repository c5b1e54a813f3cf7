"""Conservation of energy on the steady period, and the linear (drag-free) limit.

Over one steady period the spring and the inertia store no net energy, so the motor's net work
equals the aerodynamic plus the structural work (docs/model.md §4). The engine integrates the three
works as separate quadratures of separate integrands, so their balance is a genuine check of the
periodic orbit and of the quadratures, not an identity of the code.
"""

import numpy as np
import pytest
from helpers import batched, random_dimensional, solve_batch

import springwing_jax as sw

ENERGY_RTOL = 1e-8
RECTIFIED_RTOL = 1e-7
LINEAR_RTOL = 1e-8
POINTS = 200


def _random_nondimensional(rng, n):
    """Log-uniform N in [0.3, 30] and K_hat in [0.2, 5], uniform gamma in [0, 0.5], with a
    quarter of the points exactly undamped (gamma = 0)."""
    weis_fogh = np.exp(rng.uniform(np.log(0.3), np.log(30), n))
    reduced_stiffness = np.exp(rng.uniform(np.log(0.2), np.log(5), n))
    loss = np.where(rng.uniform(size=n) < 0.25, 0.0, rng.uniform(0, 0.5, n))
    return dict(weis_fogh=weis_fogh, reduced_stiffness=reduced_stiffness, loss=loss)


CASES = {
    "series": (sw.SeriesSpringWing, lambda rng: random_dimensional(rng, POINTS, True)),
    "parallel": (sw.ParallelSpringWing, lambda rng: random_dimensional(rng, POINTS, False)),
    "nondim-series": (sw.NondimensionalSeries, lambda rng: _random_nondimensional(rng, POINTS)),
    "nondim-parallel": (sw.NondimensionalParallel,
                        lambda rng: _random_nondimensional(rng, POINTS)),
}


@pytest.mark.parametrize("case", list(CASES))
def test_energy_balance(case):
    cls, sample = CASES[case]
    fields = sample(np.random.default_rng(list(CASES).index(case)))
    r = solve_batch(batched(cls, **fields))
    assert np.all(r.converged), f"{np.sum(~r.converged)} points did not converge"
    # The reported residual, and the balance recomputed from the separate works.
    assert np.max(np.abs(r.energy_residual)) < ENERGY_RTOL
    balance = (r.work_motor_net - r.work_aero - r.work_structural) / r.work_motor_net
    assert np.max(np.abs(balance)) < ENERGY_RTOL
    np.testing.assert_allclose(r.energy_residual, balance, rtol=0, atol=1e-14)
    # Every work is positive; rectification can only add work: W+ >= W_net, so eta <= 1. The
    # rectified work is a separate, piecewise quadrature, accurate to ~1e-8 at the default 16
    # steps: at near-resonant undamped parallel points, where P touches zero, it comes out up to
    # 1.7e-8 BELOW the net work (scipy reference: W+ - W_net = +1.4e-9 W_net; the gap closes
    # to 2e-10 at 32 steps). Hence the bound is asserted to RECTIFIED_RTOL, not to round-off.
    assert np.all(r.work_aero > 0)
    assert np.all(r.work_motor_net > 0)
    assert np.all(r.work_motor_positive >= r.work_motor_net * (1 - RECTIFIED_RTOL))
    assert np.all((r.efficiency > 0) & (r.efficiency <= 1 + RECTIFIED_RTOL))
    # No structural work without structural loss.
    undamped = fields["loss"] == 0
    assert undamped.any() and np.all(r.work_structural[undamped] == 0)
    assert np.all(r.work_structural[~undamped] > 0)
    # The batch does cover the parameter box it was drawn from.
    assert r.weis_fogh.min() < 0.6 and r.weis_fogh.max() > 15


# The drag-free limit: with Gamma -> 0 both models are linear oscillators with the viscous
# coefficient gamma k / w, whose steady state is known in closed form. The drag's relative effect
# on the amplitude is about Gamma w th0 / (gamma k): with Gamma = 1e-12 N m s^2 it is still
# 2.5e-8 at the near-resonant point below (th0 = 15 rad), measurably above 1e-8, so the tests use
# Gamma = 1e-16 (effect < 1e-11) and Gamma = 0 exactly (allowed: drag is only non-negative).
LINEAR_DRAGS = [0.0, 1e-16]
LINEAR_POINTS = [
    # (inertia, stiffness, loss, drive, frequency)
    (1.0e-2, 0.4, 0.1, 0.3, 1.0),
    (1.0e-2, 0.4, 0.05, 0.3, 1.0065),  # close to the natural frequency 1.0066 Hz
    (2.0, 30.0, 0.5, 0.6, 0.4),
    (1.0e-4, 1.5, 0.2, 0.02, 25.0),
    (3.0e-2, 0.2, 0.3, 1.0, 2.5),
]


def _linear_fields(series, drag):
    inertia, stiffness, loss, drive, frequency = (np.array(c) for c in zip(*LINEAR_POINTS))
    fields = dict(inertia=inertia, stiffness=stiffness, drag=np.full_like(inertia, drag),
                  loss=loss, frequency=frequency)
    fields["motor_amplitude" if series else "torque_amplitude"] = drive
    return fields


@pytest.mark.parametrize("drag", LINEAR_DRAGS)
def test_linear_limit_parallel(drag):
    """`I th'' + (gamma k / w) th' + k th = T0 sin(w t)`: `th = Im(X e^{i w t})`,
    `X = T0 / (k - I w^2 + i gamma k)`; the structural work per period is `pi gamma k |X|^2`."""
    fields = _linear_fields(series=False, drag=drag)
    r = solve_batch(batched(sw.ParallelSpringWing, **fields))
    assert np.all(r.converged)
    w = 2 * np.pi * fields["frequency"]
    k, gamma = fields["stiffness"], fields["loss"]
    x = fields["torque_amplitude"] / (k - fields["inertia"] * w**2 + 1j * gamma * k)
    np.testing.assert_allclose(r.wing_amplitude, np.abs(x), rtol=LINEAR_RTOL)
    np.testing.assert_allclose(r.phase, np.angle(x), rtol=0, atol=LINEAR_RTOL)
    work = np.pi * gamma * k * np.abs(x) ** 2
    np.testing.assert_allclose(r.work_structural, work, rtol=LINEAR_RTOL)
    np.testing.assert_allclose(r.work_motor_net, work, rtol=LINEAR_RTOL)
    assert np.all(r.efficiency < 1e-10)  # no aerodynamic work to speak of


@pytest.mark.parametrize("drag", LINEAR_DRAGS)
def test_linear_limit_series(drag):
    """`I th'' = k (1 + i gamma)(ph - th)` in complex amplitudes: `th = Im(X e^{i w t})`,
    `X / ph0 = k (1 + i gamma) / (k (1 + i gamma) - I w^2)`; structural work per period
    `pi gamma k |ph0 - X|^2`."""
    fields = _linear_fields(series=True, drag=drag)
    r = solve_batch(batched(sw.SeriesSpringWing, **fields))
    assert np.all(r.converged)
    w = 2 * np.pi * fields["frequency"]
    spring = fields["stiffness"] * (1 + 1j * fields["loss"])
    ph0 = fields["motor_amplitude"]
    x = ph0 * spring / (spring - fields["inertia"] * w**2)
    np.testing.assert_allclose(r.wing_amplitude, np.abs(x), rtol=LINEAR_RTOL)
    np.testing.assert_allclose(r.gain, np.abs(x) / ph0, rtol=LINEAR_RTOL)
    np.testing.assert_allclose(r.phase, np.angle(x), rtol=0, atol=LINEAR_RTOL)
    work = np.pi * fields["loss"] * fields["stiffness"] * np.abs(ph0 - x) ** 2
    np.testing.assert_allclose(r.work_structural, work, rtol=LINEAR_RTOL)
    np.testing.assert_allclose(r.work_motor_net, work, rtol=LINEAR_RTOL)
    assert np.all(r.efficiency < 1e-10)  # no aerodynamic work to speak of
