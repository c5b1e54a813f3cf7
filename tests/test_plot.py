"""`springwing plot`: heatmaps and line plots of sweep results (PNG, PDF) and one-line errors for
bad requests.

The results are a tiny real sweep with the same system, solver and chunk size as
`test_sweep.py` (so, in one pytest process, the chunk function is compiled once for both):
dimensions drag (2), loss (2), motor_amplitude (3), frequency (5).
"""

import struct

import numpy as np
import pytest
from helpers import assert_one_line_error, cli

from springwing_jax.plot import slice_2d
from springwing_jax.sweep import open_results, parse_sweep, run_sweep

F_RESONANT = float(np.sqrt(0.416 / 11.5e-3) / (2 * np.pi))
GRID = {
    "inertia": 11.5e-3,
    "stiffness": 0.416,
    "drag": [0.0, 1.07e-3],
    "loss": [0.0, 0.1],
    "motor_amplitude": [20.0, 50.0, 80.0],
    "frequency": [0.5, F_RESONANT, 1.5, 2.5, 4.0],
}
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
AXES = ["--var", "efficiency", "--x", "frequency", "--y", "motor_amplitude"]
SEL = ["--sel", "drag=1.07e-3", "--sel", "loss=0.1"]


def assert_png(path):
    data = path.read_bytes()
    assert len(data) > 100 and data[:8] == PNG_MAGIC
    assert data[12:16] == b"IHDR"
    width, height = struct.unpack(">II", data[16:24])
    assert width > 100 and height > 100
    import matplotlib.image

    pixels = matplotlib.image.imread(path)  # decodes the whole file
    assert pixels.shape[:2] == (height, width)
    assert np.ptp(pixels[..., :3]) > 0  # not a blank canvas


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = tmp_path_factory.mktemp("results") / "results.zarr"
    spec = parse_sweep({"model": "series", "form": "dimensional", "grid": GRID,
                        "output": {"chunk_size": 16}})
    run_sweep(spec, out, progress=False)
    return out


@pytest.fixture(scope="module")
def single_valued(results, tmp_path_factory):
    """The same results cut to one drag and one loss value: only two multi-valued dims."""
    out = tmp_path_factory.mktemp("single") / "single.zarr"
    open_results(results).isel(drag=[1], loss=[1]).to_zarr(str(out), consolidated=False)
    return out


@pytest.mark.slow
def test_png(tmp_path, capsys, results):
    fig = tmp_path / "fig.png"
    code, out, err = cli(["plot", results, *AXES, *SEL, "--out", fig], capsys)
    assert code == 0, err
    assert err.strip() == f"wrote {fig}"
    assert_png(fig)


def test_pdf_of_a_slice_with_unconverged_points(tmp_path, capsys, results):
    """drag = loss = 0 holds the undamped resonance, NaN in the results: still drawn."""
    assert np.isnan(open_results(results).efficiency.sel(drag=0.0, loss=0.0).values).any()
    fig = tmp_path / "fig.pdf"
    code, _, err = cli(["plot", results, *AXES, "--sel", "drag=0", "--sel", "loss=0",
                        "--out", fig], capsys)
    assert code == 0, err
    data = fig.read_bytes()
    assert data[:5] == b"%PDF-" and data.rstrip().endswith(b"%%EOF")


def test_single_valued_extra_dimensions_need_no_sel(tmp_path, capsys, single_valued):
    fig = tmp_path / "fig.png"
    code, _, err = cli(["plot", single_valued, *AXES, "--out", fig], capsys)
    assert code == 0, err
    assert_png(fig)


def test_overwrite_replaces_figure(tmp_path, capsys, results):
    fig = tmp_path / "fig.png"
    fig.write_bytes(b"old figure")
    code, _, err = cli(["plot", results, *AXES, *SEL, "--out", fig, "--overwrite"], capsys)
    assert code == 0, err
    assert_png(fig)


