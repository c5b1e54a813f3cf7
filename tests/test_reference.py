"""The engine against an independent scipy reference (`helpers.scipy_reference`).

The reference integrates the DIMENSIONAL equations of spec section 1 from rest with
`solve_ivp(DOP853, rtol=1e-10)` until the period-boundary state repeats, and measures the last
period on 20000 samples. It shares no code with the package. Its own accuracy, measured by
tightening its settling tolerance (1e-11 -> 1e-12) and sampling (20000 -> 80000 samples), is
about 1e-9 in amplitude and phase (settling) and 3e-8 in the efficiency (linear interpolation
of the rectified-power crossings), so every comparison below is asserted to 1e-6 relative
(phase: 1e-6 rad absolute); the engine in fact agrees to those reference errors.

Points are spread over `N` in [0.3, 30], `K_hat` in [0.2, 5], `gamma` in [0, 0.5], with and
without structural damping. Lightly damped points (gamma = 0, large N, K_hat near resonance) take
the reference thousands of periods to settle from rest (e.g. the non-dimensional series point
N = 10, K_hat = 0.5, gamma = 0 needs ~1600 periods, 5 s); the table keeps to points that settle
in under about 1 s (at most ~130 periods), which is why its undamped points have either small N
or a K_hat far from resonance.
"""

import jax
import numpy as np
import pytest
from helpers import (
    batched,
    dimensional_equivalent,
    scipy_reference,
    solve_batch,
    wrapped,
)

import springwing_jax as sw

RTOL = 1e-6  # relative, gain / amplitude / efficiency / works
PHASE_ATOL = 1e-6  # rad

# Dimensional points as (inertia kg m^2, frequency Hz, drive, K_hat, c, gamma). The drive is the
# motor amplitude in rad (series) or the torque amplitude in N m (parallel); `c = Gamma s / I`
# is the canonical drag on the drive's angle scale `s` (motor amplitude, or T0 / (I w^2)), from
# which the drag Gamma is set. The emergent N (from the reference's amplitude) is in the comment.
SERIES_POINTS = [
    (7.0e-3, 1.2, 0.6, 1.0, 0.5, 0.0),  # N ~ 1.3, undamped, near resonance
    (2.3e-2, 0.8, 0.3, 0.2, 1.5, 0.1),  # N ~ 2.9, soft spring
    (1.15e-2, 2.0, 1.0, 5.0, 0.05, 0.0),  # N ~ 16, undamped, stiff spring
    (2.0, 0.3, 0.2, 1.3, 0.1, 0.3),  # N ~ 4.7, large inertia, slow
    (1.0e-4, 15.0, 0.8, 2.5, 5.0, 0.5),  # N ~ 0.30, small and fast, heavy damping
    (3.0e-2, 1.0, 0.4, 0.5, 0.035, 0.2),  # N ~ 29
]
PARALLEL_POINTS = [
    (7.0e-3, 1.2, 0.02, 1.0, 0.5, 0.0),  # N ~ 1.3, undamped, at resonance
    (2.3e-2, 0.8, 0.03, 0.4, 6.0, 0.0),  # N ~ 0.38, undamped
    (2.0, 0.3, 4.0, 1.5, 0.1, 0.3),  # N ~ 7.5
    (1.0e-4, 15.0, 0.01, 0.6, 0.05, 0.5),  # N ~ 11
    (1.15e-2, 2.0, 0.5, 3.0, 0.07, 0.3),  # N ~ 29, stiff spring
]
# Non-dimensional points (N, K_hat, gamma), each checked through a dimensional realisation.
NONDIM_SERIES_POINTS = [(0.3, 1.0, 0.0), (3.6, float(np.sqrt(1 + 4 / 3.6**2)), 0.1),
                        (30.0, 2.0, 0.5)]
NONDIM_PARALLEL_POINTS = [(3.1, 1.0, 0.2), (30.0, 1.0, 0.3)]
# The dimensional realisation: any inertia, frequency and wing amplitude must give the same
# (N, K_hat, gamma) point; these are deliberately not the paper's values.
REALISATION = dict(inertia=0.0115, frequency=1.3, wing_amplitude=0.7)


def _dimensional(series, point):
    inertia, frequency, drive, k_hat, c, loss = point
    w = 2 * np.pi * frequency
    scale = drive if series else drive / (inertia * w**2)
    return dict(inertia=inertia, stiffness=k_hat * inertia * w**2, drag=c * inertia / scale,
                loss=loss, frequency=frequency,
                **{("motor_amplitude" if series else "torque_amplitude"): drive})


def _reference(series, p):
    drive = p["motor_amplitude"] if series else p["torque_amplitude"]
    return scipy_reference(series, p["inertia"], p["stiffness"], p["drag"], p["loss"], drive,
                           p["frequency"])


def _engine(cls, params):
    fields = {k: [p[k] for p in params] for k in params[0]}
    return solve_batch(batched(cls, **fields))


@pytest.fixture(scope="module")
def series_case():
    params = [_dimensional(True, p) for p in SERIES_POINTS]
    return params, _engine(sw.SeriesSpringWing, params)


@pytest.fixture(scope="module")
def parallel_case():
    params = [_dimensional(False, p) for p in PARALLEL_POINTS]
    return params, _engine(sw.ParallelSpringWing, params)


