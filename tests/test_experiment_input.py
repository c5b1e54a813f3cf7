"""`springwing analyze` / `compare` on bad input: one line naming the file and the problem, exit
status 2, nothing left behind; a folder with bad trials analyses the rest.

The trials here are closed-form sines (no integration): only reading, validation and the
folder logic are under test, so `--no-simulate` keeps the engine out. Analysis accuracy against
an independent integrator is in `test_experiment.py`.
"""

import json
import math

import numpy as np
import pytest
import xarray as xr
from helpers import assert_one_line_error, cli, compile_cache_in_tmp

import springwing_jax.experiment as ex

RIG = ["--inertia", "11.5e-3", "--stiffness", "0.416", "--drag", "1.07e-3", "--loss", "0.1"]
NO_SIM = [*RIG, "--no-simulate"]


_compile_cache_in_tmp = pytest.fixture(scope="module", autouse=True,
                        name="_compile_cache_in_tmp")(
    compile_cache_in_tmp)


def sine_trial(frequency=1.0, amplitude=30.0, gain=2.0, phase=-0.7, duration=8.0, rate=500.0):
    """`(t, motor, wing)` in s and degrees: a pure-sine motor and wing."""
    t = np.arange(int(duration * rate)) / rate
    w = 2 * np.pi * frequency
    return t, amplitude * np.sin(w * t), gain * amplitude * np.sin(w * t + phase)


def write_csv(path, t, motor, wing, header="time,motor,wing"):
    rows = "\n".join(f"{a:.6f},{b:.6f},{c:.6f}" for a, b, c in zip(t, motor, wing))
    path.write_text(f"# a comment line\n{header}\n{rows}\n")
    return path


def write_lab(path, t, motor, wing):
    """Whitespace-separated, no header, milliseconds and encoder counts (4096 per rev)."""
    counts = np.round(np.c_[motor, wing] / 360 * 4096)
    np.savetxt(path, np.c_[t * 1e3, counts], fmt="%.3f %d %d")
    return path


def leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if ".tmp" in p.name)


def test_reads_csv_and_lab_format_alike(tmp_path):
    t, m, w = sine_trial()
    a = ex.read_trial(write_csv(tmp_path / "a.csv", t, m, w))
    b = ex.read_trial(write_lab(tmp_path / "b.txt", t, m, w),
                      ex.TrialFormat(time_unit="ms", angle_unit="counts"))
    np.testing.assert_allclose(a.time, t, atol=1e-9)
    np.testing.assert_allclose(b.time, t, atol=1e-6)
    # Quantisation to 360/4096 deg: within half a count.
    np.testing.assert_allclose(b.wing, np.deg2rad(w), atol=np.pi / 4096 + 1e-12)
    np.testing.assert_allclose(a.motor, np.deg2rad(m), atol=1e-8)
    renamed = write_csv(tmp_path / "c.csv", t, m, w, header="t_s,phi,theta")
    c = ex.read_trial(renamed, ex.TrialFormat(columns=("t_s", "phi", "theta")))
    np.testing.assert_array_equal(c.wing, a.wing)


def test_sine_trial_analysed_exactly(tmp_path):
    """A pure sine pair: gain, phase, frequency and fit quality are what was written."""
    t, m, w = sine_trial(frequency=1.25, gain=2.5, phase=-1.1)
    rig = ex.Rig(11.5e-3, 0.416, 1.07e-3, 0.1)
    res = ex.analyse_trial(ex.Trial(t, np.deg2rad(m), np.deg2rad(w)), rig)
    assert abs(res.gain - 2.5) < 1e-4
    assert abs(res.phase - (-1.1)) < 1e-4
    assert abs(res.fitted_frequency - 1.25) < 1e-6
    assert abs(res.fitted_motor_amplitude - 30.0) < 1e-3
    assert res.wing_r_squared > 0.999999 and res.single_frequency
    assert res.periods == math.floor(8.0 * 2 / 3 * 1.25)


