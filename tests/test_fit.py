"""`springwing fit` and `springwing_jax.experiment.fit`: a rig's parameters from its trials.

The references are trials the engine did not make: `tests/reference/make_fit_trials.py`
integrates the series rig with scipy's DOP853 (an exact Coulomb friction in one set), records it
with timestamp jitter, sensor noise and a 4096-count encoder, and `analyse` turns the recordings
into the measured response. The fit must find the known drag and loss inside its 95% intervals,
with a reduced chi-square near 1 (the standard errors `analyse` measures are the noise's); an
engine-made response must give back its parameters to 1e-6; the Jacobian the fit uses must agree
with finite differences of its residuals; undeterminable parameters are named. Bad input is one
line, exit status 2, nothing written.

The fits share one compiled program (one model, parameter list, configuration and padded number
of trials: the free set is a traced mask), compiled once per module; it takes about 20-40 s,
so the tests that fit are in the slow tier. The bad-input tests stop before the engine.
"""

import json
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import xarray as xr
from helpers import FLOOR, assert_one_line_error, cli, compile_cache_in_tmp

import springwing_jax as sw
import springwing_jax.experiment as ex
from springwing_jax._parameters import system_parameters
from springwing_jax.experiment import _fit
from springwing_jax.experiment._sinefit import amplitude_stderr

REFERENCE = Path(__file__).parent / "reference"
TRIALS = REFERENCE / "fit_trials"
FRICTION_TRIALS = REFERENCE / "fit_trials_friction"
TRUTH = json.loads((TRIALS / "truth.json").read_text())
FMT = ex.TrialFormat(time_unit="ms", angle_unit="counts")
OPTIONS = ex.ProcessingOptions(discard=1.0)  # the rig was settled before recording
RIG_FLAGS = ["--inertia", "11.5e-3", "--stiffness", "0.416"]

_compile_cache_in_tmp = pytest.fixture(scope="module", autouse=True,
                                       name="_compile_cache_in_tmp")(compile_cache_in_tmp)


def rig():
    return ex.Rig(**{k: TRUTH[k] for k in ("inertia", "stiffness", "drag", "loss")})


@pytest.fixture(scope="module")
def analysed(tmp_path_factory):
    """The fixture trials through `analyse` (no engine), as a Dataset written and a response."""
    result = ex.analyse(TRIALS, rig(), OPTIONS, FMT, simulate=False)
    path = tmp_path_factory.mktemp("fit") / "measured.nc"
    ex._output.write_dataset(result.dataset, path)
    return path, ex.measured_response(result.dataset)


# --- the measured uncertainty -------------------------------------------------------------------


def test_amplitude_stderr_of_white_noise():
    """A sine in white noise: the standard error is `s sqrt(2 / N)` (to the 20% a periodogram
    mean over the band's bins allows), and a harmonic of the drive is not counted as noise."""
    rng = np.random.default_rng(0)
    rate, f, periods = 200.0, 0.8, 8
    t = np.arange(int(periods / f * rate)) / rate
    s = 0.01
    got = []
    for _ in range(20):
        y = 0.3 * np.sin(2 * np.pi * 3 * f * t) + rng.normal(0, s, len(t))
        got.append(amplitude_stderr(t, y, f))
    assert np.mean(got) == pytest.approx(s * np.sqrt(2 / len(t)), rel=0.2)


def test_analyze_writes_the_standard_errors(analysed):
    path, response = analysed
    ds = xr.open_dataset(path)
    assert ds["gain_stderr"].attrs["units"] == "1" and ds["phase_stderr"].attrs["units"] == "rad"
    rel = response.magnitude_stderr / response.magnitude
    # 0.03 deg noise and a 4096-count encoder on 15-90 deg wing amplitudes, 5-10 periods
    assert np.all((rel > 1e-5) & (rel < 1e-3))
    np.testing.assert_allclose(rel, response.phase_stderr, rtol=1e-12)


# --- bad input: one line, exit status 2, nothing written ----------------------------------------


def _fit_argv(measured, out, *extra):
    return ["fit", measured, *RIG_FLAGS, "--drag", "1.5e-3", "--loss", "0.07",
            "--out", out, *extra]


def _check_bad(capsys, tmp_path, argv, *fragments):
    out = tmp_path / "fit"
    code, stdout, err = cli(argv(out), capsys)
    assert_one_line_error(code, stdout, err, *fragments)
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if ".tmp" in p.name]


