"""The paper figures and the validation report (`springwing figures`).

One quick run (small grids) renders every figure into a temporary folder; the tests check the
images, the data beside them, that the report is recomputed from that data, and the report's
keys. The statistics helpers are checked against scipy.
"""

import json
import shutil

import matplotlib.image as mpimg
import numpy as np
import pytest
import scipy.stats
import xarray as xr
from helpers import assert_one_line_error, cli

from springwing_jax import style
from springwing_jax.figures import FIGURES, build_report, make_all
from springwing_jax.figures._stats import linear_fit, t_quantile

DPI = style.RC["savefig.dpi"]

# The arrays each figure draws, with their dimensions.
PLOTTED = {
    "weis_fogh_diagram": {"closed_form": ("case", "torque", "q"), "sim_angle": ("case", "sample"),
                          "sim_aero": ("case", "sample"), "sim_inertial": ("case", "sample")},
    "gain_maps": {"gain": ("inertia", "stiffness", "motor_amplitude", "frequency"),
                  "resonant_frequency": ("inertia", "stiffness", "resonance_amplitude"),
                  "bennett_frequency": ("inertia", "stiffness", "resonance_amplitude")},
    "efficiency_maps": {"efficiency": ("inertia", "stiffness", "motor_amplitude", "frequency"),
                        "resonant_frequency": ("inertia", "stiffness", "resonance_amplitude")},
    "resonance_vs_natural": {
        "resonant_frequency": ("inertia", "stiffness", "loss", "motor_amplitude"),
        "polyfit_frequency": ("inertia", "stiffness", "motor_amplitude")},
    "quality_factor": {"quality_factor": ("inertia", "stiffness", "loss", "motor_amplitude"),
                       "weis_fogh": ("inertia", "stiffness", "loss", "motor_amplitude"),
                       "reduced_stiffness": ("inertia", "stiffness", "loss", "motor_amplitude")},
    "parallel_efficiency": {"closed_form": ("loss", "n_line"),
                            "engine_efficiency": ("loss", "weis_fogh")},
    "series_efficiency_maps": {"efficiency": ("loss", "weis_fogh", "reduced_stiffness"),
                               "curve_efficiency": ("curve_loss", "curve_n"),
                               "curve_parallel": ("curve_loss", "curve_n"),
                               "curve_ssd": ("curve_loss",)},
    "insects": {"weis_fogh": ("flyer",), "q_engine": ("loss", "flyer"), "q_paper": ("flyer",)},
    "efficiency_touch": {"k_star": ("weis_fogh",),
                         "one_minus_efficiency": ("weis_fogh", "side", "offset"),
                         "scan_spring_torque": ("weis_fogh", "scan_k")},
    "self_excited": {"mean_power": ("sync_fraction", "time_to_peak"),
                     "frequency_ratio": ("sync_fraction", "time_to_peak"),
                     "regime": ("sync_fraction", "time_to_peak")},
}


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("figures")
    written = make_all(out, quick=True, stream=False)
    return out, written


def test_every_figure_has_a_table_of_plotted_arrays():
    assert set(PLOTTED) == set(FIGURES)


@pytest.mark.slow  # the quick figure run (all figures' data)
@pytest.mark.parametrize("name", list(FIGURES))
def test_figure_images_and_data(quick, name):
    out, written = quick
    png, pdf, nc = (out / f"{name}{s}" for s in (".png", ".pdf", ".nc"))
    assert set(written[name]) == {png, pdf, nc}
    image = mpimg.imread(png)
    height, width = image.shape[:2]
    # Every figure is one column or one page wide at the style's resolution.
    assert width in {round(style.COLUMN_WIDTH * DPI), round(style.PAGE_WIDTH * DPI)}
    assert 0.25 * width < height < 1.2 * width
    assert image.ndim == 3 and np.ptp(image[..., :3]) > 0.5  # not blank
    head = pdf.read_bytes()[:5]
    assert head == b"%PDF-" and pdf.stat().st_size > 5000
    with xr.open_dataset(nc) as ds:
        for var, dims in PLOTTED[name].items():
            assert var in ds, var
            assert ds[var].dims == dims, (var, ds[var].dims)
            assert np.isfinite(ds[var].values).mean() > 0.8, var
        assert ds.attrs["quick"] == 1