def test_slice_is_the_selected_data(results):
    """The drawn array is `var(y, x)` at the nearest values of the other dimensions."""
    ds = open_results(results)
    da, chosen = slice_2d(ds, "gain", "frequency", "motor_amplitude",
                          ["drag=0.001", "loss=0.09"])
    assert da.dims == ("motor_amplitude", "frequency")
    np.testing.assert_array_equal(da.values, ds.gain.values[1, 1])
    assert chosen == {"drag": 0.001, "loss": 0.09}
    # x and y swapped: the transpose.
    da, _ = slice_2d(ds, "gain", "motor_amplitude", "frequency", ["drag=0", "loss=0.1"])
    np.testing.assert_array_equal(da.values, ds.gain.values[0, 1].T)


BAD = {
    "unknown-var": (["--var", "lift"], ["--var lift", "not in the results"]),
    "coordinate-as-var": (["--var", "loss"], ["--var loss"]),
    "unknown-x": (["--x", "time"], ["--x time", "not a dimension"]),
    "scalar-coordinate-as-y": (["--y", "inertia"], ["--y inertia", "not a dimension"]),
    "x-equals-y": (["--y", "frequency"], ["--x and --y"]),
    "missing-sel": (["--sel", "drag=0"], ["--sel loss=VALUE", "2 values"]),
    "sel-not-a-number": (["--sel", "loss=high"], ["--sel loss", "not a number"]),
    "sel-unknown-dim": (["--sel", "speed=1"], ["--sel speed", "not a dimension"]),
    "sel-without-equals": (["--sel", "loss"], ["--sel 'loss'", "KEY=VALUE"]),
    "bad-suffix": (["--out", "fig.jpg"], ["--out", ".png or .pdf"]),
}


@pytest.mark.parametrize("case", BAD)
def test_bad_plot_request(tmp_path, capsys, results, case):
    """Exit 2, one line naming the option, and no figure written."""
    options, fragments = BAD[case]
    argv = {"--var": "efficiency", "--x": "frequency", "--y": "motor_amplitude",
            "--out": str(tmp_path / "fig.png")}
    sel = SEL if "--sel" not in options else []
    for key, value in zip(options[::2], options[1::2]):
        if key == "--sel":
            sel = [*sel, key, value]
        else:
            argv[key] = str(tmp_path / value) if key == "--out" else value
    code, out, err = cli(["plot", results, *[x for kv in argv.items() for x in kv], *sel],
                         capsys)
    assert_one_line_error(code, out, err, *fragments)
    assert list(tmp_path.iterdir()) == []


def test_existing_figure_refused(tmp_path, capsys, results):
    fig = tmp_path / "fig.png"
    fig.write_bytes(b"old figure")
    code, out, err = cli(["plot", results, *AXES, *SEL, "--out", fig], capsys)
    assert_one_line_error(code, out, err, "--out", "exists", "--overwrite")
    assert fig.read_bytes() == b"old figure"
    assert list(tmp_path.iterdir()) == [fig]


@pytest.mark.parametrize("what", ["missing", "not-results"])
def test_unreadable_results(tmp_path, capsys, what):
    source = tmp_path / ("nothing.zarr" if what == "missing" else "notes.nc")
    if what == "not-results":
        source.write_text("not a dataset")
    fig = tmp_path / "fig.png"
    code, out, err = cli(["plot", source, *AXES, "--out", fig], capsys)
    assert_one_line_error(code, out, err, source.name,
                          "no such results" if what == "missing" else "cannot open")
    assert not fig.exists()


def test_sel_on_a_plotted_dimension(tmp_path, capsys, results):
    fig = tmp_path / "fig.png"
    code, out, err = cli(["plot", results, *AXES, *SEL, "--sel", "frequency=1.5",
                          "--out", fig], capsys)
    assert_one_line_error(code, out, err, "--sel frequency")
    assert not fig.exists()