def test_off_drive_power_flags_a_multi_frequency_wing():
    t, m, w = sine_trial(frequency=1.0)
    w3 = w + 0.4 * 60 * np.sin(2 * np.pi * 3.0 * t)  # a third harmonic of 40% amplitude
    rig = ex.Rig(11.5e-3, 0.416, 1.07e-3, 0.1)
    clean = ex.analyse_trial(ex.Trial(t, np.deg2rad(m), np.deg2rad(w)), rig)
    mixed = ex.analyse_trial(ex.Trial(t, np.deg2rad(m), np.deg2rad(w3)), rig)
    assert clean.wing_off_drive_power < 1e-6 and clean.single_frequency
    # 0.4^2 / 2 of the variance off the drive over (1 + 0.4^2) / 2 in all.
    assert abs(mixed.wing_off_drive_power - 0.16 / 1.16) < 1e-3
    assert not mixed.single_frequency


def test_timeseries_torques_and_works(tmp_path):
    """The window's torques are the model's expressions of the kinematics, and over whole
    periods the rectified and net motor works of a pure-sine pair have closed forms."""
    f, gain, psi = 1.0, 2.0, -0.7
    t, m, w = sine_trial(frequency=f, gain=gain, phase=psi, duration=12.0, rate=1000.0)
    rig = ex.Rig(11.5e-3, 0.416, 1.07e-3, 0.1)
    trial = ex.Trial(t, np.deg2rad(m), np.deg2rad(w))
    s = ex.trial_timeseries(trial, rig)
    om = 2 * np.pi * f
    np.testing.assert_allclose(s["elastic"], 0.416 * (s["motor_angle"] - s["angle"]))
    np.testing.assert_allclose(s["aero"], 1.07e-3 * np.abs(s["velocity"]) * s["velocity"])
    np.testing.assert_allclose(s["motor"], s["elastic"] + s["structural"])
    # Net motor work per period of T = k (ph - th) + (gamma k / w)(ph' - th') against ph' for
    # ph = a sin(w t), th = G a sin(w t + psi): pi k a^2 (gamma (1 - G cos psi) - G sin psi).
    a = np.deg2rad(30.0)
    net = np.pi * 0.416 * a**2 * (0.1 * (1 - gain * np.cos(psi)) - gain * np.sin(psi))
    res = ex.analyse_trial(trial, rig)
    assert abs(res.work_motor_net / net - 1) < 1e-3
    struct = np.pi * 0.1 * 0.416 * a**2 * (1 + gain**2 - 2 * gain * np.cos(psi))
    assert abs(res.work_structural / struct - 1) < 1e-3
    assert res.work_motor_positive >= res.work_motor_net
    # W_aero = Gamma (G a w)^3 (8 / 3) / w per period for a sine.
    aero = 1.07e-3 * (gain * a * om) ** 3 * 8 / 3 / om
    assert abs(res.work_aero / aero - 1) < 1e-3


@pytest.mark.parametrize("case", [
    "missing_column", "non_numeric", "backwards", "duplicate", "nan", "inf", "too_short",
    "no_drive", "one_column",
])
def test_bad_trial_file(case, tmp_path, capsys):
    t, m, w = sine_trial()
    name = "trial_A30_f1.csv"
    path = tmp_path / name
    expect = []
    if case == "missing_column":
        write_csv(path, t, m, w, header="time,motor,wingangle")
        expect = ["'wing' not found", "--columns"]
    elif case == "non_numeric":
        write_csv(path, t, m, w)
        lines = path.read_text().splitlines()
        lines[10] = "0.0160,abc,3.0"
        path.write_text("\n".join(lines))
        expect = ["line 11", "'motor'", "'abc' is not a number"]
    elif case in ("backwards", "duplicate"):
        t = t.copy()
        t[20] = t[18] if case == "backwards" else t[19]
        write_csv(path, t, m, w)
        expect = ["line 23", "time goes backwards" if case == "backwards" else
                  "duplicated time", "time must increase"]
    elif case in ("nan", "inf"):
        w = w.copy()
        w[30] = np.nan if case == "nan" else np.inf
        write_csv(path, t, m, w)
        expect = ["line 33", "'wing'", "NaN/inf"]
    elif case == "too_short":
        keep = t < 3.0
        write_csv(path, t[keep], m[keep], w[keep])
        expect = ["too short", "must be at least 4.5 s long"]
    elif case == "no_drive":
        name = "trial.csv"
        path = tmp_path / name
        write_csv(path, t, m, w)
        expect = ["drive unknown", "*_A<deg>_f<Hz>"]
    elif case == "one_column":
        path.write_text("0.0\n0.1\n0.2\n")
        expect = ["three"]
    out = tmp_path / "result.nc"
    code, stdout, stderr = cli(["analyze", path, *NO_SIM, "--out", out], capsys)
    assert_one_line_error(code, stdout, stderr, name, *expect)
    assert not out.exists() and leftovers(tmp_path) == []


