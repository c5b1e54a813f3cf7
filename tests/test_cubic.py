"""The cubic spring (docs/model.md §2.6) and the frequency-response continuation (§5.12).

Against independent references: the scipy steady states and quasi-static frequency sweeps of
`tests/reference/cubic.json` (made by `tests/reference/cubic.py`: DOP853 at rtol 1e-12 from
`t = 0`, Newton on the full-period map, no half-wave symmetry; the sweeps carry the state from
one frequency to the next and settle); the first-order describing function (exact in the
first harmonic for a small cubic term on a linear oscillator); finite differences of the
engine's residual for the fold's extended system; and the engine's own single-valued curve
(`solve_point`) for a linear spring.
"""

import json
import os
import tomllib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import springwing_jax as sw
from springwing_jax import continuation
from springwing_jax._parameters import SIGNED, make_model, system_parameters
from springwing_jax._residual import residual
from springwing_jax.dynamics import Constant
from springwing_jax.dynamics._plant import plant_of
from springwing_jax.models import ParameterError
from springwing_jax.sweep import parse_sweep

HERE = os.path.dirname(os.path.abspath(__file__))
with open(os.path.join(HERE, "reference", "cubic.json")) as _f:
    REFERENCE = json.load(_f)

# docs/model.md §7's accuracy: 1e-8 relative in gain, amplitude and works, 1e-8 rad in phase,
# 5e-8 in efficiency; the Floquet modulus against the reference's central-difference
# monodromy (its own error about rtol / step = 1e-6).
RTOL = 1e-8
PHASE_ATOL = 1e-8
EFFICIENCY_RTOL = 5e-8
FLOQUET_TOL = 1e-5


def _model(p, **override):
    p = dict(p, **override)
    cls = sw.SeriesSpringWing if p["series"] else sw.ParallelSpringWing
    return cls(p["inertia"], p["stiffness"], p["drag"], p["loss"], p["drive"], p["frequency"],
               cubic_stiffness=p["cubic"])


RIG = _model(dict(REFERENCE["rig"], frequency=1.0))
# The floor program alone: these points are comfortably resolved at 16 steps (its compile is a
# third of the refined one's).
FLOOR = sw.SolverConfig(refinements=0)


# --- default tier: declarations, validation, the plant --------------------------------------


def test_declared_once_signed_and_optional():
    meta = sw.models.parameters(sw.SeriesSpringWing)["cubic_stiffness"]
    assert meta["optional"] and meta["signed"] and meta["unit"] == "N m/rad^3"
    assert "cubic_stiffness" in SIGNED
    # A softening spring is a negative value; a non-finite one is refused, naming the field.
    assert float(sw.SeriesSpringWing(1.0, 1.0, 0.1, 0.1, 0.3, 1.0,
                                     cubic_stiffness=-2.0).cubic_stiffness) == -2.0
    with pytest.raises(ParameterError, match="cubic_stiffness must be finite"):
        sw.ParallelSpringWing(1.0, 1.0, 0.1, 0.1, 0.3, 1.0, cubic_stiffness=float("nan"))
    model = make_model("series", "dimensional", dict(
        inertia=1.0, stiffness=1.0, drag=0.1, loss=0.1, motor_amplitude=30.0, frequency=1.0,
        cubic_stiffness=-0.5))
    assert float(model.cubic_stiffness) == -0.5
    # The fit takes log-parameters: a signed parameter is none of its rig parameters.
    assert "cubic_stiffness" not in system_parameters("series")
    spec = parse_sweep(tomllib.loads(
        'model = "series"\nform = "dimensional"\n[grid]\ninertia = 11.5e-3\nstiffness = 0.416\n'
        "drag = 1.07e-3\nloss = 0.1\nmotor_amplitude = 30.0\nfrequency = 1.0\n"
        "cubic_stiffness = [-0.1, 0.0, 0.2]\n"))
    assert list(spec.axes["cubic_stiffness"]) == [-0.1, 0.0, 0.2]


