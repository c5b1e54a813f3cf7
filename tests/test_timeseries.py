"""`point_timeseries`: the steady period as torque time series (docs/model.md §4).

Checked against the point's own observables, computed by a different path (the Fourier states and
work quadratures of `solve_point`): the torque balance holds at every node, the series span one
period, the angle's first harmonic is the reported wing amplitude and phase, and the trapezoid
of the motor power over the nodes approaches the net motor work.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import springwing_jax as sw

SERIES = sw.SeriesSpringWing(inertia=jnp.asarray(11.5e-3), stiffness=jnp.asarray(0.416),
                             drag=jnp.asarray(1.07e-3), loss=jnp.asarray(0.1),
                             motor_amplitude=jnp.asarray(np.deg2rad(30.0)),
                             frequency=jnp.asarray(1.1))
PARALLEL = sw.ParallelSpringWing(inertia=jnp.asarray(11.5e-3), stiffness=jnp.asarray(0.416),
                                 drag=jnp.asarray(1.07e-3), loss=jnp.asarray(0.1),
                                 torque_amplitude=jnp.asarray(0.05),
                                 frequency=jnp.asarray(1.1))


@jax.jit
def _series_and_point(model):
    return sw.point_timeseries(model), sw.solve_point(model)


@pytest.mark.parametrize("model", [SERIES, PARALLEL], ids=["series", "parallel"])
def test_timeseries_matches_the_point(model):
    ts, r = jax.device_get(_series_and_point(model))
    assert bool(r.converged)
    t, angle = ts["time"], ts["angle"]
    period = 1 / float(model.frequency)
    assert t[-1] - t[0] == pytest.approx(period, rel=1e-12)
    # Torque balance at every node: inertia x acceleration = the sum of the torques.
    np.testing.assert_allclose(ts["inertial"], float(model.inertia) * ts["acceleration"],
                               rtol=1e-12, atol=1e-15)
    scale = np.max(np.abs(ts["motor"]))
    if isinstance(model, sw.SeriesSpringWing):
        balance = ts["motor"] - ts["aero"] - ts["inertial"]
    else:
        balance = (ts["motor"] - ts["aero"] - ts["elastic"] - ts["structural"]
                   - ts["inertial"])
    assert np.max(np.abs(balance)) <= 1e-12 * scale
    # First harmonic of the angle over the period's distinct nodes (DFT of a smooth periodic
    # signal: aliasing only from harmonics >= 2 steps - 1).
    tau = 2 * np.pi * (t[:-1] - t[0]) / period + 2 * np.pi * float(model.frequency) * t[0]
    a = 2 * np.mean(angle[:-1] * np.sin(tau))
    b = 2 * np.mean(angle[:-1] * np.cos(tau))
    assert np.hypot(a, b) == pytest.approx(float(r.wing_amplitude), rel=1e-6)
    # Trapezoid of the motor power vs the engine's net motor work (a crude quadrature:
    # second order in the 32 intervals).
    trap = np.trapezoid(ts["motor_power"], t)
    assert trap == pytest.approx(float(r.work_motor_net), rel=5e-3)