def _edited(analysed, tmp_path, edit, name="edited.nc"):
    ds = xr.open_dataset(analysed[0]).load()
    edit(ds)
    path = tmp_path / name
    ds.to_netcdf(path)
    return path


@pytest.mark.parametrize("extra, fragments", [
    (["--free", "drag,los"], ["unknown parameter 'los'", "loss"]),
    (["--free", "drag,drag"], ["--free names a parameter twice"]),
    (["--free", "drag,loss", "--loss", "0"], ["--loss", "must be positive"]),
    (["--free", "drag", "--torque-amplitude", "1"], ["No such option"]),
    (["--model", "wing"], ["--model must be series or parallel"]),
    (["--compare-without", "inertia"], ["not a free parameter"]),
])
def test_bad_flags(analysed, tmp_path, capsys, extra, fragments):
    base = ["fit", analysed[0], *RIG_FLAGS, "--drag", "1.5e-3"]
    if "--loss" not in extra:
        base += ["--loss", "0.07"]
    _check_bad(capsys, tmp_path, lambda out: [*base, *extra, "--out", out], *fragments)


def test_a_missing_value_is_named(analysed, tmp_path, capsys):
    _check_bad(capsys, tmp_path, lambda out: ["fit", analysed[0], "--inertia", "1e-2",
                                              "--drag", "1e-3", "--loss", "0.1", "--out", out],
               "--stiffness is required")


def test_no_trials(analysed, tmp_path, capsys):
    path = _edited(analysed, tmp_path, lambda ds: ds["source"].values.fill(""))
    _check_bad(capsys, tmp_path, lambda out: _fit_argv(path, out), "holds no trials")


def test_trials_of_the_wrong_model(analysed, tmp_path, capsys):
    path = _edited(analysed, tmp_path, lambda ds: ds.attrs.update(model="parallel"))
    _check_bad(capsys, tmp_path, lambda out: _fit_argv(path, out), "parallel records",
               "series")
    _check_bad(capsys, tmp_path, lambda out: _fit_argv(analysed[0], out, "--model", "parallel"),
               "series records")


def test_nan_records(analysed, tmp_path, capsys):
    def edit(ds):
        ds["gain"].values[1, 3] = np.nan

    path = _edited(analysed, tmp_path, edit)
    source = str(xr.open_dataset(analysed[0])["source"].values[1, 3])
    _check_bad(capsys, tmp_path, lambda out: _fit_argv(path, out), source, "gain is NaN")


def test_records_without_standard_errors(analysed, tmp_path, capsys):
    path = _edited(analysed, tmp_path, lambda ds: ds.__delitem__("gain_stderr"))
    _check_bad(capsys, tmp_path, lambda out: _fit_argv(path, out), "no gain_stderr")


def test_missing_and_existing_output(analysed, tmp_path, capsys):
    _check_bad(capsys, tmp_path, lambda out: _fit_argv(tmp_path / "none.nc", out),
               "no such results")
    (tmp_path / "taken").mkdir()
    code, out, err = cli(_fit_argv(analysed[0], tmp_path / "taken"), capsys)
    assert_one_line_error(code, out, err, "exists (use --overwrite)")


def test_a_fit_that_does_not_converge(analysed, tmp_path, capsys, monkeypatch):
    """The reporting path of a Levenberg-Marquardt run that ran out of steps (the run itself is
    replaced: a real one is `test_max_steps_stops_a_fit` in the slow tier)."""
    def run(problem, data, free_idx, *args):
        k = len(free_idx)
        return dict(u=np.zeros(len(problem.names)), res=np.ones(64), jac=np.ones((64, k)),
                    log_mag=np.zeros(32), phase=np.zeros(32), error=np.zeros(32), solved=True,
                    ok=False, steps=100)

    monkeypatch.setattr(_fit, "_run", run)
    _check_bad(capsys, tmp_path, lambda out: _fit_argv(analysed[0], out),
               "did not converge", "max_steps")


