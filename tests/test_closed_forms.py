"""Physics helpers and closed forms (docs/model.md §1, §6), and the engine against the closed forms.

The helpers are checked against the spec's numbers and against each other (round trips,
integrals of the Weis-Fogh torques); the engine's exact steady states against the sinusoidal
closed forms, with the measured size of their disagreement stated where they differ.
"""

import numpy as np
import pytest
from helpers import batched, solve_batch

import springwing_jax as sw

cf = sw.closed_forms
phys = sw.physics


# ----------------------------------------------------------------------------- physics helpers


def test_added_mass_inertia_paper_value():
    """docs/model.md §1.3: water, R = 0.10 m, c = 0.036 m give the paper's I_A = 3.465e-4 kg m^2."""
    value = float(phys.added_mass_inertia(0.10, 0.036))
    assert abs(value - 3.465e-4) < 0.0005e-4  # to 4 significant digits
    # And the formula itself, written out: m_A = rho pi/4 R c^2, I_A = m_A (c^2/16 + R^2/3).
    span, chord, rho = 0.13, 0.05, 1000.0
    mass = rho * np.pi / 4 * span * chord**2
    np.testing.assert_allclose(phys.added_mass_inertia(span, chord, density=rho),
                               mass * (chord**2 / 16 + span**2 / 3), rtol=1e-14)


def test_drag_coefficient():
    """Dickinson's `C_D(alpha) = 1.92 - 1.55 cos(2.04 alpha - 9.82)`, alpha in rad, C_D(0) ~ 3.35
    (the spec writes ~3.36, the paper rounds to 3.4)."""
    assert abs(float(phys.drag_coefficient(0.0)) - 3.35) < 0.005
    alpha = np.linspace(-1.0, 2.0, 7)
    np.testing.assert_allclose(phys.drag_coefficient(alpha),
                               1.92 - 1.55 * np.cos(2.04 * alpha - 9.82), rtol=1e-14)


def test_drag_torque_coefficient():
    """`Gamma = 0.5 rho C_D R^5 / AR * r3_hat^3` with AR = R / c; rectangular r3_hat^3 = 1/4."""
    span, chord = 0.10, 0.036
    expected = 0.5 * 997.0 * 3.4 * span**5 * (chord / span) * 0.25
    np.testing.assert_allclose(phys.drag_torque_coefficient(span, chord), expected, rtol=1e-14)
    # The spec notes that this geometry does NOT reproduce the paper's stated Gamma = 1.07e-3.
    assert abs(expected / 1.07e-3 - 1) > 0.05


def test_torsion_spring_stiffness():
    """`k = mu pi r^4 / (2 L)`: the polar second moment of a rod over its length."""
    mu, r, length = 79.3e9, 0.5e-3, 0.08
    np.testing.assert_allclose(phys.torsion_spring_stiffness(mu, r, length),
                               mu * np.pi * r**4 / (2 * length), rtol=1e-14)
    np.testing.assert_allclose(phys.torsion_spring_stiffness(mu, 2 * r, 2 * length)
                               / phys.torsion_spring_stiffness(mu, r, length), 8.0, rtol=1e-14)


def test_conversions_round_trip():
    rng = np.random.default_rng(0)
    k = rng.uniform(0.1, 1.0, 5)
    inertia = rng.uniform(1e-3, 3e-2, 5)
    f = rng.uniform(0.5, 4.0, 5)
    k_hat = phys.reduced_stiffness(k, inertia, f)
    np.testing.assert_allclose(k_hat, k / (inertia * (2 * np.pi * f) ** 2), rtol=1e-14)
    np.testing.assert_allclose(phys.stiffness_from_reduced(k_hat, inertia, f), k, rtol=1e-14)
    # At the natural frequency the reduced stiffness is exactly 1.
    f_n = phys.natural_frequency(k, inertia)
    np.testing.assert_allclose(phys.reduced_stiffness(k, inertia, f_n), 1.0, rtol=1e-14)
    th0 = rng.uniform(0.1, 1.0, 5)
    np.testing.assert_allclose(phys.weis_fogh_number(inertia, 1.07e-3, th0),
                               inertia / (1.07e-3 * th0), rtol=1e-14)
    t0 = rng.uniform(0.01, 0.1, 5)
    np.testing.assert_allclose(phys.normalised_torque(t0, inertia, th0, f),
                               t0 / (inertia * th0 * (2 * np.pi * f) ** 2), rtol=1e-14)


# ------------------------------------------------------------------- closed forms, by themselves


def test_bennett_forms_agree():
    """`K_hat = sqrt(1 + 4/N^2)` and `w_r = w_n (1 + 4/N^2)^(-1/4)` are the same statement:
    the reduced stiffness at the resonant frequency is Bennett's."""
    n = np.geomspace(0.3, 30, 9)
    np.testing.assert_allclose(cf.bennett_reduced_stiffness(n), np.sqrt(1 + 4 / n**2),
                               rtol=1e-14)
    k, inertia = 0.416, 11.5e-3
    f_r = cf.bennett_frequency(phys.natural_frequency(k, inertia), n)
    np.testing.assert_allclose(phys.reduced_stiffness(k, inertia, f_r),
                               cf.bennett_reduced_stiffness(n), rtol=1e-13)
    np.testing.assert_array_equal(cf.parallel_resonant_reduced_stiffness(n), np.ones_like(n))


