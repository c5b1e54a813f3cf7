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
#
# Each helper against a published number, or against an independent derivation (a numerical
# quadrature of the defining integral), at a tolerance that a dropped or changed term breaks.


def test_added_mass_inertia_paper_value():
    """Water, R = 0.10 m, c = 0.036 m give the paper's I_A = 3.465e-4 kg m^2 (Lynch et al. 2021),
    to its 4 digits: dropping the `m_A c^2 / 16` term (2.4% of it) fails."""
    value = float(phys.added_mass_inertia(0.10, 0.036))
    assert abs(value - 3.465e-4) <= 0.0005e-4


def test_added_mass_inertia_is_the_cylinder_integral():
    """`I_A = rho * integral (y^2 + z^2) dV` over a cylinder of radius c/2 along the span z in
    [0, R], rotating about the x axis through its base: a triple quadrature, not the formula."""
    from scipy.integrate import tplquad

    span, chord, rho = 0.13, 0.05, 1000.0
    a = chord / 2
    # Polar (r, phi) across the section, z along the span; y = r sin(phi).
    integral, _ = tplquad(lambda r, phi, z: ((r * np.sin(phi)) ** 2 + z**2) * r,
                          0.0, span, 0.0, 2 * np.pi, 0.0, a, epsabs=0, epsrel=1e-12)
    np.testing.assert_allclose(phys.added_mass_inertia(span, chord, density=rho),
                               rho * integral, rtol=1e-9)


def test_drag_coefficient():
    """Dickinson's fit, alpha in rad with alpha = 0 the paper's vertical wing: C_D(0) = 3.35
    (the paper uses 3.4); over all angles it ranges over [1.92 - 1.55, 1.92 + 1.55]."""
    assert abs(float(phys.drag_coefficient(0.0)) - 3.35) < 0.005
    alpha = np.linspace(-np.pi, np.pi, 200001)
    c_d = np.asarray(phys.drag_coefficient(alpha))
    np.testing.assert_allclose([c_d.min(), c_d.max()], [0.37, 3.47], atol=1e-9)


def test_drag_torque_coefficient_is_the_blade_element_integral():
    """Quasi-steady drag torque of a rectangular wing at angular velocity w: the strip at radius r
    has drag `0.5 rho C_D c (w r)^2 dr` and arm r, so `Gamma = 0.5 rho C_D c integral r^3 dr`
    (a quadrature here). The paper's stated Gamma = 1.07e-3 is NOT this geometry's value."""
    from scipy.integrate import quad

    span, chord, c_d = 0.10, 0.036, 3.4
    integral, _ = quad(lambda r: r**3, 0.0, span, epsrel=1e-13)
    expected = 0.5 * 997.0 * c_d * chord * integral
    np.testing.assert_allclose(phys.drag_torque_coefficient(span, chord), expected, rtol=1e-12)
    assert abs(expected / 1.07e-3 - 1) > 0.05


def test_torsion_spring_stiffness_is_the_polar_moment():
    """`k = mu J / L` with `J = integral r^2 dA` over the rod's section (a quadrature)."""
    from scipy.integrate import quad

    mu, r, length = 79.3e9, 0.5e-3, 0.08
    polar, _ = quad(lambda x: x**2 * 2 * np.pi * x, 0.0, r, epsabs=0, epsrel=1e-13)
    np.testing.assert_allclose(phys.torsion_spring_stiffness(mu, r, length),
                               mu * polar / length, rtol=1e-12)


def test_conversions_against_definitions():
    """`K_hat = k / (I w^2)` with w = 2 pi f: 1 exactly at the natural frequency sqrt(k/I) and
    1/4 at twice it (a missing 2 pi or square fails)."""
    rng = np.random.default_rng(0)
    k = rng.uniform(0.1, 1.0, 5)
    inertia = rng.uniform(1e-3, 3e-2, 5)
    f_n = np.sqrt(k / inertia) / (2 * np.pi)
    np.testing.assert_allclose(phys.natural_frequency(k, inertia), f_n, rtol=1e-14)
    np.testing.assert_allclose(phys.reduced_stiffness(k, inertia, f_n), 1.0, rtol=1e-14)
    np.testing.assert_allclose(phys.reduced_stiffness(k, inertia, 2 * f_n), 0.25, rtol=1e-14)
    np.testing.assert_allclose(
        phys.stiffness_from_reduced(phys.reduced_stiffness(k, inertia, 1.3), inertia, 1.3), k,
        rtol=1e-14)
    # N = I / (Gamma th0): the README's wing (th0 = G_K ph0 = 3.6079 x 30 deg) has N = 5.689.
    th0 = 3.607940903965588 * np.deg2rad(30.0)
    assert float(phys.weis_fogh_number(11.5e-3, 1.07e-3, th0)) == pytest.approx(5.689, abs=5e-4)
    # T_hat = T0 / (I th0 w^2): a torque equal to the inertial peak gives 1.
    np.testing.assert_allclose(
        phys.normalised_torque(inertia * 0.3 * (2 * np.pi * 1.7) ** 2, inertia, 0.3, 1.7), 1.0,
        rtol=1e-14)