def test_python_api_names_the_problem(analysed):
    response = analysed[1]
    fixed = dict(inertia=TRUTH["inertia"], stiffness=TRUTH["stiffness"])
    with pytest.raises(ex.FitError, match="drag is both fixed and free"):
        ex.fit(response, {**fixed, "drag": 1e-3}, dict(drag=1e-3, loss=0.1))
    with pytest.raises(ex.FitError, match="unknown parameter 'drug'"):
        ex.fit(response, fixed, dict(drug=1e-3, loss=0.1))
    with pytest.raises(ex.FitError, match="loss is neither fixed nor free"):
        ex.fit(response, fixed, dict(drag=1e-3))
    with pytest.raises(ex.FitError, match="starting value of the free loss must be positive"):
        ex.fit(response, fixed, dict(drag=1e-3, loss=0.0))
    with pytest.raises(ex.FitError, match="no trials"):
        ex.MeasuredResponse("series", *([np.array([])] * 4), None, None, (), np.array([]),
                            np.array([]))


# --- fits (one compiled program, slow tier) ------------------------------------------------------


START = dict(drag=1.5 * TRUTH["drag"], loss=0.6 * TRUTH["loss"])
FIXED = dict(inertia=TRUTH["inertia"], stiffness=TRUTH["stiffness"])


@pytest.fixture(scope="module")
def fitted(analysed):
    return ex.fit(analysed[1], FIXED, START)


@pytest.mark.slow
def test_recovers_drag_and_loss_within_its_intervals(fitted):
    """scipy-made trials through `analyse`: the truth inside each 95% interval, intervals of
    about 1e-4 relative (what 0.03 deg noise on 30 trials can tell), a reduced chi-square near 1
    (the records' standard errors are the noise's), so the intervals are not widened."""
    assert fitted.converged and fitted.iterations < 30
    for name in ("drag", "loss"):
        p = fitted.parameters[name]
        assert p.free and p.determined
        assert p.ci95[0] < TRUTH[name] < p.ci95[1], (name, p)
        assert p.stderr / p.estimate < 1e-3
        assert abs(p.estimate - TRUTH[name]) < 4 * p.stderr
    assert 0.6 < fitted.reduced_chi2 < 1.6 and not fitted.widened
    assert fitted.parameters["inertia"].estimate == TRUTH["inertia"]
    assert not fitted.parameters["inertia"].free
    assert {c.without for c in fitted.comparisons} == {"drag", "loss"}
    assert all(c.supported and c.delta_bic > 100 for c in fitted.comparisons)
    assert fitted.error_estimate < sw.SolverConfig().accuracy
    assert not fitted.warnings


@pytest.mark.slow
def test_jacobian_against_finite_differences(fitted, analysed):
    """The weighted Jacobian the fit's statistics use (the solver's last linearisation, by the
    implicit function theorem) against central differences of the residuals in `ln p`."""
    response = analysed[1]
    start = {**FIXED, **{k: fitted.parameters[k].estimate for k in ("drag", "loss")}}
    # as `fit` does: a term the rig may lack (a friction) left at its absent default is no
    # parameter of this fit
    names = tuple(k for k in system_parameters("series") if k in start)
    data = _fit._data(response, names, start, ("drag", "loss"))
    problem = _fit._Problem("series", names, _fit.FIT_CONFIG)
    run = _fit._run(problem, data, [names.index("drag"), names.index("loss")], 1e-10, 1e-10,
                    100)
    residuals = jax.jit(lambda u: problem.residuals(u, data)[0])
    u0 = jnp.asarray(run["u"])
    h = 1e-5
    fd = np.stack([(residuals(u0.at[i].add(h)) - residuals(u0.at[i].add(-h))) / (2 * h)
                   for i in (names.index("drag"), names.index("loss"))], axis=1)
    scale = np.max(np.abs(fd), axis=0)
    np.testing.assert_allclose(run["jac"] / scale, fd / scale, atol=1e-6)


@pytest.mark.slow
def test_engine_made_records_give_back_their_parameters(analysed):
    """A noise-free response made by the engine at the fixture's drives (no standard errors:
    every trial weighed alike): the fit from 30-50% off returns drag, loss and stiffness to
    1e-6."""
    response = analysed[1]
    truth = dict(inertia=TRUTH["inertia"], stiffness=0.45, drag=1.3e-3, loss=0.15)
    n = response.n_trials
    model = sw.SeriesSpringWing(**{k: jnp.full(n, v) for k, v in truth.items()},
                                motor_amplitude=jnp.asarray(response.amplitude),
                                frequency=jnp.asarray(response.frequency))
    r = jax.jit(jax.vmap(lambda m: sw.solve_point(m, FLOOR)))(model)
    made = ex.MeasuredResponse("series", response.amplitude, response.frequency,
                               np.asarray(r.gain), np.asarray(r.phase), None, None,
                               response.source, response.nominal_amplitude,
                               response.nominal_frequency)
    got = ex.fit(made, dict(inertia=truth["inertia"]),
                 dict(stiffness=0.35, drag=1.9e-3, loss=0.1), compare_without=())
    assert got.converged and not got.weighted
    for name in ("stiffness", "drag", "loss"):
        assert got.parameters[name].estimate == pytest.approx(truth[name], rel=1e-6)
    assert got.reduced_chi2 < 1e-16


