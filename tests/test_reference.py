"""The engine against the committed independent scipy reference (`tests/reference/points.json`).

The reference (`tests/reference/generate.py`, scipy + numpy only) solves the DIMENSIONAL
equations of Lynch, Gau, Sponberg, Gravish (J. R. Soc. Interface 2021; `docs/model.md`) by Newton
on the full-period map with variational equations, `solve_ivp(DOP853, rtol=1e-13)`, and
measures one period split at every non-smooth point. Non-dimensional points are solved there for
the drive giving unit first-harmonic amplitude. Its own error (a second run at `rtol = 2.5e-14`)
is stored in the file and checked below to be far under the tolerances asserted here.

Tolerances: the accuracy the README claims, 1e-8 relative in gain, wing amplitude, N and the
forcing amplitude and 1e-8 rad in phase (the engine reaches 2e-10 and 6e-10 rad on these points);
1e-8 relative in the aero, net motor and structural works (engine: 1.1e-9); `EFFICIENCY_RTOL` =
5e-8 in the efficiency and the rectified motor work, the figure the engine achieves (worst case
3.9e-8, at `N = 0.3`, where the rectified power has the most sign changes per period).
Each model kind is one `jit(vmap(solve_point))` call over all its points.
"""

import jax
import numpy as np
import pytest
from helpers import batched, solve_batch, wrapped
from reference import GROUPS, group, load, model_class, reference_array

import springwing_jax as sw

GAIN_RTOL = 1e-8  # the README's claim: gain, amplitude, N, forcing amplitude
PHASE_ATOL = 1e-8  # rad
WORK_RTOL = 1e-8  # aero, net motor and structural works
EFFICIENCY_RTOL = 5e-8  # efficiency and the rectified (positive) motor work
# The fixture must be much tighter than what it checks.
FIXTURE_MARGIN = 10


@pytest.fixture(scope="module", params=GROUPS, ids=["-".join(g) for g in GROUPS])
def case(request):
    form, kind = request.param
    points, fields = group(form, kind)
    result = solve_batch(batched(model_class(form, kind), **fields))
    return form, kind, points, result


def _relative(engine, ref):
    return np.abs(engine - ref) / np.abs(ref)


def test_fixture_is_independent_and_tight():
    """At least 60 points over the documented box, with a stated error far below the tests'."""
    doc = load()
    pts = doc["points"]
    assert len(pts) >= 60
    err = doc["stated_error"]
    assert err["gain"] * FIXTURE_MARGIN < GAIN_RTOL
    assert err["amplitude"] * FIXTURE_MARGIN < GAIN_RTOL
    assert err["phase"] * FIXTURE_MARGIN < PHASE_ATOL
    for key in ("efficiency", "work_aero", "work_motor_positive", "work_motor_net"):
        assert err[key] * FIXTURE_MARGIN < WORK_RTOL, key
    n = np.array([p["reference"]["weis_fogh"] for p in pts])
    k = np.array([p["reference"]["reduced_stiffness"] for p in pts])
    loss = np.array([p["params"]["loss"] for p in pts])
    assert n.min() <= 0.3 * 1.01 and n.max() >= 30 * 0.99
    assert k.min() <= 0.2 * 1.01 and k.max() >= 5 * 0.99
    assert (loss == 0).sum() >= 10 and loss.max() == 0.5
    # Lightly damped: undamped points at large N (slow transients, Floquet modulus near 1).
    rho = np.array([p["reference"]["floquet_modulus"] for p in pts])
    assert np.any((loss == 0) & (n >= 25)) and rho.max() > 0.9
    for form, kind in GROUPS:
        assert sum(p["form"] == form and p["kind"] == kind for p in pts) >= 12


def test_converged(case):
    *_, result = case
    assert np.all(result.converged)


def test_gain_amplitude_phase(case):
    form, kind, points, r = case
    amp = reference_array(points, "amplitude")
    if form == "dimensional":
        assert np.max(_relative(r.wing_amplitude, amp)) < GAIN_RTOL
    else:  # unit wing amplitude by construction, in the engine and in the reference
        np.testing.assert_allclose(r.wing_amplitude, 1.0, rtol=1e-12)
        np.testing.assert_allclose(amp, 1.0, rtol=1e-12)
    if kind == "series":
        assert np.max(_relative(r.gain, reference_array(points, "gain"))) < GAIN_RTOL
    else:
        assert np.all(np.isnan(r.gain))  # no kinematic gain for a torque drive
    phase = reference_array(points, "phase")
    assert np.max(np.abs(wrapped(r.phase - phase))) < PHASE_ATOL


def test_nondimensional_coordinates_and_forcing(case):
    form, kind, points, r = case
    for key in ("weis_fogh", "forcing_amplitude"):
        assert np.max(_relative(getattr(r, key), reference_array(points, key))) < GAIN_RTOL, key
    np.testing.assert_allclose(r.reduced_stiffness, reference_array(points, "reduced_stiffness"),
                               rtol=1e-12)


def test_efficiency_and_works(case):
    form, kind, points, r = case
    assert np.max(_relative(r.efficiency, reference_array(points, "efficiency"))) \
        < EFFICIENCY_RTOL
    positive = reference_array(points, "work_motor_positive")
    assert np.max(_relative(r.work_motor_positive, positive)) < EFFICIENCY_RTOL
    for key in ("work_aero", "work_motor_net"):
        assert np.max(_relative(getattr(r, key), reference_array(points, key))) < WORK_RTOL, key
    ws, ref = r.work_structural, reference_array(points, "work_structural")
    undamped = ref == 0
    assert np.all(ws[undamped] == 0)
    # Structural work relative to the motor work it is part of (it is tiny at small gamma).
    scale = reference_array(points, "work_motor_net")
    assert np.max(np.abs(ws - ref) / scale) < WORK_RTOL


@pytest.mark.skipif(not hasattr(sw.PointResult, "__dataclass_fields__")
                    or "floquet_modulus" not in sw.PointResult.__dataclass_fields__,
                    reason="PointResult has no floquet_modulus field yet (the reference "
                           "stores it; enable when the engine reports it)")
def test_floquet_modulus(case):
    form, kind, points, r = case
    ref = reference_array(points, "floquet_modulus")
    np.testing.assert_allclose(r.floquet_modulus, ref, rtol=1e-6)


def test_worst_errors(case, record_property):
    """Not a tolerance of its own: records the engine's worst errors (shown with `-rP`)."""
    form, kind, points, r = case
    worst = dict(
        phase=float(np.max(np.abs(wrapped(r.phase - reference_array(points, "phase"))))),
        efficiency=float(np.max(_relative(r.efficiency, reference_array(points, "efficiency")))),
    )
    if kind == "series":
        worst["gain"] = float(np.max(_relative(r.gain, reference_array(points, "gain"))))
    print(form, kind, worst)
    record_property("worst", worst)
    assert all(np.isfinite(v) for v in worst.values())


def test_single_point_matches_batch():
    """`solve_point_jit` on one point (no vmap) gives the reference too (the README's wing)."""
    pts = [p for p in load()["points"] if p["form"] == "dimensional" and p["kind"] == "series"]
    p = pts[6]
    r = jax.device_get(sw.solve_point_jit(sw.SeriesSpringWing(**p["params"])))
    assert abs(float(r.gain) / p["reference"]["gain"] - 1) < GAIN_RTOL
    assert abs(float(r.efficiency) / p["reference"]["efficiency"] - 1) < EFFICIENCY_RTOL