def test_canonical_value_and_absent_term():
    # K3 = k3 s^2 / (I w^2), s the canonical angle scale (docs/model.md §2.6).
    m = sw.ParallelSpringWing(2e-3, 0.3, 1e-3, 0.1, 0.02, 1.5, cubic_stiffness=0.7)
    w = 2 * np.pi * 1.5
    s = 0.02 / (2e-3 * w**2)
    assert np.isclose(float(m.canonical().cubic), 0.7 * s**2 / (2e-3 * w**2), rtol=1e-14)
    series = sw.SeriesSpringWing(2e-3, 0.3, 1e-3, 0.1, 0.4, 1.5, cubic_stiffness=0.7)
    assert np.isclose(float(series.canonical().cubic), 0.7 * 0.4**2 / (2e-3 * w**2),
                      rtol=1e-14)
    # Without the parameter the term is absent from the pytree (no leaf, nothing traced).
    linear = sw.SeriesSpringWing(2e-3, 0.3, 1e-3, 0.1, 0.4, 1.5)
    assert linear.canonical().cubic is None
    assert len(jax.tree.leaves(series.canonical())) == len(jax.tree.leaves(
        linear.canonical())) + 1


@pytest.mark.parametrize("series", [True, False])
def test_transient_plant_is_the_canonical_equation(series):
    """The transients' plant (diffrax) has the same spring torque as the engine's equation."""
    cls = sw.SeriesSpringWing if series else sw.ParallelSpringWing
    model = cls(11.5e-3, 0.416, 1.07e-3, 0.1, 0.5, 1.2, cubic_stiffness=-0.3)
    osc, plant = model.canonical(), plant_of(model, 1.0)
    rng = np.random.default_rng(0)
    for tau, p, v in rng.normal(size=(5, 3)):
        sc = (jnp.sin(tau), jnp.cos(tau))
        assert np.isclose(float(plant.acceleration(Constant(), tau, p, v)),
                          float(osc.acceleration(sc, p, v)), rtol=1e-12, atol=1e-12)
        # The variational equation's angle partial is the spring's slope.
        slope = jax.grad(lambda q: -osc.acceleration(sc, q, v))(jnp.asarray(p))
        assert np.isclose(float(osc.spring_slope(sc, p)), float(slope), rtol=1e-12)


def test_response_curve_bad_input():
    with pytest.raises(ValueError, match="parameter"):
        continuation.response_curve(RIG, "colour", (1.0, 2.0))
    with pytest.raises(ValueError, match="span"):
        continuation.response_curve(RIG, "frequency", (1.0, 1.0))
    with pytest.raises(ValueError, match="friction is absent"):
        continuation.response_curve(RIG, "friction", (0.0, 1.0))
    with pytest.raises(ValueError, match="no friction term"):
        continuation.response_curve(sw.SeriesSpringWing(1.0, 1.0, 0.1, 0.1, 0.3, 1.0,
                                                         friction=0.01), "frequency", (0.5, 1))
    with pytest.raises(TypeError, match="SeriesSpringWing or ParallelSpringWing"):
        continuation.response_curve(sw.NondimensionalSeries(3.0, 1.0, 0.1), "loss", (0, 1))


# --- slow tier: against the references ------------------------------------------------------


@pytest.mark.slow
def test_steady_states_against_scipy():
    """Single-valued points (series hardening and softening, parallel hardening)."""
    for point in REFERENCE["points"]:
        p, ref = point["parameters"], point["observables"]
        res = sw.solve_point(_model(p), FLOOR)
        # Accepted at the floor by the engine's own rule (so the floor program is the engine's).
        assert bool(res.converged) and float(res.error_estimate) <= sw.SolverConfig().accuracy, p
        for key in ("wing_amplitude", "work_aero", "work_motor_net", "work_motor_positive",
                    "work_structural") + (("gain",) if p["series"] else ()):
            assert np.isclose(float(getattr(res, key)), ref[key], rtol=RTOL, atol=0), (key, p)
        assert abs(float(res.phase) - ref["phase"]) < PHASE_ATOL, p
        assert np.isclose(float(res.efficiency), ref["efficiency"], rtol=EFFICIENCY_RTOL), p
        assert abs(float(res.floquet_modulus) - ref["floquet_modulus"]) < FLOQUET_TOL, p
        # The cubic spring is conservative: the balance of (M10) holds without a term for it.
        assert abs(float(res.energy_residual)) < 1e-8, p