@pytest.mark.slow
def test_undeterminable_parameters_are_named(analysed):
    """The series rig's kinematics are unchanged when inertia, stiffness and drag are scaled
    together (docs/model.md §5.1: only `K_hat`, `c` and `gamma` enter), so no records determine
    all three: the fit names them and gives them no interval; the loss stays determined."""
    got = ex.fit(analysed[1], {}, dict(inertia=1.2e-2, stiffness=0.4, drag=1.1e-3, loss=0.09),
                 compare_without=())
    warning = " ".join(got.warnings)
    for name in ("inertia", "stiffness", "drag"):
        assert name in warning
        assert not got.parameters[name].determined
        assert math.isnan(got.parameters[name].stderr)
    assert got.parameters["loss"].determined
    assert got.parameters["loss"].ci95[0] < TRUTH["loss"] < got.parameters["loss"].ci95[1]
    assert "not determined" in warning


@pytest.mark.slow
def test_max_steps_stops_a_fit(analysed):
    with pytest.raises(ex.FitError, match="did not converge"):
        ex.fit(analysed[1], FIXED, START, max_steps=2)
    got = ex.fit(analysed[1], FIXED, START, max_steps=2, throw=False)
    assert not got.converged and got.status == "not_converged" and got.comparisons == ()


@pytest.mark.slow
def test_cli_end_to_end(analysed, tmp_path, capsys, fitted):
    """`springwing fit --json` prints fit.json; the folder holds the report, the figures and a
    sweep file of the fitted rig; its numbers are the Python API's."""
    out = tmp_path / "fit"
    code, stdout, err = cli(["fit", analysed[0], *RIG_FLAGS, "--drag", str(START["drag"]),
                             "--loss", str(START["loss"]), "--free", "drag,loss",
                             "--out", out, "--json"], capsys)
    assert code == 0, err
    record = json.loads(stdout)
    assert record == json.loads((out / "fit.json").read_text())
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["FIT.md", "fit.json", "fitted.toml", "residuals.png", "response.png"])
    for name in ("drag", "loss"):
        p = record["parameters"][name]
        assert set(p) >= {"estimate", "stderr", "ci95", "initial", "free"}
        assert p["estimate"] == pytest.approx(fitted.parameters[name].estimate, rel=1e-9)
    assert record["parameters"]["inertia"] == {
        "estimate": TRUTH["inertia"], "stderr": None, "ci95": None, "initial": TRUTH["inertia"],
        "free": False, "determined": True, "unit": "kg m^2"}
    for key in ("correlation", "residual_rms", "reduced_chi2", "n_trials", "converged",
                "iterations", "aic", "bic"):
        assert key in record
    assert record["n_trials"] == 30 and set(record["residual_rms"]) == {"gain", "phase"}
    assert -1 < record["correlation"]["drag"]["loss"] < 1
    report = (out / "FIT.md").read_text()
    assert "Well determined" in report and "drag" in report and "not widened" in report
    spec = sw.sweep.load_sweep(out / "fitted.toml")
    assert spec.model == "series"


@pytest.mark.slow
def test_recovers_friction():
    """scipy-made trials with an exact 0.004 N m Coulomb friction: drag, loss and friction
    found inside their intervals, and the comparison supports the friction."""
    truth = json.loads((FRICTION_TRIALS / "truth.json").read_text())
    result = ex.analyse(FRICTION_TRIALS, rig(), OPTIONS, FMT, simulate=False)
    response = ex.measured_response(result.dataset)
    got = ex.fit(response, FIXED, dict(drag=1.5e-3, loss=0.07, friction=0.002))
    for name in ("drag", "loss", "friction"):
        p = got.parameters[name]
        assert p.ci95[0] < truth[name] < p.ci95[1], (name, p)
    friction = next(c for c in got.comparisons if c.without == "friction")
    assert friction.supported


