"""Sweeps: TOML grid files, chunked `jit(vmap)` runs, the resumable store, the dask backend.

Every sweep run here has the same system, form, solver settings and chunk size (dimensional
series, default `SolverConfig`, `chunk_size = 16`), so the chunk function is compiled once per
process (`_chunks.chunk_solver` caches it) and shared with `test_plot.py`. Only the grid values and
sizes change between tests. The grid holds one undamped resonant point (`drag = loss = 0` at
`f0 = sqrt(k/I) / 2 pi`), which has no periodic steady state and comes back NaN with
`converged = False`, so the bit-for-bit comparisons also compare NaNs (`equal_nan`).

Two tests start real processes: the kill -9 test (`springwing sweep` as a subprocess) and the
dask tests (LocalCluster worker processes).
"""

import json
import math
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import assert_one_line_error, cli, compile_cache_in_tmp

import springwing_jax as sw
from springwing_jax.sweep import (
    SweepError,
    SweepInterrupted,
    _chunks,
    _store,
    load_sweep,
    open_results,
    parse_sweep,
    run_sweep,
)

REPO = Path(__file__).resolve().parents[1]
INERTIA, STIFFNESS, DRAG = 11.5e-3, 0.416, 1.07e-3
F_RESONANT = float(np.sqrt(STIFFNESS / INERTIA) / (2 * np.pi))  # undamped resonance, Hz
CHUNK = 16

# The shared tiny grid: 2 x 2 x 3 x 5 = 60 points, 4 chunks of 16 (the last holds 12 + 4 padding).
BASE_GRID = {
    "inertia": "11.5e-3",
    "stiffness": "0.416",
    "drag": "[0.0, 1.07e-3]",
    "loss": "[0.0, 0.1]",
    "motor_amplitude": "[20.0, 50.0, 80.0]",  # degrees
    "frequency": f"[0.5, {F_RESONANT!r}, 1.5, 2.5, 4.0]",
}
DIMS = ("drag", "loss", "motor_amplitude", "frequency")
SHAPE = (2, 2, 3, 5)


def sweep_toml(grid=None, *, head=('model = "series"', 'form = "dimensional"'), extra=(),
               solver=(), output=(f"chunk_size = {CHUNK}",)):
    """TOML text of the tiny sweep; `grid` overrides entries (None drops one)."""
    entries = {**BASE_GRID, **(grid or {})}
    lines = [*head, *extra, "", "[grid]"]
    lines += [f"{k} = {v}" for k, v in entries.items() if v is not None]
    if solver:
        lines += ["", "[solver]", *solver]
    if output:
        lines += ["", "[output]", *output]
    return "\n".join(lines) + "\n"


def big_grid(n_motor):
    """The tiny sweep with `n_motor` motor amplitudes: 20 n_motor points, same compilation."""
    return sweep_toml({"motor_amplitude": f"{{ linspace = [10.0, 80.0, {n_motor}] }}"})


def assert_same_results(a, b):
    """Same dims, coordinates and variables, every value equal bit for bit (NaN == NaN)."""
    assert dict(a.sizes) == dict(b.sizes)
    assert set(a.coords) == set(b.coords)
    assert set(a.data_vars) == set(b.data_vars)
    for name in [*a.coords, *a.data_vars]:
        x, y = a[name].values, b[name].values
        assert a[name].dims == b[name].dims, name
        assert x.dtype == y.dtype, (name, x.dtype, y.dtype)
        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), name


def done_markers(out):
    """Chunks marked done (a `N.tmp` is a marker a killed run had not finished writing)."""
    return {int(p.name) for p in (_store.work_path(out) / "done").iterdir() if p.name.isdigit()}


_compile_cache_in_tmp = pytest.fixture(scope="module", autouse=True,
                        name="_compile_cache_in_tmp")(
    compile_cache_in_tmp)


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("tiny") / "tiny.toml"
    path.write_text(sweep_toml())
    return path


@pytest.fixture(scope="module")
def spec(sweep_file):
    return load_sweep(sweep_file)


@pytest.fixture(scope="module")
def reference(spec):
    """The clean in-memory run every stored result is compared with."""
    ds = run_sweep(spec, progress=False)
    assert ds.converged.shape == SHAPE
    return ds


@pytest.fixture(scope="module")
def clean_zarr(spec, tmp_path_factory):
    out = tmp_path_factory.mktemp("clean") / "clean.zarr"
    return run_sweep(spec, out, progress=False), out