@pytest.mark.slow  # the quick figure run (all figures' data)
def test_report_json_has_every_key(quick):
    out, _ = quick
    report = json.loads((out / "report.json").read_text())
    for key in ("q_fit", "k_hat_vs_bennett", "eta_on_bennett_gamma0", "eta_decreasing_in_n",
                "insects", "added_mass_inertia", "drag_coefficient_0",
                "drag_torque_from_geometry", "gamma0_touch", "entries"):
        assert report[key] is not None, key
    assert {row["loss"] for row in report["q_fit"]} >= {0.0, 0.1, 0.2}
    for row in report["q_fit"]:
        assert set(row) >= {"loss", "slope", "intercept", "slope_ci95", "intercept_ci95", "r2",
                            "n_points"}
        lo, hi = row["slope_ci95"]
        assert lo < row["slope"] < hi
        lo, hi = row["intercept_ci95"]
        assert lo < row["intercept"] < hi
    for row in report["k_hat_vs_bennett"]:
        assert set(row) >= {"loss", "rmse", "r2", "n_points"}
    eta = report["eta_on_bennett_gamma0"]
    assert [r["weis_fogh"] for r in eta] == [1.0, 2.0, 3.0, 5.0, 10.0]
    for r in eta:
        assert r["reduced_stiffness"] == pytest.approx(np.sqrt(1 + 4 / r["weis_fogh"] ** 2))
        assert 0.9 < r["efficiency"] <= 1 + 1e-8
    dec = report["eta_decreasing_in_n"]
    assert set(dec) == {"loss", "all_decreasing", "worst_increase"}
    assert min(dec["loss"]) > 0
    assert set(report["insects"]) == {"fruit_fly", "hawkmoth", "bumblebee"}
    for v in report["insects"].values():
        assert set(v) >= {"weis_fogh", "q_engine", "q_paper"}
    assert report["added_mass_inertia"] == pytest.approx(3.465e-4, rel=1e-3)
    for e in report["entries"]:
        assert e["verdict"] in ("agrees", "differs", "not comparable")
        assert e["why"] and e["points"]
    md = (out / "REPORT.md").read_text()
    assert md.count("## ") == len(report["entries"])


@pytest.mark.slow  # the quick figure run (all figures' data)
def test_report_is_recomputed_from_the_data(quick, tmp_path):
    out, _ = quick
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    before = json.loads((copy / "report.json").read_text())
    path = copy / "quality_factor.nc"
    with xr.open_dataset(path) as ds:
        ds = ds.load()
    ds["quality_factor"] = ds.quality_factor * 2.0
    ds.to_netcdf(path)
    build_report(copy)
    after = json.loads((copy / "report.json").read_text())
    for b, a in zip(before["q_fit"], after["q_fit"]):
        assert a["slope"] == pytest.approx(2 * b["slope"], rel=1e-10)
        assert a["intercept"] == pytest.approx(2 * b["intercept"], rel=1e-10, abs=1e-12)
    fly_b, fly_a = before["insects"]["hawkmoth"], after["insects"]["hawkmoth"]
    assert fly_a["q_engine"] == pytest.approx(2 * fly_b["q_engine"], rel=1e-10)
    assert fly_a["q_paper"] == fly_b["q_paper"]
    # Without the data the entries are not made up: they are reported missing.
    path.unlink()
    build_report(copy)
    gone = json.loads((copy / "report.json").read_text())
    assert gone["q_fit"] is None and "quality_factor" in gone["missing"]


@pytest.mark.slow  # the quick figure run (all figures' data)
def test_gamma0_efficiency_is_one_only_at_a_touch_point(quick):
    """The eta = 1 stiffness is a root: eta falls on both sides, as |K - K*|^3."""
    out, _ = quick
    with xr.open_dataset(out / "efficiency_touch.nc") as ds:
        eta = ds.efficiency_at_k_star.values
        om = ds.one_minus_efficiency.values
        off = ds.offset.values
    assert np.all(np.abs(1 - eta) < 1e-8)
    assert np.all(om > 0)
    assert np.all(np.diff(om, axis=-1) > 0)  # increasing away from K*, both sides
    small = (om > 1e-8) & (om < 1e-3)
    for i, s in zip(*np.nonzero(small.sum(axis=-1) >= 3)):
        ok = small[i, s]
        slope = np.polyfit(np.log(off[ok]), np.log(om[i, s, ok]), 1)[0]
        assert 2.7 < slope < 3.3


def test_t_quantile_and_fit_against_scipy():
    for dof in (1, 3, 25, 106):
        assert t_quantile(0.975, dof) == pytest.approx(scipy.stats.t.ppf(0.975, dof), rel=1e-10)
    rng = np.random.default_rng(0)
    x = rng.uniform(1, 6, 40)
    y = 0.2 * x + 1.1 + rng.normal(0, 0.05, 40)
    y[3] = np.nan
    fit = linear_fit(x, y)
    ok = np.isfinite(y)
    ref = scipy.stats.linregress(x[ok], y[ok])
    t = scipy.stats.t.ppf(0.975, ok.sum() - 2)
    assert fit["n_points"] == 39 and fit["n_left_out"] == 1
    assert fit["slope"] == pytest.approx(ref.slope, rel=1e-12)
    assert fit["intercept"] == pytest.approx(ref.intercept, rel=1e-12)
    assert fit["slope_ci95"][1] - fit["slope"] == pytest.approx(t * ref.stderr, rel=1e-9)
    assert fit["intercept_ci95"][1] - fit["intercept"] == pytest.approx(
        t * ref.intercept_stderr, rel=1e-9)
    assert fit["r2"] == pytest.approx(ref.rvalue**2, rel=1e-12)


def test_cli_rejects_unknown_figure(tmp_path, capsys):
    out = tmp_path / "figs"
    code, stdout, stderr = cli(["figures", "--out", str(out), "--only", "gain_maps,nope"], capsys)
    assert_one_line_error(code, stdout, stderr, "--only", "nope")
    assert not out.exists()