@pytest.mark.slow
@pytest.mark.parametrize("series", [True, False])
def test_small_cubic_limit_is_the_describing_function(series):
    """For a linear oscillator (no drag) the first-order change of the first-harmonic amplitude
    with `k3` is exactly the describing function's (the cubic's third harmonic feeds back only
    at second order): `dP/dk3 = (3/4) |d|^2 d / (k (1 + i gamma) - I w^2)`, `d` the spring's
    complex deflection."""
    inertia, k, gamma, f = 11.5e-3, 0.416, 0.1, 1.1
    w = 2 * np.pi * f
    zk = k * (1 + 1j * gamma)
    if series:
        drive = 0.3
        amp = zk * drive / (zk - inertia * w**2)
        d = drive - amp
    else:
        drive = 0.01
        amp = drive / (zk - inertia * w**2)
        d = amp
    damp = 0.75 * abs(d) ** 2 * d / (zk - inertia * w**2) * (-1 if not series else 1)
    expected = float(np.real(np.conj(amp) * damp) / abs(amp))
    cls = sw.SeriesSpringWing if series else sw.ParallelSpringWing
    eps = 1e-5 * k / abs(d) ** 2
    solve = jax.jit(lambda k3: sw.solve_point(cls(inertia, k, 0.0, gamma, drive, f,
                                                  cubic_stiffness=k3), FLOOR).wing_amplitude)
    up, down = float(solve(jnp.asarray(eps))), float(solve(jnp.asarray(-eps)))
    assert np.isclose(0.5 * (up + down), abs(amp), rtol=1e-7)
    assert np.isclose((up - down) / (2 * eps), expected, rtol=1e-5)


@pytest.fixture(scope="module")
def branch():
    return continuation.response_curve(RIG, "frequency", (0.4, 3.0))


@pytest.mark.slow
def test_branch_folds_with_an_unstable_middle(branch):
    assert branch.complete
    folds = branch.folds
    assert [e.turning for e in folds] == ["max", "min"]
    assert [e.jump for e in folds] == ["down", "up"]
    for e in folds:
        # At a fold an eigenvalue of the symmetric half map passes +1.
        assert abs(complex(e.eigenvalue) - 1) < 1e-8
    lo, hi = sorted(float(e.parameter) for e in folds)
    v, stable = np.asarray(branch.value), np.asarray(branch.stable)
    s = np.asarray(branch.arclength)
    middle = (s > float(folds[0].arclength)) & (s < float(folds[1].arclength))
    assert middle.sum() > 5 and not stable[middle].any()
    assert np.all((v[middle] > lo) & (v[middle] < hi))
    assert stable[~middle].all()
    assert np.all(np.asarray(branch.residual) < 1e-9)
    assert np.all(np.asarray(branch.accurate))
    assert np.isclose(branch.hysteresis_width, hi - lo, rtol=1e-12)


@pytest.mark.slow
def test_jumps_bracketed_by_scipy_sweeps(branch):
    """A quasi-static sweep up jumps down at the upper fold, a sweep down up at the lower one:
    each branch fold lies between the two sweep frequencies where the sweep jumped."""
    for direction, jump in (("up", branch.jump_down), ("down", branch.jump_up)):
        rows = REFERENCE["sweeps"][direction]
        gains = np.array([r["gain"] for r in rows])
        freqs = np.array([r["frequency"] for r in rows])
        k = int(np.argmax(np.abs(np.diff(gains))))
        assert abs(gains[k + 1] - gains[k]) > 1.0  # the jump is unmistakable
        assert min(freqs[k], freqs[k + 1]) < jump < max(freqs[k], freqs[k + 1]), direction


