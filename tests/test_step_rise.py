"""The step response's rise periods: the counting itself on synthetic per-period fractions, and
`step_response` against an independent scipy transient on systems whose fraction of the change
crosses 50% and 63% in different periods, so that the 63% threshold (not some other level
between the per-period fractions) decides `rise_periods_63`.

The brute-force case of `tests/test_dynamics.py` (the paper's wing, 30 -> 40 deg at 1 Hz) has
its fraction at 0.41 after period 1 and 0.87 after period 2: every level above 0.41 and up to
0.87 gives the same count there, so it cannot tell 63% from 50%."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import springwing_jax as sw
from springwing_jax import dynamics as dy
from springwing_jax.dynamics._step import _first_period

PERIODS = 40  # as in test_dynamics.py: one compilation of `step_response_jit` for both files


# --- the counting, on synthetic fractions ---------------------------------------------------

@pytest.mark.parametrize(
    "fraction, level, expected",
    [
        ([0.2, 0.63, 0.8], 0.63, 2.0),  # exactly at the level in a period: that period
        ([0.2, np.nextafter(0.63, 0.0), 0.8], 0.63, 3.0),  # just below: the next one
        ([0.95, 0.99, 1.0], 0.63, 1.0),  # counted from 1: the first period after the step
        ([0.1, 0.3, 0.5, 0.7], 0.63, 4.0),  # in the last period of the run
        ([0.1, 0.2, 0.3], 0.63, np.nan),  # never within the run
        ([0.1, 0.2, 0.3], 0.9, np.nan),
        ([0.5, 1.3, 0.4, 0.95, 1.0], 0.9, 2.0),  # overshoot, then below again: the first
        ([0.5, 1.3, 0.4, 0.95, 1.0], 0.63, 2.0),
        ([-0.2, 0.1, 0.65], 0.63, 3.0),  # moving away from the new amplitude first
        ([0.55, 0.62, 0.64, 0.89, 0.91], 0.63, 3.0),
        ([0.55, 0.62, 0.64, 0.89, 0.91], 0.9, 5.0),
        ([0.55, 0.62, 0.64, 0.89, 0.91], 0.5, 1.0),
    ],
)
def test_first_period_on_synthetic_fractions(fraction, level, expected):
    got = float(_first_period(jnp.asarray(fraction), level))
    if np.isnan(expected):
        assert np.isnan(got)
    else:
        assert got == expected


def test_first_period_under_jit_and_vmap():
    """Per row of a batch (the sweeps vmap the step response), compiled."""
    fractions = jnp.asarray([[0.1, 0.5, 0.7, 0.95],
                             [0.7, 0.9, 1.1, 1.0],
                             [0.1, 0.2, 0.3, 0.4],
                             [0.3, 0.63, 0.2, 0.9]])
    got = jax.jit(jax.vmap(lambda f: jnp.stack([_first_period(f, 0.63),
                                                _first_period(f, 0.9)])))(fractions)
    expected = np.array([[3.0, 4.0], [1.0, 2.0], [np.nan, np.nan], [2.0, 4.0]])
    np.testing.assert_array_equal(np.asarray(got), expected)


# --- the physics: cases where the threshold decides the count --------------------------------

WING = dict(inertia=11.5e-3, stiffness=0.416)
# (drag, loss, frequency, amplitude before, amplitude after (deg)). Both step down from 30 deg:
# a slow rise (fraction about 0.18, 0.57, 0.78, 0.90, 0.97: 50% in period 2, 63% in period 3)
# and an overshooting one below resonance (0.57, 0.98, 1.07: 50% in period 1, 63% in 2).
CASES = {
    "slow rise": (0.5e-3, 0.03, 1.0, 30.0, 20.0),
    "overshoot": (1.07e-3, 0.1, 0.8, 30.0, 20.0),
}


def _rhs(drag, loss, frequency, amplitude):
    """The dimensional series equation (docs/model.md), written out here with no package code,
    with the period's Fourier integrals of the wing angle as two more states."""
    inertia, k = WING["inertia"], WING["stiffness"]
    w = 2 * np.pi * frequency

    def rhs(t, y):
        s, c = np.sin(w * t), np.cos(w * t)
        torque = k * (amplitude * s - y[0]) + loss * k / w * (amplitude * w * c - y[1])
        return [y[1], (torque - drag * abs(y[1]) * y[1]) / inertia, y[0] * s, y[0] * c]

    return rhs


