"""The engine at the corners and edges of its stated domain, against `tests/reference/corners.json`.

The domain: `N` from 0.01 to 1e5, `K_hat` from 0.001 to 1000, `gamma` from 0 to 10, series and
parallel, dimensional and non-dimensional. The fixture (`tests/reference/generate.py --corners`,
scipy + numpy only, nothing of the package) holds, per model, the 8 corners of that box, its 12
edge midpoints (geometric in `N` and `K_hat`) and the points where the engine was seen to fail
(`N = 0.05, K_hat = 0.5, gamma = 0`; `N = 100` and `1e4, K_hat = 50, gamma = 0.5`;
`N = 0.2, K_hat = 10, gamma = 2`; `N = 1, K_hat = 50, gamma = 5`), and dimensional systems put
at four corners. It is solved by Newton on the full-period map with DOP853, or Radau where
`gamma K_hat >= 1000` (DOP853 is stability-limited there), at `rtol = 1e-13`; every point is
solved again at `rtol = 2.5e-14` (`error`), and some by the other integrator too (`cross_check`).

Tolerances: the accuracy claimed over the domain, 1e-8 relative in gain, wing amplitude, `N` and
the forcing amplitude, 1e-8 rad in phase, 5e-8 relative in efficiency and in the aerodynamic
and rectified motor works (the net motor work relative to the rectified one, `test_works`;
the structural work relative to the net motor work, as it is 0 at `gamma = 0`), each plus the
point's own stated reference error (the larger of its two differences, relative). That error is
checked first to be at least 10 times smaller than the claim, so that the tolerance is the
claim, except for two quantities ill-conditioned at the undamped large-`N` corners in any method
(phase at the `N = 1e5, K_hat = 1` resonance, net motor work at `N = 1e5, K_hat = 0.001`), whose
stated error is the 1.3e-9 rad and 5.5e-8 relative added. The public API as a user calls it:
`solve_point` with the default `SolverConfig()`, one `jit(vmap(...))` per model kind
(`helpers.solve_batch`). Failures list every failing point. The engine's checks are in the slow
tier (`SLOW_EXCEPT`); the fixture's own check is in the default one.
"""

import functools
import json
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import batched, slow_except, solve_batch, wrapped
from reference import GROUPS, model_class

import springwing_jax as sw

PATH = os.path.join(os.path.dirname(__file__), "reference", "corners.json")
GAIN_RTOL = 1e-8  # gain, wing amplitude, N, forcing amplitude (relative)
PHASE_ATOL = 1e-8  # rad
EFFICIENCY_RTOL = 5e-8  # efficiency (relative)
WORK_RTOL = 5e-8  # aero, net and positive motor works (relative); structural / net motor work
FLOQUET_ATOL = 1e-6  # the rtol of tests/test_reference.py, absolute here (modulus <= 1)
FIXTURE_MARGIN = 10
DOMAIN = dict(weis_fogh=(0.01, 1e5), reduced_stiffness=(0.001, 1000.0), loss=(0.0, 10.0))


@functools.cache
def load():
    with open(PATH) as f:
        return json.load(f)


def _points(form, kind):
    return [p for p in load()["points"] if p["form"] == form and p["kind"] == kind]


# Every kind in the slow tier: each solve takes 30-50 s warm on the 2-core test machine (its
# stiffest points refine to 20,944 steps, and the padded batch runs at its largest count), 65-80 s
# with the compile. `SLOW_EXCEPT` names the kinds to keep in the default tier once it is fast.
SLOW_EXCEPT = ()


@pytest.fixture(scope="module", params=slow_except(GROUPS, SLOW_EXCEPT),
                ids=["-".join(g) for g in GROUPS])
def case(request):
    form, kind = request.param
    points = _points(form, kind)
    fields = {k: np.array([p["params"][k] for p in points]) for k in points[0]["params"]}
    return form, kind, points, solve_batch(batched(model_class(form, kind), **fields),
                                           sw.SolverConfig())


def _ref(points, key):
    return np.array([p["reference"].get(key, np.nan) for p in points], dtype=np.float64)