def test_out_in_missing_folder(tmp_path, capsys, results):
    fig = tmp_path / "missing" / "fig.png"
    code, out, err = cli(["plot", results, *AXES, *SEL, "--out", fig], capsys)
    assert_one_line_error(code, out, err, "--out", "does not exist")
    assert list(tmp_path.iterdir()) == []


# Line plots: `--y` omitted.

@pytest.fixture
def drawn(monkeypatch):
    """What each saved figure held: one list of (x data, y data, label) per figure."""
    import matplotlib.figure

    figures = []
    save = matplotlib.figure.Figure.savefig

    def record(fig, *args, **kwargs):
        figures.append([(line.get_xdata(), line.get_ydata(), line.get_label())
                        for line in fig.axes[0].lines])
        return save(fig, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", record)
    return figures


def test_line_plot_against_a_dimension(tmp_path, capsys, results, drawn):
    """One line per motor amplitude, each the selected efficiency over frequency; the legend
    names the value and its unit."""
    fig = tmp_path / "lines.png"
    code, _, err = cli(["plot", results, "--var", "efficiency", "--x", "frequency", *SEL,
                        "--out", fig], capsys)
    assert code == 0, err
    assert_png(fig)
    ds = open_results(results).sel(drag=1.07e-3, loss=0.1)
    (lines,) = drawn
    assert len(lines) == ds.sizes["motor_amplitude"]
    for (xs, ys, label), amp in zip(lines, ds.motor_amplitude.values):
        np.testing.assert_array_equal(xs, ds.frequency.values)
        np.testing.assert_array_equal(ys, ds.efficiency.sel(motor_amplitude=amp).values)
        assert label == f"motor_amplitude = {amp:g} {ds.motor_amplitude.attrs['units']}"


def test_line_plot_against_a_variable(tmp_path, capsys, results, drawn):
    """`--x weis_fogh` (a data variable): the line runs along the first free dimension
    (motor_amplitude), one line per frequency."""
    fig = tmp_path / "lines.pdf"
    code, _, err = cli(["plot", results, "--var", "gain", "--x", "weis_fogh", *SEL,
                        "--out", fig], capsys)
    assert code == 0, err
    assert fig.read_bytes()[:5] == b"%PDF-"
    ds = open_results(results).sel(drag=1.07e-3, loss=0.1)
    (lines,) = drawn
    assert len(lines) == ds.sizes["frequency"]
    for (xs, ys, _), f in zip(lines, ds.frequency.values):
        np.testing.assert_array_equal(xs, ds.weis_fogh.sel(frequency=f).values)
        np.testing.assert_array_equal(ys, ds.gain.sel(frequency=f).values)


def test_line_plot_of_a_single_line(tmp_path, capsys, single_valued, drawn):
    fig = tmp_path / "line.png"
    code, _, err = cli(["plot", single_valued, "--var", "phase", "--x", "frequency",
                        "--sel", "motor_amplitude=50", "--out", fig], capsys)
    assert code == 0, err
    assert_png(fig)
    assert len(drawn[0]) == 1


LINE_BAD = {
    "unknown-var": (["--var", "lift", "--x", "frequency", *SEL], ["--var lift"]),
    "unknown-x": (["--var", "gain", "--x", "time", *SEL], ["--x time", "neither"]),
    "x-is-var": (["--var", "gain", "--x", "gain", *SEL], ["--x and --var"]),
    "too-many-dims": (["--var", "gain", "--x", "frequency", "--sel", "drag=0"],
                      ["too many dimensions", "loss, motor_amplitude"]),
    "sel-on-x": (["--var", "gain", "--x", "frequency", *SEL, "--sel", "frequency=1"],
                 ["--sel frequency"]),
}


@pytest.mark.parametrize("case", LINE_BAD)
def test_bad_line_plot_request(tmp_path, capsys, results, case):
    options, fragments = LINE_BAD[case]
    code, out, err = cli(["plot", results, *options, "--out", tmp_path / "fig.png"], capsys)
    assert_one_line_error(code, out, err, *fragments)
    assert list(tmp_path.iterdir()) == []


# The figures' style: labels from the declarations, the exact resonance line.

@pytest.fixture
def labelled(monkeypatch):
    """What each saved figure's main axes showed: labels, title, colour bar label, lines."""
    import matplotlib.figure

    figures = []
    save = matplotlib.figure.Figure.savefig

    def record(fig, *args, **kwargs):
        ax = fig.axes[0]
        figures.append(dict(
            xlabel=ax.get_xlabel(), ylabel=ax.get_ylabel(), title=ax.get_title(),
            colorbar=fig.axes[1].get_ylabel() if len(fig.axes) > 1 else None,
            lines=[(line.get_xdata(), line.get_ydata(), line.get_label()) for line in ax.lines]))
        return save(fig, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", record)
    return figures


def _flat(text):
    return " ".join(text.split())


def test_heatmap_is_labelled_from_the_declarations(tmp_path, capsys, results, labelled):
    """Axis labels are the parameters' declared descriptions with their units, the title the
    observable's description and what is fixed: not the bare names."""
    from springwing_jax import PointResult, SeriesSpringWing, observables
    from springwing_jax.models import parameters

    code, _, err = cli(["plot", results, *AXES, *SEL, "--out", tmp_path / "map.png"], capsys)
    assert code == 0, err
    (shown,) = labelled
    declared = parameters(SeriesSpringWing)
    assert _flat(shown["xlabel"]) == f"{declared['frequency']['description']} (Hz)"
    assert _flat(shown["ylabel"]) == f"{declared['motor_amplitude']['description']} (deg)"
    efficiency = observables(PointResult)["efficiency"].description
    assert _flat(shown["title"]).startswith(efficiency[0].upper() + efficiency[1:])
    assert "dimensional series model" in _flat(shown["title"])
    assert "drag = 0.00107 N m s^2" in _flat(shown["title"])
    assert shown["colorbar"] == "efficiency (-)"


@pytest.mark.slow
def test_heatmap_draws_the_exact_resonance(tmp_path, capsys, results, labelled):
    """Over frequency, each motor amplitude's row carries its exact resonant frequency: the
    `resonance` of the row's wing, not the sampled peak of 5 frequencies."""
    import jax.numpy as jnp

    import springwing_jax as sw

    code, _, err = cli(["plot", results, *AXES, *SEL, "--out", tmp_path / "map.png"], capsys)
    assert code == 0, err
    ((xs, ys, label),) = labelled[0]["lines"]
    assert label == "resonance (exact)"
    ds = open_results(results)
    np.testing.assert_array_equal(ys, ds.motor_amplitude.values)
    for f_r, amp in zip(xs, ds.motor_amplitude.values):
        wing = sw.SeriesSpringWing(11.5e-3, 0.416, 1.07e-3, 0.1, jnp.deg2rad(float(amp)), 1.0)
        assert f_r == pytest.approx(float(sw.resonance_jit(wing).resonant_frequency), rel=1e-12)
    # Between the grid's frequencies: the sampled peak (one of them) would not be.
    assert not np.isin(xs, ds.frequency.values).any()


def test_heatmap_without_a_resonance_shows_the_sampled_peak(tmp_path, capsys, results,
                                                            labelled):
    """No drag: no resonance to search for; the sampled gain peak of each row instead."""
    code, _, err = cli(["plot", results, *AXES, "--sel", "drag=0", "--sel", "loss=0.1",
                        "--out", tmp_path / "map.png"], capsys)
    assert code == 0, err
    ((xs, _, label),) = labelled[0]["lines"]
    assert label == "peak gain (sampled)"
    gain = open_results(results).gain.sel(drag=0.0, loss=0.1)
    expected = gain.frequency.values[np.nanargmax(gain.transpose("motor_amplitude", "frequency")
                                                  .values, axis=1)]
    np.testing.assert_array_equal(xs, expected)
