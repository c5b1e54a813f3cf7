"""Resonance and quality factor against the independent scipy reference."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import scipy_reference
from scipy.optimize import minimize_scalar

import springwing_jax as sw
from springwing_jax import polyfit_resonance, resonance

INERTIA, K, GAMMA = 11.5e-3, 0.416, 1.07e-3
CASES = [  # (loss, motor amplitude in degrees)
    (0.1, 30.0),
    (0.0, 1.0),
    (0.0, 2.0),
]


@pytest.fixture(scope="module")
def results():
    """The cases' `Resonance`s, stacked. One `resonance_jit` call per case: the scalar program
    the CLI tests compare with (`test_cli_analyses.py`), so the session compiles it once."""
    def system(loss, amp_deg):
        return sw.SeriesSpringWing(*(jnp.asarray(x, dtype=jnp.float64) for x in (
            INERTIA, K, GAMMA, loss, np.deg2rad(amp_deg), 1.0)))

    found = [sw.resonance_jit(system(*c)) for c in CASES]
    return jax.tree.map(lambda *x: jnp.stack(x), *found)


def _ref_gain(loss, amp_deg, f):
    return scipy_reference(True, INERTIA, K, GAMMA, loss, np.deg2rad(amp_deg), f)["gain"]


def test_converged(results):
    assert bool(jnp.all(results.converged))


def test_peak_against_scipy_reference(results):
    """The reference gain curve is stationary at the engine's resonant frequency.

    A scalar maximiser of the reference cannot place a peak to 1e-6 (the reference's 1e-9 noise
    allows ~3e-5 of flatness), so the reference's own slope at `f_r` is measured instead: a
    Richardson-extrapolated central difference (error O(d^4)) and the curvature give the offset
    `-g'/g''` of the reference peak from the engine's, which must be below 1e-6 relative.
    """
    loss, amp = CASES[0]
    f_r = float(results.resonant_frequency[0])
    d = 2e-3 * f_r
    g = {j: _ref_gain(loss, amp, f_r + j * d) for j in (-2, -1, 0, 1, 2)}
    slope_d = (g[1] - g[-1]) / (2 * d)
    slope_2d = (g[2] - g[-2]) / (4 * d)
    slope = (4 * slope_d - slope_2d) / 3
    curvature = (g[1] + g[-1] - 2 * g[0]) / d**2
    assert curvature < 0
    assert abs(slope / curvature) / f_r < 1e-6
    # And a bounded scalar maximiser of the reference agrees to its own resolution.
    ref = minimize_scalar(lambda f: -_ref_gain(loss, amp, f), bounds=(0.97 * f_r, 1.03 * f_r),
                          method="bounded", options={"xatol": 1e-8})
    assert abs(f_r / ref.x - 1) < 1e-4
    assert abs(float(results.peak_gain[0]) / -ref.fun - 1) < 1e-8


def test_half_maximum_frequencies_against_scipy(results):
    # The engine's half-maximum frequencies are where the REFERENCE gain is half its peak.
    loss, amp = CASES[0]
    peak = _ref_gain(loss, amp, float(results.resonant_frequency[0]))
    for name in ("lower_frequency", "upper_frequency"):
        f = float(getattr(results, name)[0])
        assert abs(_ref_gain(loss, amp, f) / (peak / 2) - 1) < 1e-7, name
    q = float(results.quality_factor[0])
    width = float(results.upper_frequency[0] - results.lower_frequency[0])
    assert q == pytest.approx(float(results.resonant_frequency[0]) / width, rel=1e-12)


def test_low_amplitude_undamped_tends_to_natural_frequency(results):
    f_n = float(results.natural_frequency[1])
    assert f_n == pytest.approx(np.sqrt(K / INERTIA) / (2 * np.pi), rel=1e-14)
    err_1deg = abs(float(results.resonant_frequency[1]) / f_n - 1)
    err_2deg = abs(float(results.resonant_frequency[2]) / f_n - 1)
    assert err_1deg < err_2deg < 1e-2
    # The shift goes as the square of the drag's equivalent damping c = 8 / (3 pi N); at an
    # undamped resonance the wing amplitude is ~ ph0 / c, so N ~ c I / (Gamma ph0) and
    # c^2 ~ Gamma ph0 / I: the departure is LINEAR in the motor amplitude.
    assert 1.8 < err_2deg / err_1deg < 2.2


def test_polyfit_recovers_a_polynomial_peak():
    f = np.arange(0.5, 4.0, 0.2)
    g = 3.0 - (f - 1.37) ** 2 + 0.1 * (f - 1.37) ** 3
    f_peak, g_peak = polyfit_resonance(f, g)
    assert f_peak == pytest.approx(1.37, abs=1e-9)
    assert g_peak == pytest.approx(3.0, abs=1e-9)


def test_resonance_rejects_non_series():
    with pytest.raises(TypeError, match="SeriesSpringWing"):
        resonance(sw.ParallelSpringWing(INERTIA, K, GAMMA, 0.1, 0.05, 1.0))
