"""Measured trials analysed back: synthetic experiments from an independent integrator.

Each trial is the paper's rig (I = 11.5e-3 kg m^2, k = 0.416 N m/rad, Gamma = 1.07e-3 N m s^2,
gamma = 0.1) driven from rest, integrated here with scipy's DOP853 (no engine code), then
degraded as a real recording is: sampled at 1 kHz with 20 us timestamp jitter, 0.03 deg sensor
noise, quantised to a 4096-count encoder, saved as whitespace-separated milliseconds and counts
without a header. The folder is a frequency sweep at 30 deg (0.5-1.6 Hz in 0.1 Hz steps) plus
two trials at other amplitudes. One in-process `springwing analyze` of it is shared by the tests.

Expected values come from `helpers.scipy_reference` (the settled periodic orbit, measured on its
last period): gain within 1%, phase within 0.02 rad, efficiency within 2% relative, N within 2%.
Through `springwing compare`, the resonant frequency from the measured curve is within 0.02 Hz of
the engine's exact one.
"""

import json
import math

import numpy as np
import pytest
import xarray as xr
from helpers import cli, compile_cache_in_tmp, scipy_reference
from scipy.integrate import solve_ivp

import springwing_jax as sw

INERTIA, STIFFNESS, DRAG, LOSS = 11.5e-3, 0.416, 1.07e-3, 0.1
RIG = ["--inertia", repr(INERTIA), "--stiffness", repr(STIFFNESS), "--drag", repr(DRAG),
       "--loss", repr(LOSS)]
SWEEP_AMPLITUDE = 30.0
SWEEP = [(SWEEP_AMPLITUDE, round(f, 2)) for f in np.arange(0.5, 1.65, 0.1)]
ACCURACY = [(30.0, 0.9), (20.0, 1.3), (45.0, 0.6)]
TRIALS = SWEEP + [d for d in ACCURACY if d not in SWEEP]
DURATION, RATE = 20.0, 1000.0


_compile_cache_in_tmp = pytest.fixture(scope="module", autouse=True,
                        name="_compile_cache_in_tmp")(
    compile_cache_in_tmp)


def recorded_trial(amp_deg, frequency, rng):
    """A degraded recording `(time_ms, motor_counts, wing_counts)` of the series rig from rest."""
    w = 2 * np.pi * frequency
    ph0 = np.deg2rad(amp_deg)
    c_struct = LOSS * STIFFNESS / w

    def rhs(t, y):
        th, om = y
        ph, phd = ph0 * np.sin(w * t), ph0 * w * np.cos(w * t)
        torque = STIFFNESS * (ph - th) + c_struct * (phd - om)
        return [om, (torque - DRAG * abs(om) * om) / INERTIA]

    n = int(DURATION * RATE)
    t = np.arange(n) / RATE + rng.normal(0.0, 20e-6, n)
    t[0] = abs(t[0])
    sol = solve_ivp(rhs, (0.0, t[-1]), [0.0, 0.0], method="DOP853", rtol=1e-9, atol=1e-12,
                    dense_output=True)
    th = sol.sol(t)[0]

    def encoder(angle):
        deg = np.rad2deg(angle) + rng.normal(0.0, 0.03, n)
        return np.round(deg / 360.0 * 4096.0).astype(int)

    return t * 1e3, encoder(ph0 * np.sin(w * t)), encoder(th)


@pytest.fixture(scope="module")
def analysed(tmp_path_factory):
    """The synthetic folder, analysed once through the CLI: `(folder, result path, Dataset)`."""
    root = tmp_path_factory.mktemp("experiment")
    folder = root / "trials"
    folder.mkdir()
    rng = np.random.default_rng(20211)
    for amp, f in TRIALS:
        t, m, w = recorded_trial(amp, f, rng)
        np.savetxt(folder / f"rig_A{amp:g}_f{f:g}.txt", np.c_[t, m, w], fmt="%.3f %d %d")
    out = root / "measured.nc"
    code, _, err = cli(["analyze", folder, *RIG, "--time-unit", "ms", "--angle-unit", "counts",
                        "--out", out], _Capture())
    assert code == 0, err
    return folder, out, xr.open_dataset(out).load()


class _Capture:
    """Minimal stand-in for `capsys` in a module fixture."""

    def readouterr(self):
        return "", ""


@pytest.mark.parametrize("drive", ACCURACY)
@pytest.mark.slow
def test_trials_analysed_back(analysed, drive):
    amp, f = drive
    ds = analysed[2]
    got = ds.sel(motor_amplitude=amp, frequency=f)
    ref = scipy_reference(True, INERTIA, STIFFNESS, DRAG, LOSS, np.deg2rad(amp), f)
    assert abs(float(got.gain) / ref["gain"] - 1) < 0.01
    assert abs(float(got.phase) - ref["phase"]) < 0.02
    assert abs(float(got.efficiency) / ref["efficiency"] - 1) < 0.02
    n_ref = INERTIA / (DRAG * ref["amplitude"])
    assert abs(float(got.weis_fogh) / n_ref - 1) < 0.02
    # The rig obeys the model exactly, so the measured works balance (unmodelled losses would
    # show here) and each trial is a clean single-frequency sine.
    assert abs(float(got.energy_residual)) < 0.02
    assert bool(got.single_frequency) and float(got.wing_r_squared) > 0.999
    assert abs(float(got.fitted_frequency) - f) < 1e-3
    assert abs(float(got.fitted_motor_amplitude) - amp) < 0.05
    recorded = (DURATION * RATE - 1) / RATE  # the first sample is at t = 0
    assert int(got.periods) == math.floor(recorded * 2 / 3 * f)