@pytest.fixture
def spy_solve_chunk(monkeypatch):
    """Record the `start` of every chunk dispatched (solved) in this process."""
    starts = []
    real = _chunks.dispatch

    def counting(spec, start):
        starts.append(start)
        return real(spec, start)

    monkeypatch.setattr(_chunks, "dispatch", counting)
    return starts


def interrupt_on_write(monkeypatch, call):
    """Make the work store's writer raise KeyboardInterrupt on its `call`-th chunk."""
    real = _store.WorkStore.write_chunk
    calls = []

    def flaky(self, index, results):
        calls.append(index)
        if len(calls) == call:
            raise KeyboardInterrupt
        return real(self, index, results)

    monkeypatch.setattr(_store.WorkStore, "write_chunk", flaky)
    return lambda: monkeypatch.setattr(_store.WorkStore, "write_chunk", real)


# ------------------------------------------------------------------------- values of a sweep


def _point_model(p):
    """The `SeriesSpringWing` of one Dataset point, built here (motor amplitude deg -> rad)."""

    def f(x):
        return jnp.asarray(np.float64(x))

    return sw.SeriesSpringWing(
        inertia=f(p.inertia), stiffness=f(p.stiffness), drag=f(p.drag), loss=f(p.loss),
        motor_amplitude=f(np.deg2rad(float(p.motor_amplitude))), frequency=f(p.frequency),
    )


# Diagnostics that are ~1e-13 by construction are compared absolutely, not relatively.
NEAR_ZERO = {"energy_residual": 1e-14, "residual": 1e-14, "error_estimate": 1e-14}


@pytest.mark.parametrize("index", [
    (0, 0, 0, 0),  # first point of the first chunk
    (0, 0, 1, 1),  # drag = loss = 0 at f0: no steady state, NaN and not converged
    (1, 0, 2, 3),
    (1, 1, 1, 2),
    (1, 1, 2, 4),  # last point: inside the padded last chunk
])
@pytest.mark.slow
def test_values_equal_solve_point(clean_zarr, index):
    """Every stored variable equals `solve_point` at that point's parameters (rtol 1e-12)."""
    ds, _ = clean_zarr
    p = ds.isel(dict(zip(DIMS, index)))
    result = sw.solve_point_jit(_point_model(p), sw.SolverConfig())
    assert bool(p.converged) == bool(result.converged)
    if index == (0, 0, 1, 1):
        assert not bool(p.converged) and np.isnan(float(p.efficiency))
    for name in ds.data_vars:
        stored, expected = p[name].values, np.asarray(getattr(result, name))
        if stored.dtype.kind != "f":
            assert stored == expected, name
        elif name in NEAR_ZERO:
            np.testing.assert_allclose(stored, expected, rtol=0, atol=NEAR_ZERO[name],
                                       err_msg=name)
        else:
            np.testing.assert_allclose(stored, expected, rtol=1e-12, atol=0, err_msg=name)


@pytest.mark.parametrize("index", [(1, 0, 2, 3), (0, 0, 1, 1)])
def test_values_equal_springwing_point(clean_zarr, capsys, index):
    """`springwing point --json` (motor amplitude in degrees, as in the sweep file) at a stored
    point gives the stored values; a point that did not converge is null / false in both."""
    ds, _ = clean_zarr
    p = ds.isel(dict(zip(DIMS, index)))
    flags = []
    for name in ("inertia", "stiffness", "drag", "loss", "motor_amplitude", "frequency"):
        flags += [f"--{name.replace('_', '-')}", repr(float(p[name]))]
    code, out, _ = cli(["point", *flags, "--json"], capsys)
    assert code == 0
    got = json.loads(out)
    assert got["converged"] == bool(p.converged)
    for name in ("wing_amplitude", "phase", "gain", "efficiency", "weis_fogh",
                 "reduced_stiffness", "forcing_amplitude", "work_aero", "work_structural",
                 "work_motor_net", "work_motor_positive"):
        stored = float(p[name])
        if math.isnan(stored):
            assert got[name] is None, name
        else:
            np.testing.assert_allclose(got[name], stored, rtol=1e-12, atol=0, err_msg=name)


# ----------------------------------------------------------------------- layout and metadata