def test_weis_fogh_works_are_integrals_of_the_torques():
    """At parallel resonance (K = 1) the half-stroke works are the integrals over q in [-1, 1] of
    the normalised torques, and their ratio is the parallel resonant efficiency."""
    q = np.linspace(-1.0, 1.0, 200001)
    for n, loss in [(1.0, 0.0), (3.6, 0.1), (10.0, 0.5)]:
        aero, structural, elastic, inertial = (
            np.asarray(t) for t in cf.weis_fogh_torques(q, n, 1.0, loss))
        w_aero, w_struct = cf.weis_fogh_works(n, loss)
        np.testing.assert_allclose(np.trapezoid(aero, q), w_aero, rtol=1e-9)
        np.testing.assert_allclose(np.trapezoid(structural, q), w_struct, rtol=1e-6, atol=1e-12)
        np.testing.assert_allclose(w_aero, 4 / 3, rtol=1e-15)
        # At resonance the elastic and inertial torques cancel.
        np.testing.assert_allclose(elastic + inertial, 0.0, atol=1e-12)
        np.testing.assert_allclose(cf.parallel_resonant_efficiency(n, loss),
                                   w_aero / (w_aero + w_struct), rtol=1e-14)
        np.testing.assert_allclose(cf.parallel_resonant_efficiency(n, loss),
                                   1 / (1 + 3 * np.pi / 8 * loss * n), rtol=1e-14)


def test_quality_factor_fit():
    """The paper's fit `Q = c1 N + c2`, c1 = 0.18 +- 0.01, c2 = 1.11 +- 0.03 (95% CI)."""
    np.testing.assert_allclose(cf.quality_factor_fit(0.0), 1.11, rtol=1e-14)
    np.testing.assert_allclose(cf.quality_factor_fit(10.0), 2.91, rtol=1e-14)
    np.testing.assert_allclose(cf.quality_factor_fit(np.array([1.0, 3.6])),
                               [1.29, 1.758], rtol=1e-14)
    assert (cf.QUALITY_FIT_C1, cf.QUALITY_FIT_C1_CI) == (0.18, 0.01)
    assert (cf.QUALITY_FIT_C2, cf.QUALITY_FIT_C2_CI) == (1.11, 0.03)


# -------------------------------------------------------------------- the engine vs closed forms

BENNETT_N = np.geomspace(1.0, 10.0, 12)


def _series_on_bennett_curve(loss):
    n = BENNETT_N
    r = solve_batch(batched(sw.NondimensionalSeries, weis_fogh=n,
                            reduced_stiffness=np.sqrt(1 + 4 / n**2),
                            loss=np.full_like(n, loss)))
    assert np.all(r.converged)
    return r


def test_series_undamped_bennett_curve_is_efficient():
    """gamma = 0 on `K_hat = sqrt(1 + 4/N^2)`: eta within 0.01 of 1 for N in [1, 10].

    Measured: eta >= 0.9947 (the dip is near N = 3); the curve is derived for sinusoidal motion,
    so it is close to, not exactly on, the engine's eta = 1 set.
    """
    r = _series_on_bennett_curve(0.0)
    assert np.all(np.abs(r.efficiency - 1) < 0.01)


@pytest.mark.parametrize("loss", [0.1, 0.3, 0.5])
def test_series_damped_bennett_curve_efficiency_decreases_with_n(loss):
    """With structural loss the efficiency along the curve falls monotonically with N (the
    structural work grows with the spring's deflection, ~N, while the aero work does not)."""
    r = _series_on_bennett_curve(loss)
    assert np.all(np.diff(r.efficiency) < 0)
    assert np.all(r.efficiency < 1)


PARALLEL_N = np.geomspace(0.3, 30.0, 12)


@pytest.mark.parametrize("loss", [0.0, 0.1, 0.3, 0.5])
def test_parallel_resonance_efficiency_closed_form(loss):
    """Parallel at K_hat = 1 against `eta = 1 / (1 + (3 pi / 8) gamma N)`, N in [0.3, 30].

    The closed form assumes sinusoidal motion; the drag makes the exact motion non-sinusoidal,
    most at small N. Measured engine - closed form: always negative, largest in magnitude at
    N = 0.3: -3.2e-4 (gamma = 0), -1.6e-3 (0.1), -3.8e-3 (0.3), -5.5e-3 (0.5); below 1e-4 for
    N >= 10 at every gamma. Asserted bounds: |difference| < 6e-3, < 1e-4 for N >= 10, and the
    engine never above the closed form beyond its own 1e-7 accuracy.
    """
    n = PARALLEL_N
    r = solve_batch(batched(sw.NondimensionalParallel, weis_fogh=n,
                            reduced_stiffness=np.ones_like(n), loss=np.full_like(n, loss)))
    assert np.all(r.converged)
    difference = r.efficiency - np.asarray(cf.parallel_resonant_efficiency(n, loss))
    assert np.all(np.abs(difference) < 6e-3)
    assert np.all(np.abs(difference[n >= 10]) < 1e-4)
    assert np.all(difference < 1e-7)
