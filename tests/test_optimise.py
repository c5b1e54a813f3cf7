"""Optimal springs and minimum-gradient curves: against a scipy maximiser over the independent
scipy reference (Lynch et al., J. R. Soc. Interface 2021; `docs/model.md` §6), and exact second
derivatives."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import FLOOR, assert_served_by_its_export, cli_flags
from reference import load

import springwing_jax as sw
from springwing_jax import (
    efficiency_gradient,
    optimal_stiffness,
    optimal_stiffness_jit,
)

LOCATION_RTOL = 1e-6  # the maximiser's location (reference: ~1e-8; engine: bisection)
EFFICIENCY_RTOL = 5e-8  # the engine's efficiency accuracy (test_reference.py)
GAIN_RTOL = 1e-8


def _reference(form, kind, objective):
    """The scipy maximiser over the scipy reference (`tests/reference/points.json`, analyses):
    root of the central-difference derivative of the reference objective over the stiffness."""
    for a in load()["analyses"]:
        if (a["analysis"], a.get("form"), a.get("kind"), a.get("objective")) == (
                "optimal", form, kind, objective):
            return a
    raise LookupError((form, kind, objective))


@pytest.mark.parametrize("objective", ["gain", "efficiency"])
@pytest.mark.slow
def test_optimal_reduced_stiffness_against_scipy_maximiser(objective):
    a = _reference("nondimensional", "series", objective)
    ref, p = a["reference"], a["params"]
    opt = optimal_stiffness_jit(sw.NondimensionalSeries(p["weis_fogh"], 1.0, p["loss"]),
                                objective, FLOOR)
    assert bool(opt.converged)
    assert float(opt.reduced_stiffness) == pytest.approx(ref["stiffness"], rel=LOCATION_RTOL)
    assert float(opt.efficiency) == pytest.approx(ref["efficiency"], rel=EFFICIENCY_RTOL)
    assert float(opt.gain) == pytest.approx(ref["gain"], rel=GAIN_RTOL if objective == "gain"
                                            else LOCATION_RTOL)
    # Bennett's sqrt(1 + 4/N^2) assumes sinusoidal motion; the true maximiser is elsewhere
    # (README: Bennett's K_hat is not the gain maximiser of the exact model).
    assert abs(ref["stiffness"] - float(opt.bennett_reduced_stiffness)) > 0.05


@pytest.mark.slow  # the dimensional search, in the API and in the CLI's export
def test_dimensional_optimal_stiffness_against_scipy_maximiser(capsys, monkeypatch):
    """`optimal_stiffness` of a dimensional system against the scipy maximiser; `springwing
    optimise` on the same system equals it to 1e-12, and its second run is served by the
    stored export."""
    a = _reference("dimensional", "series", "efficiency")
    ref, p = a["reference"], a["params"]
    # Array fields: the values are traced, not baked in, so any such system reuses this search.
    system = sw.SeriesSpringWing(**{k: jnp.asarray(v, dtype=jnp.float64)
                                    for k, v in {**p, "stiffness": 1.0}.items()})
    opt = optimal_stiffness_jit(system, "efficiency", bounds=(0.3, 4.0))
    assert bool(opt.converged)
    assert float(opt.stiffness) == pytest.approx(ref["stiffness"], rel=LOCATION_RTOL)
    assert float(opt.reduced_stiffness) == pytest.approx(ref["reduced_stiffness"],
                                                         rel=LOCATION_RTOL)
    assert float(opt.efficiency) == pytest.approx(ref["efficiency"], rel=EFFICIENCY_RTOL)

    flags = cli_flags({k: v for k, v in p.items() if k != "stiffness"})
    out = assert_served_by_its_export(
        ["optimise", *flags, "--objective", "efficiency", "--k-min", 0.3, "--k-max", 4.0,
         "--json"], capsys, monkeypatch, "optimum-dimensional-efficiency")
    assert out["converged"] is True
    for key in ("stiffness", "reduced_stiffness", "gain", "efficiency", "weis_fogh"):
        assert out[key] == pytest.approx(float(getattr(opt, key)), rel=1e-12, abs=0), key


@jax.jit
def _gradient_and_hvp(n, k, g):
    """`grad eta` over (N, K_hat) and its K_hat derivative `H e_K`, in one compiled function."""
    return jax.jvp(lambda kk: efficiency_gradient(sw.NondimensionalSeries(n, kk, g), FLOOR),
                   (k,), (jnp.ones_like(k),))


@pytest.mark.slow  # compiles exact second derivatives: a minute or two
def test_hessian_vector_product_against_finite_differences():
    n, k, g = jnp.array(3.0), jnp.array(1.2), jnp.array(0.1)
    _, hvp = _gradient_and_hvp(n, k, g)
    h = 1e-4
    fd = (_gradient_and_hvp(n, k + h, g)[0] - _gradient_and_hvp(n, k - h, g)[0]) / (2 * h)
    np.testing.assert_allclose(np.asarray(hvp), np.asarray(fd), rtol=1e-5, atol=1e-8)


def test_bad_objective():
    with pytest.raises(ValueError, match="objective"):
        optimal_stiffness(sw.NondimensionalSeries(3.0, 1.0, 0.1), "speed")


@pytest.mark.slow  # shares the second-derivative program of the test above
def test_efficiency_gradient_against_scipy_differences():
    """`efficiency_gradient` (d eta / dN, d eta / dK_hat) at the fixture's non-dimensional series
    derivative points, against central differences of the scipy reference (error estimate
    stored with them; `test_gradients_reference.py` explains it)."""
    points = {p["index"]: p for p in load()["points"]}
    entries = [e for e in load()["derivatives"]
               if (e["form"], e["kind"]) == ("nondimensional", "series")]
    for index in sorted({e["index"] for e in entries}):
        p = points[index]["params"]
        grad, _ = _gradient_and_hvp(jnp.array(p["weis_fogh"]), jnp.array(p["reduced_stiffness"]),
                                    jnp.array(p["loss"]))
        for j, name in enumerate(("weis_fogh", "reduced_stiffness")):
            ref = next(e for e in entries if e["index"] == index and e["parameter"] == name)
            ref = ref["efficiency"]
            tol = 3 * ref["error"] + 1e-7 * abs(ref["value"])
            assert abs(float(grad[j]) - ref["value"]) <= tol, (index, name)