def _own_error(points, key):
    """The reference's stated error per point, relative (phase: absolute)."""
    out = []
    for p in points:
        e = max(p["error"].get(key, 0.0), p.get("cross_check", {}).get(key, 0.0))
        out.append(e if key == "phase" else e / abs(p["reference"][key]))
    return np.array(out)


def _label(p):
    r, q = p["reference"], p["params"]
    return (f"#{p['index']} N={r['weis_fogh']:.4g} K_hat={r['reduced_stiffness']:.4g} "
            f"gamma={q['loss']:g}")


def _check(points, errors, tolerance, what):
    """Assert `errors <= tolerance` per point (NaN fails), naming every failing point."""
    bad = ~(errors <= tolerance)
    lines = [f"{_label(p)}: {what} error {e:.3g} > {t:.3g}"
             for p, e, t, b in zip(points, errors, tolerance, bad) if b]
    assert not lines, f"{bad.sum()} of {len(points)} points:\n" + "\n".join(lines)


def _relative(engine, ref):
    return np.abs(np.asarray(engine) - ref) / np.abs(ref)


def test_fixture_covers_the_domain_and_is_tight():
    """Every corner of the box for each non-dimensional kind, dimensional points at corners of
    both kinds, and a stated error at least 10 times below every tolerance here."""
    doc = load()
    pts = doc["points"]
    corners = {(n, k, g) for n in DOMAIN["weis_fogh"] for k in DOMAIN["reduced_stiffness"]
               for g in DOMAIN["loss"]}
    for kind in ("series", "parallel"):
        have = {tuple(p["params"].values()) for p in _points("nondimensional", kind)}
        assert corners <= have, kind
        dim = _points("dimensional", kind)
        assert len(dim) >= 4
        for p in dim:  # N and K_hat land on the corners
            n, k = p["reference"]["weis_fogh"], p["reference"]["reduced_stiffness"]
            assert any(abs(n / c[0] - 1) < 1e-9 and abs(k / c[1] - 1) < 1e-9
                       and p["params"]["loss"] == c[2] for c in corners), _label(p)
    err = doc["stated_error"]
    for key, tol in (("gain", GAIN_RTOL), ("amplitude", GAIN_RTOL), ("weis_fogh", GAIN_RTOL),
                     ("forcing_amplitude", GAIN_RTOL), ("efficiency", EFFICIENCY_RTOL),
                     ("work_aero", WORK_RTOL), ("work_motor_positive", WORK_RTOL)):
        assert err[key] * FIXTURE_MARGIN < tol, key
    # Two are ill-conditioned at the undamped large-N corners, in any method: the phase at
    # N = 1e5, K_hat = 1, gamma = 0 (resonance, damped by 3e-5 a period: 1.3e-9 rad), and the
    # net motor work at N = 1e5, K_hat = 0.001 (4e-8 of the positive work it is the balance of:
    # 5.5e-8 relative). Their tolerances are the claim plus this stated error.
    assert err["phase"] < PHASE_ATOL / 5
    assert err["work_motor_net"] < 2 * WORK_RTOL
    assert sum("cross_check" in p for p in pts) >= 6
    # The nearly free wing (N = 1e5, K_hat = 0.001, gamma = 0): Floquet modulus near 1.
    rho = [p["reference"]["floquet_modulus"] for p in pts
           if p["params"].get("weis_fogh") == 1e5 and p["params"].get("reduced_stiffness")
           == 0.001 and p["params"]["loss"] == 0]
    assert rho and min(rho) > 0.9999


def test_converged(case):
    form, kind, points, r = case
    status = np.full(len(points), "?", dtype=object)
    for name, item in sw.Status._name_to_item.items():
        status[np.asarray(r.status == item, dtype=bool)] = name
    lines = [f"{_label(p)}: status {s}, iterations {i}" for p, c, s, i in
             zip(points, r.converged, status, np.asarray(r.iterations)) if not c]
    assert not lines, f"{len(lines)} of {len(points)} points not converged:\n" + "\n".join(lines)