@pytest.mark.slow
def test_stable_branch_is_the_sweeps(branch):
    """Every orbit a sweep settled on is a stable orbit of the branch at that frequency, to the
    engine's accuracy in gain and phase; where the two sweeps differ (the hysteresis) the
    branch has two stable orbits and an unstable one. (The sweeps' efficiencies are not
    compared: near the peak the motor power has a negative lobe of 1e-7 of the positive work,
    which the reference's event-split quadrature resolves to only about 1e-7 of the efficiency,
    its value changing by that much with the start of its Newton solve; the steady points
    above check the efficiency.)"""
    up = {r["frequency"]: r for r in REFERENCE["sweeps"]["up"]}
    down = {r["frequency"]: r for r in REFERENCE["sweeps"]["down"]}
    for f in up:
        orbits = continuation.orbits_at(RIG, branch, f)
        stable = np.asarray(orbits.stable)
        gains = np.asarray(orbits.gain)[stable]
        two = abs(up[f]["gain"] - down[f]["gain"]) > 1e-6
        assert len(gains) == (2 if two else 1), f
        assert len(stable) == (3 if two else 1), f
        for ref in (up[f], down[f]):
            k = int(np.argmin(np.abs(gains - ref["gain"])))
            assert np.isclose(gains[k], ref["gain"], rtol=RTOL), f
            phase = np.asarray(orbits.phase)[stable][k]
            assert abs(phase - ref["phase"]) < PHASE_ATOL, f


@pytest.mark.slow
def test_fold_is_the_root_of_its_extended_system_by_finite_differences(branch):
    """`r(x; f) = 0`, `det dr/dx = 0`, solved by Newton with central differences of the
    engine's residual alone (no exact Jacobian, no continuation), from the located fold."""
    steps = branch.steps

    @jax.jit
    def r(z):
        model = RIG.__class__(*(getattr(RIG, n) for n in ("inertia", "stiffness", "drag",
                                                          "loss", "motor_amplitude")),
                              z[2], cubic_stiffness=RIG.cubic_stiffness)
        return residual(model.canonical(), z[:2], steps, False)

    def extended(z, h=1e-5):
        jac = np.stack([(np.asarray(r(z + h * e)) - np.asarray(r(z - h * e))) / (2 * h)
                        for e in np.eye(3)[:2]], axis=1)
        return np.concatenate([np.asarray(r(z)), [np.linalg.det(jac)]])

    for e in branch.folds:
        # From the located fold, moved off it by 1e-6 in each unknown.
        z = np.array([float(e.phase_start), float(e.angle_start), float(e.parameter)]) + 1e-6
        for _ in range(8):
            f0 = extended(z)
            jac = np.stack([(extended(z + 1e-6 * u) - extended(z - 1e-6 * u)) / 2e-6
                            for u in np.eye(3)], axis=1)
            z = z - np.linalg.solve(jac, f0)
        assert np.max(np.abs(extended(z)[:2])) < 1e-10
        assert abs(z[2] - float(e.parameter)) < 1e-8


@pytest.mark.slow
def test_linear_branch_is_the_single_valued_curve():
    """Without a cubic term the branch is today's curve: `solve_point` at its frequencies (at
    the same 16 steps) to 1e-10, every orbit stable, no event."""
    linear = sw.SeriesSpringWing(11.5e-3, 0.416, 1.07e-3, 0.1, np.deg2rad(30.0), 1.0)
    b = continuation.response_curve(linear, "frequency", (0.4, 3.0),
                                    config=continuation.ContinuationConfig(steps=16))
    assert b.complete and not b.events and np.all(np.asarray(b.stable))
    assert np.all(np.diff(np.asarray(b.value)) > 0)
    solve = jax.jit(jax.vmap(lambda f: sw.solve_point(sw.SeriesSpringWing(
        11.5e-3, 0.416, 1.07e-3, 0.1, np.deg2rad(30.0), f), sw.SolverConfig(refinements=0))))
    res = solve(b.value)
    assert np.all(np.asarray(res.converged))
    for key in ("gain", "efficiency", "work_aero", "work_motor_positive"):
        assert np.allclose(np.asarray(getattr(b, key)), np.asarray(getattr(res, key)),
                           rtol=1e-10, atol=0), key
    assert np.allclose(np.asarray(b.phase), np.asarray(res.phase), rtol=0, atol=1e-10)


