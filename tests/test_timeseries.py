"""`point_timeseries`: the steady period as time series, against an independent scipy trajectory.

The reference (`tests/reference/generate.py`: scipy DOP853 at rtol 1e-13, Newton on the full
period map; no package code) finds the periodic orbit of the same dimensional model (Lynch et
al., J. R. Soc. Interface 2021; `docs/model.md` §2) and is evaluated, with its dense output, at
the engine's own times (taken modulo the period). Angle, velocity and acceleration, every torque
(aero `Gamma|th'|th'`, elastic, structural, motor, inertial `I th''`) and the motor power,
computed from the REFERENCE trajectory with the model's definitions, must match the engine's at
every node to `RTOL` of each signal's peak. Nothing is compared with the engine's own values.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from reference.generate import System

import springwing_jax as sw

RTOL = 1e-8  # of each signal's peak (the README's 1e-8)

PARAMS = dict(inertia=11.5e-3, stiffness=0.416, drag=1.07e-3, loss=0.1, frequency=1.1)
CASES = {
    "series": (sw.SeriesSpringWing, True, math.radians(30.0)),
    "parallel": (sw.ParallelSpringWing, False, 0.05),
}


def _reference(series, drive, t):
    s = System(series, PARAMS["inertia"], PARAMS["stiffness"], PARAMS["drag"], PARAMS["loss"],
               drive, PARAMS["frequency"])
    y0, _, _ = s.steady_state()
    sol = s.integrate(s.rhs, y0, 0.0, s.period, 1e-15 * s.scale, dense_output=True)
    tm = np.mod(t, s.period)
    th, om = sol.sol(tm)
    acc = np.array([s.acceleration(ti, a, b) for ti, a, b in zip(tm, th, om)])
    motor = np.array([s.motor_torque(ti, a, b) for ti, a, b in zip(tm, th, om)])
    w = s.w
    if series:
        ph, phd = drive * np.sin(w * tm), drive * w * np.cos(w * tm)
        elastic = s.stiffness * (ph - th)
        structural = s.cs * (phd - om)
        power = motor * phd
    else:
        elastic = s.stiffness * th
        structural = s.cs * om
        power = motor * om
    return dict(angle=th, velocity=om, acceleration=acc, aero=s.drag * np.abs(om) * om,
                inertial=s.inertia * acc, elastic=elastic, structural=structural, motor=motor,
                motor_power=power)


@jax.jit
def _timeseries(model):
    return sw.point_timeseries(model)


@pytest.mark.parametrize("case", CASES)
@pytest.mark.slow
def test_timeseries_against_scipy_trajectory(case):
    cls, series, drive = CASES[case]
    fields = {k: jnp.asarray(v) for k, v in PARAMS.items()}
    fields["motor_amplitude" if series else "torque_amplitude"] = jnp.asarray(drive)
    ts = jax.device_get(_timeseries(cls(**fields)))
    t = np.asarray(ts["time"])
    period = 1 / PARAMS["frequency"]
    # One full period, increasing times.
    assert t[-1] - t[0] == pytest.approx(period, rel=1e-12)
    assert np.all(np.diff(t) > 0)
    ref = _reference(series, drive, t)
    for key, expected in ref.items():
        peak = np.max(np.abs(expected))
        err = np.max(np.abs(np.asarray(ts[key]) - expected)) / peak
        assert err < RTOL, (key, err)