def _sweep_dataset(model, amps, freqs, magnitude, phase):
    """A Dataset laid out as `springwing sweep` writes a dimensional steady-state sweep."""
    drive = "motor_amplitude" if model == "series" else "torque_amplitude"
    key = "gain" if model == "series" else "wing_amplitude"
    dims = (drive, "frequency")
    return xr.Dataset({key: (dims, magnitude), "phase": (dims, phase)},
                      coords={drive: amps, "frequency": freqs},
                      attrs={"model": model, "form": "dimensional", "analysis": "steady_state"})


def test_measured_response_of_a_sweep():
    """An engine-made sweep is read at its grid drives, without standard errors; the parallel
    model's response is the wing amplitude per unit torque."""
    amps, freqs = np.array([15.0, 30.0]), np.array([0.8, 1.0, 1.2])
    g = np.arange(6.0).reshape(2, 3) + 1
    r = ex.measured_response(_sweep_dataset("series", amps, freqs, g, -g / 10))
    assert not r.weighted and r.n_trials == 6
    np.testing.assert_allclose(r.amplitude, np.deg2rad([15, 15, 15, 30, 30, 30]))
    np.testing.assert_allclose(r.magnitude, g.ravel())
    assert r.source[0] == "15 deg, 0.8 Hz"
    torques = np.array([0.01, 0.02])
    r = ex.measured_response(_sweep_dataset("parallel", torques, freqs, g, -g / 10), "parallel")
    np.testing.assert_allclose(r.magnitude, g.ravel() / np.repeat(torques, 3))
    with pytest.raises(ex.FitError, match="other dimensions"):
        ex.measured_response(_sweep_dataset("series", amps, freqs, g, -g / 10)
                             .expand_dims(drag=[1e-3, 2e-3]))


@pytest.mark.slow
def test_parallel_engine_made_records_give_back_their_parameters():
    """The parallel model (the wing's response to the applied torque), noise-free records
    made by the engine: drag and loss to 1e-6 from 40% off."""
    truth = dict(inertia=11.5e-3, stiffness=0.416, drag=1.07e-3, loss=0.1)
    torques = np.repeat([0.02, 0.04, 0.06], 6)
    freqs = np.tile(np.linspace(0.7, 1.3, 6), 3)
    n = len(freqs)
    model = sw.ParallelSpringWing(**{k: jnp.full(n, v) for k, v in truth.items()},
                                  torque_amplitude=jnp.asarray(torques),
                                  frequency=jnp.asarray(freqs))
    r = jax.jit(jax.vmap(lambda m: sw.solve_point(m, FLOOR)))(model)
    made = ex.MeasuredResponse("parallel", torques, freqs, np.asarray(r.wing_amplitude) / torques,
                               np.asarray(r.phase), None, None,
                               tuple(f"{t} N m, {f:.2f} Hz" for t, f in zip(torques, freqs)),
                               torques, freqs)
    got = ex.fit(made, dict(inertia=truth["inertia"], stiffness=truth["stiffness"]),
                 dict(drag=1.5e-3, loss=0.06))
    for name in ("drag", "loss"):
        assert got.parameters[name].estimate == pytest.approx(truth[name], rel=1e-6)
    assert {c.without for c in got.comparisons} == {"drag", "loss"}


@pytest.mark.parametrize("folder", [TRIALS, FRICTION_TRIALS], ids=["no_friction", "friction"])
def test_standard_errors_are_the_noise(folder):
    """Without the engine: the measured gains and phases against the scipy-made trials'
    noise-free first harmonics (`truth.json`), in units of the standard errors `analyse`
    measured, are unit normal: chi-square per degree of freedom within the 99% range of 60
    degrees of freedom, and no single deviation beyond 4."""
    truth = json.loads((folder / "truth.json").read_text())
    result = ex.analyse(folder, rig(), OPTIONS, FMT, simulate=False)
    z = []
    for a in result.analyses:
        ref = truth["response"][a.source]
        z += [np.log(a.gain / ref["gain"]) / a.phase_stderr,
              (a.phase - ref["phase"]) / a.phase_stderr]
    z = np.asarray(z)
    assert 0.6 < np.mean(z**2) < 1.5, np.mean(z**2)
    assert np.max(np.abs(z)) < 4