def test_arange_includes_stop_on_grid():
    spec = parse_sweep({"model": "series", "form": "dimensional", "grid": {
        "inertia": 1.0, "stiffness": 1.0, "drag": 1.0, "loss": 0.1,
        "motor_amplitude": {"arange": [10, 65, 5]}, "frequency": {"arange": [1, 2, 0.3]}}})
    np.testing.assert_array_equal(spec.axes["motor_amplitude"], np.arange(10, 66, 5.0))
    assert len(spec.axes["motor_amplitude"]) == 12 and spec.axes["motor_amplitude"][-1] == 65
    # Off the grid, the stop is not reached: 1, 1.3, 1.6, 1.9.
    np.testing.assert_allclose(spec.axes["frequency"], [1.0, 1.3, 1.6, 1.9], rtol=1e-15)
    # The packaged quickstart: 12 motor amplitudes to 65 deg x 36 frequencies to 4 Hz.
    quick = load_sweep(REPO / "springwing_jax" / "data" / "quickstart.toml")
    assert quick.shape == (12, 36)
    assert quick.axes["motor_amplitude"][-1] == 65
    np.testing.assert_allclose(quick.axes["frequency"][[0, -1]], [0.5, 4.0], rtol=1e-14)


def test_dims_coords_units_and_attrs(clean_zarr, spec):
    """Lists are dimensions (in file order), numbers scalar coordinates; coordinates carry units;
    attrs hold the resolved sweep, the package version and the solver settings."""
    ds, _ = clean_zarr
    assert tuple(ds.efficiency.dims) == DIMS
    assert ds.efficiency.shape == SHAPE
    for name in ("inertia", "stiffness"):
        assert name in ds.coords and ds[name].ndim == 0 and name not in ds.dims
    assert float(ds.inertia) == INERTIA and float(ds.stiffness) == STIFFNESS
    np.testing.assert_array_equal(ds.frequency.values, [0.5, F_RESONANT, 1.5, 2.5, 4.0])
    np.testing.assert_array_equal(ds.motor_amplitude.values, [20.0, 50.0, 80.0])
    units = {"inertia": "kg m^2", "stiffness": "N m/rad", "drag": "N m s^2", "loss": "1",
             "motor_amplitude": "deg", "frequency": "Hz"}
    for name, unit in units.items():
        assert ds[name].attrs["units"] == unit, name
    assert ds.efficiency.attrs["units"] == "1" and ds.work_aero.attrs["units"] == "J"
    assert ds.converged.dtype == np.bool_ and ds.iterations.dtype == np.int32
    assert json.loads(ds.attrs["sweep"]) == spec.to_dict()
    assert json.loads(ds.attrs["sweep"])["grid"]["frequency"][1] == F_RESONANT
    assert ds.attrs["springwing_jax_version"] == sw.__version__
    assert json.loads(ds.attrs["solver"]) == sw.SolverConfig().to_dict()
    assert ds.attrs["model"] == "series" and ds.attrs["form"] == "dimensional"


def test_stored_equals_in_memory(clean_zarr, reference):
    ds, out = clean_zarr
    assert_same_results(ds, reference)
    assert out.is_dir() and not _store.work_path(out).exists()
    assert not out.with_name(out.name + ".tmp").exists()


def test_netcdf_equals_zarr(clean_zarr, spec, tmp_path):
    zarr_ds, _ = clean_zarr
    out = tmp_path / "results.nc"
    nc = run_sweep(spec, out, progress=False)
    assert out.is_file() and out.read_bytes()[:4] == b"\x89HDF"  # netCDF4 is HDF5 inside
    assert not _store.work_path(out).exists()
    assert_same_results(nc, zarr_ds)
    reopened = open_results(out)
    assert_same_results(reopened, zarr_ds)
    for key in ("sweep", "solver", "springwing_jax_version", "model", "form"):
        assert reopened.attrs[key] == zarr_ds.attrs[key], key
    for name in ("motor_amplitude", "frequency", "inertia"):
        assert reopened[name].attrs["units"] == zarr_ds[name].attrs["units"]
    reopened.close()
    nc.close()


# ---------------------------------------------------------------- bounded memory: fixed chunks