def test_gain_amplitude_phase(case):
    form, kind, points, r = case
    if form == "dimensional":
        _check(points, _relative(r.wing_amplitude, _ref(points, "amplitude")),
               GAIN_RTOL + _own_error(points, "amplitude"), "wing amplitude")
    if kind == "series":
        _check(points, _relative(r.gain, _ref(points, "gain")),
               GAIN_RTOL + _own_error(points, "gain"), "gain")
    _check(points, np.abs(wrapped(r.phase - _ref(points, "phase"))),
           PHASE_ATOL + _own_error(points, "phase"), "phase")


def test_nondimensional_coordinates_and_forcing(case):
    form, kind, points, r = case
    for key in ("weis_fogh", "forcing_amplitude"):
        _check(points, _relative(getattr(r, key), _ref(points, key)),
               GAIN_RTOL + _own_error(points, key), key)


def test_efficiency(case):
    form, kind, points, r = case
    _check(points, _relative(r.efficiency, _ref(points, "efficiency")),
           EFFICIENCY_RTOL + _own_error(points, "efficiency"), "efficiency")


def test_works(case):
    """The aerodynamic and the rectified motor work relative to themselves; the net motor work
    relative to the rectified one, the scale of the power it integrates: at the stiff, nearly
    undamped parallel corner (`N = 1e5, K_hat = 1000, gamma = 0`) the net work is the small
    balance of a motor power a thousand times larger, and no fixed-step (or the reference's)
    integration holds it to 5e-8 of itself (the engine: 3e-7 to 9e-7 of itself there, and well
    within 5e-8 of the rectified work)."""
    form, kind, points, r = case
    for key in ("work_aero", "work_motor_positive"):
        _check(points, _relative(getattr(r, key), _ref(points, key)),
               WORK_RTOL + _own_error(points, key), key)
    positive = np.abs(_ref(points, "work_motor_positive"))
    net = _ref(points, "work_motor_net")
    _check(points, np.abs(r.work_motor_net - net) / positive,
           WORK_RTOL + _own_error(points, "work_motor_net") * np.abs(net) / positive,
           "work_motor_net (relative to the rectified motor work)")
    own = np.array([max(p["error"]["work_structural"],
                        p.get("cross_check", {}).get("work_structural", 0.0)) for p in points])
    _check(points, np.abs(r.work_structural - _ref(points, "work_structural")) / np.abs(net),
           WORK_RTOL + own / np.abs(net), "work_structural (relative to the net motor work)")


def test_floquet_modulus(case):
    """Absolute (it is 1e-26 at the most damped corners, 0.99996 at the nearly free wing)."""
    form, kind, points, r = case
    own = np.array([max(p["error"]["floquet_modulus"],
                        p.get("cross_check", {}).get("floquet_modulus", 0.0)) for p in points])
    _check(points, np.abs(r.floquet_modulus - _ref(points, "floquet_modulus")),
           FLOQUET_ATOL + own, "Floquet modulus")


# The external-flow orbit and the step response (docs/model.md §5.9) start from the engine's
# orbit at the resolution it accepted, so the domain holds for them too (§5.10, "The domain").
STEP_PERIODS = 6  # periods after the step: every corner has settled to 1% by the second
STEP_RTOL = 5e-8  # per-period amplitude, fixed-step transient against the adaptive one