# ------------------------------------------------------------------- closed forms, by themselves


def test_bennett_published_values():
    """Bennett's `K_hat = sqrt(1 + 4/N^2)`: 2.236 at N = 1 (sqrt 5, README), 1 as N -> inf;
    its frequency form gives that K_hat at `f_r = f_n (1 + 4/N^2)^(-1/4)`."""
    assert float(cf.bennett_reduced_stiffness(1.0)) == pytest.approx(2.2360680, abs=1e-7)
    assert float(cf.bennett_reduced_stiffness(2.0)) == pytest.approx(2**0.5, abs=1e-12)
    assert float(cf.bennett_reduced_stiffness(1e6)) == pytest.approx(1.0, abs=1e-11)
    n = np.geomspace(0.3, 30, 9)
    k, inertia = 0.416, 11.5e-3
    f_r = cf.bennett_frequency(phys.natural_frequency(k, inertia), n)
    np.testing.assert_allclose(phys.reduced_stiffness(k, inertia, f_r),
                               cf.bennett_reduced_stiffness(n), rtol=1e-13)
    np.testing.assert_array_equal(cf.parallel_resonant_reduced_stiffness(n), np.ones_like(n))


def _sinusoidal_resonance(n, loss, k_hat=1.0):
    """Torques of the parallel model for exactly sinusoidal motion q = sin(tau) at K_hat, as
    functions of tau, derived here from the model: aero (1/N)|q'|q', structural gamma K q',
    elastic K q, inertial q''; normalised by the peak aero torque 1/N."""
    tau = np.linspace(-np.pi / 2, np.pi / 2, 400001)  # one half-stroke, q from -1 to 1
    q, qd, qdd = np.sin(tau), np.cos(tau), -np.sin(tau)
    peak = 1 / n
    return tau, q, qd, dict(aero=(qd * np.abs(qd) / n) / peak, structural=loss * k_hat * qd / peak,
                            elastic=k_hat * q / peak, inertial=qdd / peak)


def test_weis_fogh_torques_against_sinusoidal_motion():
    """The Weis-Fogh diagram's torques against q, derived from q = sin tau (above)."""
    for n, k_hat, loss in [(1.0, 1.0, 0.0), (3.6, 1.3, 0.1), (10.0, 0.7, 0.5)]:
        _, q, _, derived = _sinusoidal_resonance(n, loss, k_hat)
        got = dict(zip(("aero", "structural", "elastic", "inertial"),
                       (np.asarray(t) for t in cf.weis_fogh_torques(q, n, k_hat, loss))))
        for key in derived:
            np.testing.assert_allclose(got[key], derived[key], rtol=1e-9, atol=1e-9,
                                       err_msg=key)


def test_weis_fogh_works_and_parallel_efficiency_derived():
    """Half-stroke works `integral torque dq` (dq = q' dtau) of the derived torques give
    (4/3, (pi/2) gamma N); at resonance the motor supplies exactly aero + structural (its power
    never negative), so `eta = W_aero / (W_aero + W_struct) = 1 / (1 + (3 pi/8) gamma N)`."""
    for n, loss in [(1.0, 0.0), (3.6, 0.1), (10.0, 0.5), (30.0, 0.3)]:
        tau, _, qd, derived = _sinusoidal_resonance(n, loss)
        w_aero = np.trapezoid(derived["aero"] * qd, tau)
        w_struct = np.trapezoid(derived["structural"] * qd, tau)
        got_aero, got_struct = (float(x) for x in cf.weis_fogh_works(n, loss))
        assert got_aero == pytest.approx(w_aero, rel=1e-9)
        assert got_struct == pytest.approx(w_struct, rel=1e-9, abs=1e-12)
        assert float(cf.parallel_resonant_efficiency(n, loss)) == pytest.approx(
            w_aero / (w_aero + w_struct), rel=1e-9)


def test_quality_factor_fit_published():
    """The paper's fit `Q = 0.18 N + 1.11` (95% CI 0.01, 0.03): 2.06 at the README's resonant
    N = 5.26, 1.11 at N = 0."""
    assert float(cf.quality_factor_fit(0.0)) == pytest.approx(1.11, abs=1e-12)
    assert float(cf.quality_factor_fit(5.26)) == pytest.approx(2.06, abs=0.005)
    assert float(cf.quality_factor_fit(10.0)) - float(cf.quality_factor_fit(0.0)) == \
        pytest.approx(1.8, abs=1e-12)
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
    """gamma = 0 on `K_hat = sqrt(1 + 4/N^2)`: eta in [0.994, 1] for N in [1, 10].

    Measured: eta >= 0.9947 (the dip is near N = 3); the curve is derived for sinusoidal motion,
    so it is close to, not exactly on, the engine's eta = 1 set. (Accuracy against scipy is in
    test_reference.py; this is the closed form's own error.)
    """
    r = _series_on_bennett_curve(0.0)
    assert np.all(r.efficiency > 0.994) and np.all(r.efficiency <= 1 + 1e-7)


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