def test_chunk_solver_always_sees_chunk_size_arrays(monkeypatch, spec):
    """The compiled function is called with arrays of exactly `chunk_size` (the last chunk is
    padded), whatever the grid size, and so compiles once for grids of any size."""
    calls = []
    real = _chunks.chunk_values

    def spy(spec, start, chunk_size):
        values, valid = real(spec, start, chunk_size)
        calls.append({k: np.shape(v) for k, v in values.items()})
        return values, valid

    monkeypatch.setattr(_chunks, "chunk_values", spy)
    small = spec
    large = parse_sweep(tomllib.loads(big_grid(25)))  # 500 points, 32 chunks
    for s in (small, large):
        calls.clear()
        ds = run_sweep(s, progress=False)
        assert ds.converged.size == s.size
        assert len(calls) == -(-s.size // CHUNK)
        assert all(shapes == {k: (CHUNK,) for k in BASE_GRID} for shapes in calls), calls
    compiled = _chunks._solver(spec)
    assert compiled is _chunks._solver(large)  # one function for both grids
    assert compiled._cache_size() == 1

    # A grid of 10^8 points: one chunk's values are chunk_size long, nothing grid-sized exists.
    huge = parse_sweep({"model": "series", "form": "dimensional", "grid": {
        "inertia": 1.0, "stiffness": 1.0, "drag": 1.0, "loss": 0.1,
        "motor_amplitude": {"linspace": [1, 80, 10_000]},
        "frequency": {"linspace": [0.1, 10, 10_000]}}, "output": {"chunk_size": CHUNK}})
    assert huge.size == 10**8
    assert sum(v.size for v in huge.axes.values()) == 20_000
    values, valid = _chunks.chunk_values(huge, huge.size - 5, CHUNK)
    assert valid == 5
    assert {k: v.shape for k, v in values.items()} == {
        k: (CHUNK,) for k in ("inertia", "stiffness", "drag", "loss", "motor_amplitude",
                              "frequency")}
    # Padding repeats the grid's final point.
    assert values["motor_amplitude"][4] == 80 and values["frequency"][4] == 10
    assert np.all(values["motor_amplitude"][5:] == 80) and np.all(values["frequency"][5:] == 10)
    # Within the chunk, the points are the grid's, in C order.
    assert values["frequency"][0] == huge.axes["frequency"][-5]


def test_zarr_output_of_unaligned_grid(tmp_path, capsys):
    path = tmp_path / "unaligned.toml"
    path.write_text(big_grid(25))  # 500 points, 32 chunks; rows of 5 do not tile 16
    out = tmp_path / "out.zarr"
    code, _, err = cli(["sweep", path, "--out", out, "--no-progress"], capsys)
    assert code == 0, err
    ds = open_results(out)
    assert ds.efficiency.shape == (2, 2, 25, 5)
    assert_same_results(ds, run_sweep(load_sweep(path), progress=False))


@pytest.mark.slow
def test_last_chunk_results_are_unpadded(spec):
    result = _chunks.solve_chunk(spec, 48)
    assert {len(v) for v in result.values()} == {spec.size - 48}


# ----------------------------------------------------------------------- malformed sweep files


MALFORMED = [
    ("unknown-top-level-key", sweep_toml(extra=['colour = "red"']), ["colour", "unknown key"]),
    ("unknown-grid-key", sweep_toml({"wingspan": "0.1"}), ["grid.wingspan", "unknown parameter"]),
    ("parameter-of-other-model", sweep_toml({"torque_amplitude": "0.05"}),
     ["grid.torque_amplitude", "unknown parameter"]),
    ("missing-parameter", sweep_toml({"drag": None}), ["grid.drag", "missing"]),
    ("missing-model", sweep_toml(head=['form = "dimensional"']), ["model", "missing"]),
    ("wrong-model", sweep_toml(head=['model = "serial"', 'form = "dimensional"']),
     ["model", "'serial'"]),
    ("wrong-form", sweep_toml(head=['model = "series"', 'form = "dimensionless"']),
     ["form", "'dimensionless'"]),
    ("string-value", sweep_toml({"loss": '"0.1"'}), ["grid.loss", "str"]),
    ("string-in-list", sweep_toml({"loss": '[0.0, "0.1"]'}), ["grid.loss[1]", "expected a number"]),
    ("boolean-value", sweep_toml({"loss": "true"}), ["grid.loss", "bool"]),
    ("empty-list", sweep_toml({"loss": "[]"}), ["grid.loss", "empty list"]),
    ("linspace-two-args", sweep_toml({"frequency": "{ linspace = [0.5, 4.0] }"}),
     ["grid.frequency.linspace", "3 numbers"]),
    ("unknown-range", sweep_toml({"frequency": "{ logspace = [0.5, 4.0, 5] }"}),
     ["grid.frequency", "logspace"]),
    ("geomspace-zero-bound", sweep_toml({"frequency": "{ geomspace = [0.0, 4.0, 5] }"}),
     ["grid.frequency.geomspace", "positive"]),
    ("geomspace-negative-bound", sweep_toml({"frequency": "{ geomspace = [0.5, -4.0, 5] }"}),
     ["grid.frequency.geomspace", "positive"]),
    ("arange-wrong-sign-step", sweep_toml({"motor_amplitude": "{ arange = [10, 60, -5] }"}),
     ["grid.motor_amplitude.arange", "step -5"]),
    ("arange-zero-step", sweep_toml({"motor_amplitude": "{ arange = [10, 60, 0] }"}),
     ["grid.motor_amplitude.arange", "step 0"]),
    ("linspace-zero-count", sweep_toml({"frequency": "{ linspace = [0.5, 4.0, 0] }"}),
     ["grid.frequency.linspace", "at least 1"]),
    ("linspace-non-integer-count", sweep_toml({"frequency": "{ linspace = [0.5, 4.0, 5.5] }"}),
     ["grid.frequency.linspace", "integer"]),
    ("negative-inertia", sweep_toml({"inertia": "-11.5e-3"}), ["grid.inertia", "positive"]),
    ("zero-frequency", sweep_toml({"frequency": "[0.0, 1.0]"}), ["grid.frequency", "positive"]),
    ("negative-loss", sweep_toml({"loss": "[0.0, -0.1]"}), ["grid.loss", "non-negative"]),
    ("nan-scalar", sweep_toml({"stiffness": "nan"}), ["grid.stiffness", "finite"]),
    ("nan-in-list", sweep_toml({"loss": "[0.0, nan]"}), ["grid.loss[1]", "finite"]),
    ("infinite", sweep_toml({"inertia": "inf"}), ["grid.inertia", "finite"]),
    ("unknown-solver-key", sweep_toml(solver=["tolerance = 1e-9"]),
     ["solver.tolerance", "unknown key"]),
    ("solver-steps-too-few", sweep_toml(solver=["steps = 2"]), ["solver.steps", ">= 4"]),
    ("solver-negative-rtol", sweep_toml(solver=["rtol = -1e-9"]), ["solver.rtol", "positive"]),
    ("solver-negative-refinements", sweep_toml(solver=["refinements = -1"]),
     ["solver.refinements", "non-negative integer"]),
    ("solver-zero-max-substeps", sweep_toml(solver=["max_substeps = 0"]),
     ["solver.max_substeps", "positive integer"]),
    ("zero-chunk-size", sweep_toml(output=["chunk_size = 0"]),
     ["output.chunk_size", "positive integer"]),
    ("float-chunk-size", sweep_toml(output=["chunk_size = 16.5"]),
     ["output.chunk_size", "positive integer"]),
    ("unknown-output-key", sweep_toml(output=['format = "zarr"']), ["output.format", "unknown"]),
    ("too-many-points", sweep_toml({"motor_amplitude": "{ linspace = [10, 80, 100000] }",
                                    "frequency": "{ linspace = [0.5, 4, 100000] }"}),
     ["grid.frequency", "limit"]),
    ("invalid-toml", sweep_toml().replace("[grid]", "[grid"), ["{file}", "invalid TOML"]),
    ("missing-file", None, ["{file}", "no such sweep file"]),
    pytest.param(
        "huge-linspace-count",
        sweep_toml({"frequency": "{ linspace = [0.5, 4.0, 1000000000000000] }"}),
        ["grid.frequency.linspace"],
        id="huge-linspace-count"),
    pytest.param(
        "not-utf8", sweep_toml().encode().replace(b'"series"', b'"s\xe9ries"'),
        ["{file}"],
        id="not-utf8"),
]


@pytest.mark.parametrize("case, text, fragments", MALFORMED,
                         ids=[c[0] if isinstance(c, tuple) else c.id for c in MALFORMED])
def test_malformed_sweep_file(tmp_path, capsys, case, text, fragments):
    """Exit 2, one line on stderr naming the key (the same message `load_sweep` raises), and
    nothing written: neither OUT nor OUT.partial exists."""
    path = tmp_path / f"{case}.toml"
    if isinstance(text, bytes):
        path.write_bytes(text)
    elif text is not None:
        path.write_text(text)
    out = tmp_path / "out.zarr"
    before = sorted(tmp_path.iterdir())
    code, stdout, err = cli(["sweep", path, "--out", out], capsys)
    fragments = [f.replace("{file}", path.name) for f in fragments]
    assert_one_line_error(code, stdout, err, *fragments)
    with pytest.raises(SweepError) as raised:
        load_sweep(path)
    assert err.strip() == f"springwing: error: {raised.value}"
    assert sorted(tmp_path.iterdir()) == before
    assert not out.exists() and not _store.work_path(out).exists()


def test_malformed_messages_are_distinct():
    """Each malformed file gets its own message, not one generic complaint."""
    texts = [c[1] for c in MALFORMED if isinstance(c, tuple) and isinstance(c[1], str)
             and c[0] != "invalid-toml"]
    messages = set()
    for text in texts:
        with pytest.raises(SweepError) as raised:
            parse_sweep(tomllib.loads(text))
        messages.add(str(raised.value))
    assert len(messages) == len(texts)


@pytest.mark.parametrize("out_name, options, fragments", [
    ("out.h5", [], ["--out", ".zarr"]),
    ("missing/out.zarr", [], ["--out", "does not exist"]),
    ("out.zarr", ["--resume", "--overwrite"], ["--resume", "--overwrite"]),
    ("out.zarr", ["--workers", "0"], ["--workers"]),
    ("out.zarr", ["--workers", "two"], ["--workers"]),
], ids=["bad-suffix", "missing-folder", "resume-and-overwrite", "zero-workers",
        "non-integer-workers"])
def test_bad_sweep_options(tmp_path, capsys, sweep_file, out_name, options, fragments):
    code, stdout, err = cli(["sweep", sweep_file, "--out", tmp_path / out_name, *options], capsys)
    assert_one_line_error(code, stdout, err, *fragments)
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------ existing output, overwrite


def test_existing_output_refused_then_overwritten(tmp_path, capsys, sweep_file, reference):
    out = tmp_path / "out.zarr"
    out.mkdir()
    (out / "keep.txt").write_text("earlier results")
    code, stdout, err = cli(["sweep", sweep_file, "--out", out], capsys)
    assert_one_line_error(code, stdout, err, "--out", "exists", "--overwrite")
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]
    assert (out / "keep.txt").read_text() == "earlier results"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.zarr"]

    code, _, err = cli(["sweep", sweep_file, "--out", out, "--overwrite", "--no-progress"], capsys)
    assert code == 0, err
    assert not (out / "keep.txt").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.zarr"]
    assert_same_results(open_results(out), reference)