def _dimensional(kind):
    points = _points("dimensional", kind)
    fields = {k: np.array([p["params"][k] for p in points]) for k in points[0]["params"]}
    return points, batched(model_class("dimensional", kind), **fields)


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["series", "parallel"])
def test_flow_orbit_at_the_corners(kind):
    """At zero flow speed the full-period shooting (its own adaptive integration) lands on the
    reference orbit at every dimensional corner; in a flow (flow ratio 0.3) it converges with its
    energy balance within the accuracy."""
    from springwing_jax import dynamics as dy

    points, model = _dimensional(kind)
    ref_amp = _ref(points, "amplitude")

    @jax.jit
    @jax.vmap
    def solve(m, speed):
        return dy.flow_steady_state(m, dy.Flow(speed, jnp.ones_like(speed)))

    still = solve(model, jnp.zeros(len(points)))
    assert np.all(still.converged), np.asarray(still.converged)
    _check(points, _relative(still.wing_amplitude, ref_amp),
           GAIN_RTOL + _own_error(points, "amplitude"), "wing amplitude")
    _check(points, np.abs(wrapped(still.phase - _ref(points, "phase"))),
           PHASE_ATOL + _own_error(points, "phase"), "phase")
    _check(points, _relative(still.efficiency, _ref(points, "efficiency")),
           EFFICIENCY_RTOL + _own_error(points, "efficiency"), "efficiency")
    accuracy = np.full(len(points), sw.SolverConfig().accuracy)
    _check(points, np.asarray(still.error_estimate), accuracy, "error estimate")
    windy = solve(model, 0.3 * jnp.asarray(model.omega * ref_amp))
    assert np.all(windy.converged), np.asarray(windy.converged)
    _check(points, np.asarray(windy.error_estimate), accuracy, "error estimate in the flow")
    assert np.all(np.abs(windy.stroke_offset) > 0)


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["series", "parallel"])
def test_step_response_at_the_corners(kind):
    """At every dimensional corner: both steady states on the reference orbit, and the fixed-step
    transient (substeps where the point's rates ask for them) per period within 5e-8 of the
    adaptive rtol-1e-10 transient, with the same rise periods."""
    from springwing_jax import dynamics as dy
    from springwing_jax.dynamics._step import STEP_TRANSIENT

    points, model = _dimensional(kind)

    def run(config):
        return jax.jit(jax.vmap(lambda m: dy.step_response(
            m, amplitude_ratio=1.2, periods=STEP_PERIODS, transient_config=config)))(model)

    fixed, adaptive = run(STEP_TRANSIENT), run(dy.TransientConfig())
    assert np.all(fixed.converged) and np.all(adaptive.converged)
    _check(points, _relative(fixed.amplitude_before, _ref(points, "amplitude")),
           GAIN_RTOL + _own_error(points, "amplitude"), "amplitude before the step")
    worst = np.max(_relative(fixed.amplitudes, np.asarray(adaptive.amplitudes)), axis=1)
    _check(points, worst, np.full(len(points), STEP_RTOL), "per-period amplitude")
    for key in ("rise_periods_63", "rise_periods_90"):
        np.testing.assert_array_equal(getattr(fixed, key), getattr(adaptive, key))


def test_transient_substeps_meet_the_rule():
    """The count is the fewest (with a quarter more) that bring `h lambda` within 1.5, capped,
    and a capped point is reported unresolved."""
    from springwing_jax._canonical import CanonicalOscillator
    from springwing_jax.dynamics._step import transient_substeps

    def osc(stiffness, loss, drag):
        f = lambda x: jnp.asarray(x, jnp.float64)  # noqa: E731
        return CanonicalOscillator(f(stiffness), f(loss), f(drag), f(1.0), series=True)

    h = 2 * np.pi / 256
    cases = [((1.0, 0.1, 1.0), 1, True),  # rate 2: one substep
             ((1000.0, 10.0, 1.0), int(np.ceil(1.25 * h * 1e4 / 1.5)), True),  # gamma K = 1e4
             ((1.0, 0.0, 50.0), int(np.ceil(1.25 * h * 100 / 1.5)), True)]  # 2 c A = 100
    for (k, g, c), want, ok in cases:
        sub, resolved = transient_substeps(osc(k, g, c), jnp.float64(1.0), 256, 2048)
        assert int(sub) == want and bool(resolved) == ok, (k, g, c, int(sub))
        assert h * max(g * k, 2 * c, 2 * np.sqrt(k)) <= 1.5 * int(sub)
    sub, resolved = transient_substeps(osc(1000.0, 10.0, 1.0), jnp.float64(1.0), 256, 4)
    assert int(sub) == 4 and not bool(resolved)