def test_dataset_is_sweep_shaped(analysed):
    """Sweep variable names and units, motor_amplitude x frequency, NaN where no trial ran."""
    ds = analysed[2]
    assert ds["gain"].dims == ("motor_amplitude", "frequency")
    assert ds.attrs["model"] == "series" and ds.attrs["form"] == "dimensional"
    point = {n: o for n, o in sw.observables(sw.PointResult, sw.SeriesSpringWing).items()
             if o.sweep}
    measured = ("wing_amplitude", "phase", "gain", "efficiency", "weis_fogh",
                "reduced_stiffness", "forcing_amplitude", "work_aero", "work_structural",
                "work_motor_net", "work_motor_positive", "energy_residual")
    for name in measured:
        assert ds[name].attrs["units"] == point[name].unit, name
    not_measured = json.loads(ds.attrs["not_measured"])
    assert {"converged", "residual", "iterations"} <= set(not_measured)
    for name, obs in point.items():
        assert (name in ds) != (name in not_measured), name
        assert ds["simulated_" + name].attrs["units"] == obs.unit, name
    assert sorted(ds.motor_amplitude.values) == [20.0, 30.0, 45.0]
    assert int((ds.periods > 0).sum()) == len(TRIALS) == ds.attrs["trials"]
    empty = ds.sel(motor_amplitude=20.0, frequency=0.5)
    assert np.isnan(float(empty.gain)) and str(empty.source.values) == ""
    assert str(ds.source.sel(motor_amplitude=20.0, frequency=1.3).values) == "rig_A20_f1.3.txt"


def test_engine_at_the_fitted_drive(analysed):
    """The engine's values at each fitted drive agree with the measured ones (the synthetic rig
    follows the model): a cross-check of the engine against the independent integrator too."""
    ds = analysed[2]
    have = ds.periods.values > 0
    assert ds.simulated_converged.values[have].all()
    for name, rtol in (("gain", 0.01), ("efficiency", 0.02), ("weis_fogh", 0.02)):
        np.testing.assert_allclose(ds[name].values[have], ds["simulated_" + name].values[have],
                                   rtol=rtol, err_msg=name)
    np.testing.assert_allclose(ds.phase.values[have], ds.simulated_phase.values[have], atol=0.02)


def test_plot_works_unchanged(analysed, tmp_path, capsys):
    out = tmp_path / "gain.png"
    code, _, err = cli(["plot", analysed[1], "--var", "gain", "--out", out], capsys)
    assert code == 0, err
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow  # a resonance search and an optimal-spring search per trial's wing
def test_compare_recovers_resonance(analysed, tmp_path, capsys):
    """A frequency sweep of trials: the measured resonant frequency (smoothing spline) is within
    0.02 Hz of the engine's exact one; the paper's polynomial estimate is reported beside it.
    The SIMULATED Dataset is the engine's gains at the trials' drives, stored as a sweep is."""
    _, measured, ds = analysed
    sim = ds[["simulated_gain"]].rename(simulated_gain="gain")
    sim.attrs = {k: ds.attrs[k] for k in ("model", "form")}
    sim_path = tmp_path / "simulated.nc"
    sim.to_netcdf(sim_path)
    out = tmp_path / "comparison"
    code, _, err = cli(["compare", measured, sim_path, "--out", out], capsys)
    assert code == 0, err
    record = json.loads((out / "compare.json").read_text())
    rows = {r["motor_amplitude"]: r for r in record["amplitudes"]}
    assert sorted(rows) == [20.0, 30.0, 45.0]
    row = rows[SWEEP_AMPLITUDE]
    f_r = row["resonant_frequency"]
    assert record["simulated_system"] == dict(inertia=INERTIA, stiffness=STIFFNESS, drag=DRAG,
                                              loss=LOSS)
    assert abs(f_r["measured"] - f_r["simulated"]) < 0.02
    # The paper's estimator, as the package defines it, on the measured curve.
    f_poly, g_poly = sw.polyfit_resonance(ds.frequency.values,
                                          ds.gain.sel(motor_amplitude=SWEEP_AMPLITUDE).values)
    assert (f_r["measured_polyfit"], row["peak_gain"]["measured_polyfit"]) == (f_poly, g_poly)
    assert math.isclose(f_r["relative_error"],
                        (f_r["simulated"] - f_r["measured"]) / f_r["measured"])
    g = row["peak_gain"]
    assert abs(g["measured"] / g["simulated"] - 1) < 0.02
    assert row["measured_points"] == len(SWEEP) and row["measured_peak_interior"]
    # One trial at 20 and 45 deg: no curve to fit, reported as missing, never guessed.
    assert rows[20.0]["resonant_frequency"]["measured"] is None
    table = (out / "COMPARE.md").read_text()
    assert f"| 30 | {f_r['measured']:.4f} |" in table
    for name in ("resonant_frequency.png", "peak_gain.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    code, _, err = cli(["compare", measured, sim_path, "--out", out], capsys)
    assert code == 2 and "exists (use --overwrite)" in err