def test_unfinished_work_store_refused_without_resume(tmp_path, capsys, sweep_file):
    out = tmp_path / "out.nc"
    partial = _store.work_path(out)
    partial.mkdir()
    (partial / "marker").write_text("x")
    code, stdout, err = cli(["sweep", sweep_file, "--out", out], capsys)
    assert_one_line_error(code, stdout, err, "--out", "unfinished", "--resume")
    assert sorted(p.name for p in partial.iterdir()) == ["marker"]
    assert not out.exists()


# ------------------------------------------------------------------------------------ resume


def test_resume_after_interrupt_equals_clean_run(tmp_path, monkeypatch, spec, reference,
                                                 spy_solve_chunk):
    out = tmp_path / "out.zarr"
    restore = interrupt_on_write(monkeypatch, call=3)
    with pytest.raises(SweepInterrupted):
        run_sweep(spec, out, progress=False)
    restore()
    assert not out.exists()
    partial = _store.work_path(out)
    assert done_markers(out) == {0, 1}
    # One data file per sweep chunk, so a chunk's write never touches another's data.
    assert {"0", "1"} <= set(os.listdir(partial / "chunks"))
    # Chunk 3 may have been dispatched already (the next chunk computes while one is written).
    assert spy_solve_chunk[:3] == [0, 16, 32]

    spy_solve_chunk.clear()
    ds = run_sweep(spec, out, resume=True, progress=False)
    assert spy_solve_chunk == [32, 48]  # only the unfinished chunks
    assert not partial.exists()
    assert_same_results(ds, reference)

    # Resuming a finished sweep recomputes nothing and returns the same results.
    spy_solve_chunk.clear()
    again = run_sweep(spec, out, resume=True, progress=False)
    assert spy_solve_chunk == []
    assert_same_results(again, reference)