@pytest.mark.slow
def test_resonance_of_a_folding_rig_is_the_branch(branch):
    res = sw.resonance(RIG)
    assert isinstance(res, continuation.BranchResonance) and bool(res.converged)
    up = REFERENCE["sweeps"]["up"]
    # The peak is the largest gain of the stable orbits: at least every swept one, and the
    # swept maximum is within the sweep's step of it.
    swept = max(r["gain"] for r in up)
    assert swept <= float(res.peak_gain) < swept * (1 + 1e-4)
    assert np.isclose(float(res.jump_down_frequency), branch.jump_down, rtol=1e-9)
    assert np.isclose(float(res.jump_up_frequency), branch.jump_up, rtol=1e-9)
    assert np.isclose(float(res.hysteresis_width), branch.hysteresis_width, rtol=1e-7)
    # Half the peak is crossed on the stable branch below the peak only: no Q.
    assert not bool(res.quality_factor_defined) and np.isnan(float(res.quality_factor))
    # A linear spring keeps the existing search.
    linear = sw.SeriesSpringWing(11.5e-3, 0.416, 1.07e-3, 0.1, np.deg2rad(30.0), 1.0)
    assert isinstance(sw.resonance(linear), sw.Resonance)


@pytest.mark.slow
def test_fold_frequency_gradient_against_finite_differences(branch):
    """`jax.jacfwd` of the fold frequency (implicit function theorem on the extended system)
    against central differences of the located fold of re-continued branches."""
    import equinox as eqx

    model = jax.tree.map(lambda x: jnp.asarray(x, float), RIG)
    fold = branch.folds[0]
    grad = jax.jacfwd(lambda m: continuation.fold_parameter(m, fold, "frequency",
                                                            branch.steps))(model)
    for name in ("inertia", "stiffness", "drag", "loss", "motor_amplitude", "cubic_stiffness"):
        v = float(getattr(model, name))
        h = 1e-4 * abs(v)
        shifted = [continuation.response_curve(
            eqx.tree_at(lambda m: getattr(m, name), model, jnp.asarray(v + s * h)),
            "frequency", (0.4, 3.0)).folds[0].parameter for s in (1, -1)]
        fd = (float(shifted[0]) - float(shifted[1])) / (2 * h)
        # Central differences: truncation (h / v)^2 = 1e-8, the fold's location 1e-11 / h.
        assert np.isclose(float(getattr(grad, name)), fd, rtol=1e-6), name


@pytest.mark.slow
def test_peak_gain_gradient_against_finite_differences():
    import equinox as eqx

    model = jax.tree.map(lambda x: jnp.asarray(x, float), RIG)
    res, b, peak = continuation.branch_resonance(model)
    assert peak.kind == "peak"  # this rig's stable branch peaks before its fold
    assert np.isclose(float(continuation.orbit_gain(model, peak, "frequency", b.steps)),
                      float(res.peak_gain), rtol=1e-12)
    grad = jax.jacfwd(lambda m: continuation.orbit_gain(m, peak, "frequency", b.steps))(model)
    for name in ("loss", "cubic_stiffness"):
        v = float(getattr(model, name))
        h = 1e-4 * abs(v)
        gains = [float(continuation.branch_resonance(eqx.tree_at(
            lambda m: getattr(m, name), model, jnp.asarray(v + s * h)))[0].peak_gain)
            for s in (1, -1)]
        # Truncation (h / v)^2 times the gain's curvature: measured 3e-7 of the derivative.
        assert np.isclose(float(getattr(grad, name)), (gains[0] - gains[1]) / (2 * h),
                          rtol=1e-5), name