def _periods(rhs, y, frequency, start, count):
    """`count` periods from the period boundary `start` and state `y`, each with its Fourier
    integrals started at zero: the first-harmonic amplitudes and the end state."""
    period = 1 / frequency
    amps = []
    for n in range(start, start + count):
        sol = solve_ivp(rhs, (n * period, (n + 1) * period), [y[0], y[1], 0.0, 0.0],
                        method="DOP853", rtol=1e-12, atol=1e-14)
        y = sol.y[:2, -1]
        amps.append(2 / period * np.hypot(sol.y[2, -1], sol.y[3, -1]))
    return np.array(amps), y


def _settled(rhs, frequency, tol=1e-12, max_periods=3000):
    """From rest, period by period, until the state at the period boundary repeats to `tol`
    (relative): the boundary state and the amplitude of the periodic orbit."""
    y = np.zeros(2)
    for n in range(max_periods):
        amp, y_new = _periods(rhs, y, frequency, n, 1)
        change = np.max(np.abs(y_new - y)) / np.max(np.abs(y_new))
        y = y_new
        if change < tol and n > 3:
            return y, float(amp[0]), n + 1
    raise RuntimeError("the scipy reference did not settle")


@functools.cache
def _scipy_step(case):
    """The step response by scipy alone: settle on the old orbit from rest, step the drive
    amplitude at a period boundary (drive phase 0), integrate `PERIODS` periods; the new
    orbit's amplitude from its own settled run from rest."""
    drag, loss, frequency, a0, a1 = CASES[case]
    old, new = (_rhs(drag, loss, frequency, np.deg2rad(a)) for a in (a0, a1))
    y_old, before, _ = _settled(old, frequency)
    _, after, _ = _settled(new, frequency)
    amps, _ = _periods(new, y_old, frequency, 0, PERIODS)
    return amps, before, after, (amps - before) / (after - before)


def _first(fraction, level):
    return 1 + int(np.argmax(fraction >= level))


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES)
def test_rise_periods_where_the_threshold_decides_the_count(case):
    """Rise periods against the scipy transient's own count, on systems where a level of 50%
    would give another count than 63%; per-period amplitudes and the steady amplitudes to
    1e-8 (relative)."""
    amps, before, after, fraction = _scipy_step(case)
    # The case discriminates, and the counts are not decided by the last digits: no reference
    # fraction is within 1e-3 of a level.
    assert _first(fraction, 0.5) < _first(fraction, 0.63)
    for level in (0.5, 0.63, 0.9):
        assert np.min(np.abs(fraction - level)) > 1e-3

    drag, loss, frequency, a0, a1 = CASES[case]
    model = sw.SeriesSpringWing(
        motor_amplitude=jnp.asarray(np.deg2rad(a0)),
        **{k: jnp.asarray(v, dtype=float) for k, v in
           dict(WING, drag=drag, loss=loss, frequency=frequency).items()})
    r = dy.step_response_jit(model, jnp.asarray(np.deg2rad(a1)), periods=PERIODS)
    assert bool(r.converged) and bool(r.settled)
    np.testing.assert_allclose(np.asarray(r.amplitudes), amps, rtol=1e-8)
    assert abs(float(r.amplitude_before) / before - 1) < 1e-8
    assert abs(float(r.amplitude_after) / after - 1) < 1e-8
    assert float(r.rise_periods_63) == _first(fraction, 0.63)
    assert float(r.rise_periods_90) == _first(fraction, 0.9)
    assert abs(float(r.overshoot) - max(fraction.max() - 1, 0.0)) < 1e-6