def test_cli_interrupt_then_resume(tmp_path, monkeypatch, capsys, sweep_file, reference,
                                   spy_solve_chunk):
    out = tmp_path / "out.nc"
    restore = interrupt_on_write(monkeypatch, call=2)
    code, stdout, err = cli(["sweep", sweep_file, "--out", out, "--no-progress"], capsys)
    restore()
    assert code == 128 + signal.SIGINT, err
    assert err.strip().splitlines()[-1] == (
        "interrupted: 1 of 4 chunks done; run again with --resume"), err
    assert "Traceback" not in err
    assert not out.exists() and done_markers(out) == {0}

    # Without --resume the unfinished store is not touched.
    code, stdout, err = cli(["sweep", sweep_file, "--out", out], capsys)
    assert_one_line_error(code, stdout, err, "--resume")
    assert done_markers(out) == {0}

    spy_solve_chunk.clear()
    code, _, err = cli(["sweep", sweep_file, "--out", out, "--resume", "--no-progress"], capsys)
    assert code == 0, err
    assert spy_solve_chunk == [16, 32, 48]
    assert_same_results(open_results(out), reference)


def test_resume_of_a_different_sweep_refused(tmp_path, monkeypatch, capsys, spec):
    out = tmp_path / "out.zarr"
    restore = interrupt_on_write(monkeypatch, call=2)
    with pytest.raises(SweepInterrupted):
        run_sweep(spec, out, progress=False)
    restore()
    other = tmp_path / "other.toml"
    other.write_text(sweep_toml({"loss": "[0.0, 0.2]"}))
    code, stdout, err = cli(["sweep", other, "--out", out, "--resume"], capsys)
    # Found once the run starts, so after the "springwing sweep: N points" line: the error is
    # the last line, the only error line.
    assert code == 2 and stdout == "" and "Traceback" not in err
    errors = [line for line in err.splitlines() if line.startswith("springwing: error: ")]
    assert errors == [err.strip().splitlines()[-1]]
    assert "--resume" in errors[0] and "different sweep" in errors[0]
    assert done_markers(out) == {0} and not out.exists()