def _check_dimensional(series, params, result, i):
    p = params[i]
    ref = _reference(series, p)
    assert bool(result.converged[i])
    np.testing.assert_allclose(result.wing_amplitude[i], ref["amplitude"], rtol=RTOL)
    assert abs(wrapped(result.phase[i] - ref["phase"])) < PHASE_ATOL
    np.testing.assert_allclose(result.efficiency[i], ref["efficiency"], rtol=RTOL)
    np.testing.assert_allclose(result.work_aero[i], ref["work_aero"], rtol=RTOL)
    np.testing.assert_allclose(result.work_motor_net[i], ref["work_net"], rtol=RTOL)
    np.testing.assert_allclose(result.work_motor_positive[i], ref["work_pos"], rtol=RTOL)
    if p["loss"] > 0:
        np.testing.assert_allclose(result.work_structural[i], ref["work_struct"], rtol=RTOL)
    else:
        assert result.work_structural[i] == 0.0
    # The reported non-dimensional coordinates, from the definitions of spec section 2.
    w = 2 * np.pi * p["frequency"]
    np.testing.assert_allclose(result.reduced_stiffness[i],
                               p["stiffness"] / (p["inertia"] * w**2), rtol=1e-12)
    np.testing.assert_allclose(result.weis_fogh[i],
                               p["inertia"] / (p["drag"] * ref["amplitude"]), rtol=RTOL)
    if series:
        np.testing.assert_allclose(result.gain[i], ref["gain"], rtol=RTOL)
        np.testing.assert_allclose(result.forcing_amplitude[i], 1 / ref["gain"], rtol=RTOL)
    else:
        assert np.isnan(result.gain[i])  # no kinematic gain for a torque drive
        np.testing.assert_allclose(
            result.forcing_amplitude[i],
            p["torque_amplitude"] / (p["inertia"] * ref["amplitude"] * w**2), rtol=RTOL)


@pytest.mark.parametrize("i", range(len(SERIES_POINTS)))
def test_series_dimensional(series_case, i):
    params, result = series_case
    _check_dimensional(True, params, result, i)


@pytest.mark.parametrize("i", range(len(PARALLEL_POINTS)))
def test_parallel_dimensional(parallel_case, i):
    params, result = parallel_case
    _check_dimensional(False, params, result, i)


def test_reference_points_span_the_parameter_box(series_case, parallel_case):
    """The tables do cover the advertised ranges (the engine's N agrees with the reference's)."""
    n = np.concatenate([series_case[1].weis_fogh, parallel_case[1].weis_fogh])
    k = np.concatenate([series_case[1].reduced_stiffness, parallel_case[1].reduced_stiffness])
    assert n.min() < 0.35 and n.max() > 25
    assert k.min() < 0.25 and k.max() > 4.5


@pytest.mark.parametrize(
    "cls, point",
    [(sw.NondimensionalSeries, p) for p in NONDIM_SERIES_POINTS]
    + [(sw.NondimensionalParallel, p) for p in NONDIM_PARALLEL_POINTS],
)
def test_nondimensional(cls, point):
    """The solved forcing amplitude `A` drives a dimensional realisation to amplitude `th0`.

    Series: motor amplitude `A th0`; parallel: torque `A I th0 w^2`; with `Gamma = I/(N th0)` and
    `k = K_hat I w^2`. The reference must then settle at wing amplitude `th0`, with the engine's
    phase, efficiency and (series) gain `1/A`.
    """
    n, k_hat, loss = point
    series = cls is sw.NondimensionalSeries
    result = solve_batch(batched(cls, weis_fogh=[n], reduced_stiffness=[k_hat], loss=[loss]))
    result = jax.tree.map(lambda x: x[0], result)
    assert bool(result.converged)
    # By construction: unit wing amplitude, and the point's own coordinates returned.
    np.testing.assert_allclose(result.wing_amplitude, 1.0, rtol=1e-12)
    np.testing.assert_allclose(result.weis_fogh, n, rtol=1e-12)
    np.testing.assert_allclose(result.reduced_stiffness, k_hat, rtol=1e-12)

    a = float(result.forcing_amplitude)
    p = {k: float(v) for k, v in
         dimensional_equivalent(series, n, k_hat, loss, a, **REALISATION).items()}
    ref = _reference(series, p)
    th0 = REALISATION["wing_amplitude"]
    np.testing.assert_allclose(ref["amplitude"], th0, rtol=RTOL)
    assert abs(wrapped(result.phase - ref["phase"])) < PHASE_ATOL
    np.testing.assert_allclose(result.efficiency, ref["efficiency"], rtol=RTOL)
    # Non-dimensional works are in units of I w^2 th0^2.
    unit = p["inertia"] * (2 * np.pi * p["frequency"]) ** 2 * th0**2
    np.testing.assert_allclose(result.work_aero, ref["work_aero"] / unit, rtol=RTOL)
    np.testing.assert_allclose(result.work_motor_positive, ref["work_pos"] / unit, rtol=RTOL)
    if series:
        np.testing.assert_allclose(result.gain, ref["gain"], rtol=RTOL)
        np.testing.assert_allclose(result.gain, 1 / a, rtol=1e-12)