@pytest.mark.slow
def test_hysteresis_map_finds_where_the_folds_are_born(branch):
    """At this stiffening the response folds above some drive: not at 10 deg, at 30 deg with
    the branch fixture's two folds."""
    ds = continuation.hysteresis_map(RIG, {"motor_amplitude": np.deg2rad([10.0, 30.0])},
                                     "frequency", (0.4, 3.0))
    assert bool(ds["complete"].all())
    assert list(ds["folds"].values) == [0, 2]
    assert np.isnan(ds["hysteresis_width"].values[0])
    assert np.isclose(float(ds["hysteresis_width"].values[1]), branch.hysteresis_width,
                      rtol=1e-9)
    assert np.isclose(float(ds["jump_down"].values[1]), branch.jump_down, rtol=1e-12)


# --- the command line -----------------------------------------------------------------------

RIG_FLAGS = ["--inertia", "11.5e-3", "--stiffness", "0.416", "--drag", "1.07e-3", "--loss",
             "0.05", "--motor-amplitude", "30", "--cubic-stiffness", "0.1"]


@pytest.mark.parametrize("argv, fragment", [
    (["--from", "0.4"], "--to is required"),
    (["--from", "0.4", "--to", "0.4"], "--to must differ"),
    (["--from", "0.4", "--to", "3", "--parameter", "colour"], "--parameter: 'colour'"),
    (["--from", "0.4", "--to", "3", "--out", "branch.txt"], "must end in .nc"),
    (["--from", "-1", "--to", "3"], "--frequency must be positive"),
])
def test_continue_bad_input_is_one_line(argv, fragment, capsys, tmp_path, monkeypatch):
    from helpers import assert_one_line_error, cli

    monkeypatch.chdir(tmp_path)
    code, out, err = cli(["continue", *RIG_FLAGS, *argv], capsys)
    assert_one_line_error(code, out, err, fragment)
    assert list(tmp_path.iterdir()) == []


def test_continue_refuses_an_existing_output(capsys, tmp_path):
    from helpers import assert_one_line_error, cli

    out_file = tmp_path / "branch.nc"
    out_file.write_text("keep")
    code, out, err = cli(["continue", *RIG_FLAGS, "--from", "0.4", "--to", "3", "--out",
                          out_file], capsys)
    assert_one_line_error(code, out, err, "exists (use --overwrite)")
    assert out_file.read_text() == "keep"


@pytest.mark.slow
def test_continue_and_plot_end_to_end(branch, capsys, tmp_path):
    import xarray as xr
    from helpers import cli, cli_json

    path = tmp_path / "branch.nc"
    summary = cli_json(["continue", *RIG_FLAGS, "--from", "0.4", "--to", "3.0", "--out", path,
                        "--json"], capsys)
    assert [f["kind"] for f in summary["folds"]] == ["jump_down", "jump_up"]
    assert np.isclose(summary["jump_down_frequency"], branch.jump_down, rtol=1e-12)
    assert np.isclose(summary["jump_up_frequency"], branch.jump_up, rtol=1e-12)
    assert summary["complete"] and summary["points"] == len(branch.value)
    ds = xr.open_dataset(path)
    assert ds.sizes["arclength"] == len(branch.value)
    assert not bool(ds["stable"].all()) and "linear_gain" in ds
    assert np.allclose(ds["gain"].values, np.asarray(branch.gain), rtol=1e-14)
    # The linear spring's curve does not fold.
    assert np.all(np.diff(ds["linear_value"].values) > 0)
    ds.close()
    png = tmp_path / "branch.png"
    code, _, err = cli(["plot", path, "--out", png], capsys)
    assert code == 0, err
    assert png.stat().st_size > 10_000
    res = cli_json(["resonance", *RIG_FLAGS, "--json"], capsys)
    for key in ("peak_gain", "resonant_frequency", "jump_up_frequency", "jump_down_frequency",
                "hysteresis_width"):
        assert res[key] is not None, key
    assert np.isclose(res["jump_down_frequency"], branch.jump_down, rtol=1e-9)
    assert res["quality_factor"] is None and res["quality_factor_defined"] is False