# ------------------------------------------------------------------------------------ kill -9


def _springwing_command():
    script = Path(sys.executable).parent / "springwing"
    if script.exists():
        return [str(script)]
    return [sys.executable, "-m", "springwing_jax.cli"]


def test_kill_9_then_resume(tmp_path, spy_solve_chunk):
    """SIGKILL a real `springwing sweep` once it has finished a chunk; `--resume` recomputes only
    the chunks without a marker and the result equals a clean run bit for bit."""
    path = tmp_path / "kill.toml"
    # 2 x 2 x 15 x 16 = 960 points, 60 chunks of 16. The last dimension is one chunk long so
    # that the Zarr output can be written at all (see test_zarr_output_of_unaligned_grid).
    path.write_text(sweep_toml({"motor_amplitude": "{ linspace = [10.0, 80.0, 15] }",
                                "frequency": "{ linspace = [0.5, 4.0, 16] }"}))
    spec = load_sweep(path)
    total = -(-spec.size // CHUNK)
    out = tmp_path / "kill.zarr"
    done = _store.work_path(out) / "done"
    log = tmp_path / "stderr.txt"
    with open(log, "w") as stderr:
        proc = subprocess.Popen([*_springwing_command(), "sweep", str(path), "--out", str(out),
                                 "--no-progress"], stdout=subprocess.DEVNULL, stderr=stderr,
                                env=os.environ.copy())
    try:
        deadline = time.monotonic() + 300
        while not (done.is_dir() and any(p.name.isdigit() for p in done.iterdir())):
            assert proc.poll() is None, f"sweep exited early:\n{log.read_text()}"
            assert time.monotonic() < deadline, "no chunk finished within 300 s"
            time.sleep(0.005)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.kill()
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    # The kernel released the lock with the process: no stale lock is left.
    assert (_store.work_path(out) / "lock").exists()
    assert _store.lock_holder(_store.work_path(out)) is None
    markers = done_markers(out)
    assert 1 <= len(markers) < total, f"{len(markers)} of {total} chunks marked at the kill"
    assert not out.exists()

    ds = run_sweep(spec, out, resume=True, progress=False)
    assert len(spy_solve_chunk) == total - len(markers)
    assert sorted(spy_solve_chunk) == [i * CHUNK for i in range(total) if i not in markers]
    assert not _store.work_path(out).exists()
    assert_same_results(ds, run_sweep(spec, progress=False))


# --------------------------------------------------------------------------------------- dask


@pytest.fixture
def worker_compile_cache(monkeypatch, _compile_cache_in_tmp):
    """Worker processes read the XLA cache through jax's environment variables (speed only)."""
    monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", str(_compile_cache_in_tmp))
    monkeypatch.setenv("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")


@pytest.mark.slow  # starts a local dask cluster
def test_dask_local_cluster_two_workers_equals_in_process(tmp_path, spec, reference,
                                                          worker_compile_cache):
    """`workers=2`: chunks solved in two LocalCluster worker processes, written by the client,
    give the same Dataset as the in-process run."""
    out = tmp_path / "dask.zarr"
    ds = run_sweep(spec, out, workers=2, progress=False)
    assert not _store.work_path(out).exists()
    assert_same_results(ds, reference)


@pytest.mark.slow  # starts a local dask cluster
def test_dask_shared_scheduler_two_sweeps():
    """Two sweeps on one scheduler (two users of one SLURM cluster): each gets its own values.

    The other user's one-chunk sweep holds its finished chunk 0 on the scheduler, not yet
    gathered (computed here in-process and handed over under the key its client would use, so
    no worker has to compile anything)."""
    from distributed import Client, LocalCluster

    def one_chunk(loss):
        return parse_sweep(tomllib.loads(sweep_toml({
            "drag": "1.07e-3", "loss": loss, "motor_amplitude": "[20.0, 80.0]",
            "frequency": "[0.5, 1.5, 2.5, 4.0]"})))

    mine, theirs = one_chunk("[0.0, 0.1]"), one_chunk("[0.2, 0.3]")
    assert mine.size == theirs.size == CHUNK
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as other:
        held = other.submit(dict, key="springwing-chunk-0", pure=False,
                            **_chunks.solve_chunk(theirs, 0))
        held.result()
        ds = run_sweep(mine, scheduler=cluster.scheduler_address, progress=False)
    assert_same_results(ds, run_sweep(mine, progress=False))


@pytest.mark.slow
def test_nondimensional_sweep_writes_zarr(tmp_path):
    """A non-dimensional grid sweeps N and K_hat as coordinates; the equal-by-construction
    outputs are not written again as data variables, and the stored values equal solve_point."""
    from springwing_jax.sweep import parse_sweep, run_sweep

    spec = parse_sweep({
        "model": "series", "form": "nondimensional",
        "grid": {"weis_fogh": [1.0, 3.0], "reduced_stiffness": [0.8, 1.2, 2.0], "loss": 0.1},
        "output": {"chunk_size": 4},
    })
    ds = run_sweep(spec, tmp_path / "nd.zarr")
    assert "weis_fogh" not in ds.data_vars and "reduced_stiffness" not in ds.data_vars
    assert ds.efficiency.dims == ("weis_fogh", "reduced_stiffness")
    assert bool(ds.converged.all())
    r = sw.solve_point_jit(sw.NondimensionalSeries(jnp.array(3.0), jnp.array(1.2),
                                                   jnp.array(0.1)))
    got = ds.efficiency.sel(weis_fogh=3.0, reduced_stiffness=1.2).values
    np.testing.assert_allclose(got, float(r.efficiency), rtol=1e-12)
    np.testing.assert_allclose(ds.forcing_amplitude.sel(weis_fogh=3.0, reduced_stiffness=1.2),
                               float(r.forcing_amplitude), rtol=1e-12)


def test_zarr_output_where_no_point_converges(tmp_path):
    """Undamped points at resonance have no steady state: every value is the arrays' fill value
    (NaN, False, 0), for which Zarr writes no chunk file; the output is still complete."""
    spec = parse_sweep(tomllib.loads(sweep_toml({"drag": "[0.0]", "loss": "[0.0]",
                                                 "motor_amplitude": "[20.0, 50.0]",
                                                 "frequency": f"[{F_RESONANT!r}]"})))
    ds = run_sweep(spec, tmp_path / "none.zarr", progress=False)
    assert not bool(ds.converged.any()) and bool(ds.efficiency.isnull().all())
    assert_same_results(ds, run_sweep(spec, progress=False))


def test_solver_refinements_zero_is_the_floor_alone():
    """`[solver] refinements = 0` (the floor resolution, no re-solve) is a valid sweep setting,
    handed to `SolverConfig` as it is."""
    from springwing_jax.sweep import parse_sweep

    spec = parse_sweep(dict(model="series", form="nondimensional",
                            grid=dict(weis_fogh=[3.0], reduced_stiffness=1.0, loss=0.1),
                            solver=dict(refinements=0)))
    assert spec.solver == {"refinements": 0}
    assert sw.SolverConfig(**spec.solver).refinements == 0