@pytest.mark.parametrize("flags, fragment", [
    (["--time-unit", "h"], "--time-unit must be s or ms"),
    (["--angle-unit", "grad"], "--angle-unit must be deg, rad or counts"),
    (["--counts-per-rev", "0"], "--counts-per-rev must be a positive number"),
    (["--cutoff", "-1"], "--cutoff must be a positive number"),
    (["--cutoff", "400"], "--cutoff 400 Hz must be below half the sample rate"),
    (["--cutoff", "0.5"], "is not below --cutoff 0.5 Hz"),
    (["--discard", "2", "--window", "1,5"], "--discard and --window exclude each other"),
    (["--window", "5,1"], "--window needs START,END"),
    (["--window", "2,30"], "--window ends at 30 s, after the trial"),
    (["--columns", "t,m"], "--columns needs three names"),
])
def test_bad_flags(flags, fragment, tmp_path, capsys):
    t, m, w = sine_trial()
    path = write_csv(tmp_path / "run_A30_f1.csv", t, m, w)
    out = tmp_path / "r.nc"
    code, stdout, stderr = cli(["analyze", path, *NO_SIM, "--out", out, *flags], capsys)
    assert_one_line_error(code, stdout, stderr, fragment)
    assert not out.exists()


def test_bad_rig(tmp_path, capsys):
    path = write_csv(tmp_path / "run_A30_f1.csv", *sine_trial())
    code, out, err = cli(["analyze", path, "--inertia", "-1", *RIG[2:], "--no-simulate"], capsys)
    assert_one_line_error(code, out, err, "--inertia must be positive")
    code, out, err = cli(["analyze", path, *RIG[2:], "--no-simulate"], capsys)
    assert_one_line_error(code, out, err, "--inertia is required")


def test_folder_skips_bad_trials_and_analyses_the_rest(tmp_path, capsys):
    folder = tmp_path / "trials"
    folder.mkdir()
    for f in (0.8, 1.0, 1.2):
        write_lab(folder / f"run_A30_f{f:g}.txt", *sine_trial(frequency=f))
    write_lab(folder / "run_A40_f1.txt", *sine_trial(frequency=1.0, amplitude=40.0))
    corrupt = folder / "run_A30_f1.4.txt"
    corrupt.write_text("0.0 1 2\n1.0 x 3\n")
    (folder / "notes_without_drive.txt").write_text("0 1 2\n")
    out = tmp_path / "r.zarr"
    code, stdout, stderr = cli(["analyze", folder, *NO_SIM, "--time-unit", "ms",
                                "--angle-unit", "counts", "--out", out], capsys)
    assert code == 0, stderr
    lines = stderr.strip().splitlines()
    assert any(ln.startswith("skipped run_A30_f1.4.txt: line 2") for ln in lines), stderr
    assert any(ln.startswith("skipped notes_without_drive.txt: drive unknown")
               for ln in lines), stderr
    assert "4 trials analysed, 2 skipped" in lines[-1]
    ds = xr.open_zarr(out, consolidated=False)
    assert ds.sizes == {"motor_amplitude": 2, "frequency": 3}
    assert int(ds.periods.sum() > 0) and int((ds.periods > 0).sum()) == 4
    # The grid cells without a trial are NaN, with no source.
    missing = ds.sel(motor_amplitude=40.0, frequency=0.8)
    assert np.isnan(float(missing.gain)) and str(missing.source.values) == ""
    np.testing.assert_allclose(ds.gain.sel(motor_amplitude=30.0).values, 2.0, rtol=2e-3)
    skipped = json.loads(ds.attrs["skipped"])
    assert {s["source"] for s in skipped} == {"run_A30_f1.4.txt", "notes_without_drive.txt"}


def test_folder_without_usable_trial_fails_whole(tmp_path, capsys):
    folder = tmp_path / "trials"
    folder.mkdir()
    (folder / "run_A30_f1.txt").write_text("0 1 2\n0 1 2\n")
    out = tmp_path / "r.nc"
    code, stdout, stderr = cli(["analyze", folder, *NO_SIM, "--out", out], capsys)
    assert_one_line_error(code, stdout, stderr, "no usable trial (1 skipped",
                          "run_A30_f1.txt: line 2: duplicated time")
    assert not out.exists() and leftovers(tmp_path) == []