# --- the hysteresis sweep analysis ---------------------------------------------------------


def _hysteresis_file(tmp_path, body):
    path = tmp_path / "h.toml"
    path.write_text('analysis = "hysteresis"\nmodel = "series"\nform = "dimensional"\n' + body)
    return path


GRID = ("[grid]\ninertia = 11.5e-3\nstiffness = 0.416\ndrag = 1.07e-3\nloss = 0.05\n"
        "motor_amplitude = 30.0\n")


@pytest.mark.parametrize("body, fragment", [
    (GRID + "cubic_stiffness = 0.1\n", "continuation: missing"),
    (GRID + "cubic_stiffness = 0.1\n[continuation]\nfrom = 3.0\nto = 0.4\n",
     "continuation: needs 0 < from < to"),
    (GRID + "cubic_stiffness = 0.1\n[continuation]\nfrom = 0.4\nupto = 3.0\n",
     "continuation.upto: unknown key"),
    (GRID + "cubic_stiffness = 0.1\nfrequency = 1.0\n[continuation]\nfrom = 0.4\nto = 3.0\n",
     "grid.frequency: the hysteresis analysis solves for it"),
    (GRID + "friction = 0.001\n[continuation]\nfrom = 0.4\nto = 3.0\n",
     "grid.friction: the hysteresis analysis has no friction term"),
])
def test_hysteresis_sweep_file_bad_input_is_one_line(body, fragment, tmp_path, capsys):
    from helpers import assert_one_line_error, cli

    out = tmp_path / "h.nc"
    code, stdout, err = cli(["sweep", str(_hysteresis_file(tmp_path, body)), "--out", str(out)],
                            capsys)
    assert_one_line_error(code, stdout, err, fragment)
    assert not out.exists()


def test_continuation_table_only_for_the_hysteresis_analysis():
    data = tomllib.loads('model = "series"\nform = "dimensional"\n' + GRID
                         + "frequency = 1.0\n[continuation]\nfrom = 0.4\nto = 3.0\n")
    with pytest.raises(Exception, match="continuation: only the hysteresis analysis"):
        parse_sweep(data)


@pytest.mark.slow
def test_hysteresis_sweep_is_the_branch_at_each_point(branch, tmp_path, capsys):
    """`analysis = "hysteresis"` through `springwing sweep`: at the rig's point (30 deg, in
    degrees in the file) the branch's jumps and width, `NaN` where a weaker spring does not fold
    (k3 = 0.02 at 10 deg), written whole with units."""
    import xarray as xr
    from helpers import cli

    rig = REFERENCE["rig"]
    body = (f"[grid]\ninertia = {rig['inertia']}\nstiffness = {rig['stiffness']}\n"
            f"drag = {rig['drag']}\nloss = {rig['loss']}\n"
            f"cubic_stiffness = [0.02, {rig['cubic']}]\n"
            f"motor_amplitude = [10.0, {np.degrees(rig['drive'])}]\n"
            "[continuation]\nfrom = 0.4\nto = 3.0\n")
    out = tmp_path / "h.nc"
    code, _, err = cli(["sweep", str(_hysteresis_file(tmp_path, body)), "--out", str(out)],
                       capsys)
    assert code == 0, err
    with xr.open_dataset(out) as ds:
        at = ds.isel(cubic_stiffness=1, motor_amplitude=1)
        assert bool(at.converged) and int(at.folds) == 2
        np.testing.assert_allclose(float(at.jump_up), branch.jump_up, rtol=1e-9)
        np.testing.assert_allclose(float(at.jump_down), branch.jump_down, rtol=1e-9)
        np.testing.assert_allclose(float(at.hysteresis_width), branch.hysteresis_width,
                                   rtol=1e-8)
        weak = ds.isel(cubic_stiffness=0, motor_amplitude=0)
        assert int(weak.folds) == 0 and np.isnan(float(weak.hysteresis_width))
        assert ds.motor_amplitude.attrs["units"] == "deg"
        assert ds.jump_up.attrs["units"] == "Hz"