def test_manifest_precedence(tmp_path):
    """trials.csv gives the drive over the file name; trials.toml is read only without a CSV;
    a file the manifest does not list falls back to its name."""
    folder = tmp_path / "trials"
    folder.mkdir()
    write_csv(folder / "run_A30_f1.csv", *sine_trial(frequency=1.0))
    write_csv(folder / "b.csv", *sine_trial(frequency=1.5))
    write_csv(folder / "c_A20_f2.csv", *sine_trial(frequency=2.0, amplitude=20.0))
    (folder / "trials.toml").write_text(
        '[[trial]]\nfile = "b.csv"\nmotor_amplitude = 35\nfrequency = 1.5\n')
    drives = {d.path.name: (d.motor_amplitude, d.frequency, d.origin)
              for d in ex.folder_drives(folder)[0]}
    assert drives == {"run_A30_f1.csv": (30.0, 1.0, "file name"),
                      "b.csv": (35.0, 1.5, "trials.toml"),
                      "c_A20_f2.csv": (20.0, 2.0, "file name")}
    (folder / "trials.csv").write_text(
        "file,motor_amplitude,frequency\nrun_A30_f1.csv,31,1.01\nmissing.csv,30,1\n")
    found, problems = ex.folder_drives(folder)
    drives = {d.path.name: (d.motor_amplitude, d.frequency, d.origin) for d in found}
    assert drives["run_A30_f1.csv"] == (31.0, 1.01, "trials.csv")
    assert "b.csv" not in drives  # trials.toml is not read when trials.csv exists
    assert [str(p) for p in problems] == [
        "b.csv: drive unknown (not listed in trials.csv, and its name is not "
        "*_A<deg>_f<Hz>.<ext>)",
        "missing.csv: listed in trials.csv but not found"]


def test_bad_manifest(tmp_path, capsys):
    folder = tmp_path / "trials"
    folder.mkdir()
    write_csv(folder / "run_A30_f1.csv", *sine_trial())
    (folder / "trials.csv").write_text("file,amplitude,frequency\nrun_A30_f1.csv,30,1\n")
    code, out, err = cli(["analyze", folder, *NO_SIM, "--out", tmp_path / "r.nc"], capsys)
    assert_one_line_error(code, out, err, "trials.csv", "'motor_amplitude' not found")


def test_existing_output_kept(tmp_path, capsys):
    path = write_csv(tmp_path / "run_A30_f1.csv", *sine_trial())
    out = tmp_path / "r.nc"
    out.write_text("keep me")
    code, stdout, stderr = cli(["analyze", path, *NO_SIM, "--out", out], capsys)
    assert_one_line_error(code, stdout, stderr, "exists (use --overwrite)")
    assert out.read_text() == "keep me"
    code, stdout, stderr = cli(["analyze", path, *NO_SIM, "--out", tmp_path / "r.txt"], capsys)
    assert_one_line_error(code, stdout, stderr, "must end in .zarr or .nc")


def test_compare_bad_input(tmp_path, capsys):
    path = write_csv(tmp_path / "run_A30_f1.csv", *sine_trial())
    measured = tmp_path / "m.nc"
    assert cli(["analyze", path, *NO_SIM, "--out", measured], capsys)[0] == 0
    other = xr.open_dataset(measured).load()
    other = other.assign_coords(motor_amplitude=[45.0])
    other.to_netcdf(tmp_path / "s45.nc")
    nondim = other.copy()
    nondim.attrs["form"] = "nondimensional"
    nondim.to_netcdf(tmp_path / "nondim.nc")
    (tmp_path / "junk.nc").write_text("not a dataset")
    out = tmp_path / "cmp"
    for args, fragments in [
        ([measured, tmp_path / "s45.nc"], ["no motor amplitude in common", "45"]),
        ([measured, tmp_path / "nondim.nc"], ["SIMULATED", "not a dimensional series"]),
        ([measured, tmp_path / "junk.nc"], ["SIMULATED", "cannot open"]),
        ([tmp_path / "none.nc", measured], ["MEASURED", "no such results"]),
    ]:
        code, stdout, stderr = cli(["compare", *args, "--out", out], capsys)
        assert_one_line_error(code, stdout, stderr, *fragments)
        assert not out.exists() and leftovers(tmp_path) == []
