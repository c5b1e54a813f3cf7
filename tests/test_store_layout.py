"""The final Zarr store's layout, written with zarr alone, is the one xarray writes.

A sweep writes its final store's layout (`springwing_jax.sweep._layout.write_layout`) without
xarray or dask, to keep them out of its start-up. The reference here is xarray itself: the same
Dataset, as lazy dask arrays, written by `Dataset.to_zarr(compute=False)` with the same block
encoding (how the package wrote the layout before). Both stores must hold the same files, the
same metadata (every `zarr.json`, compared as JSON) and the same coordinate bytes, and open as
identical Datasets. The grids: three made here (two axes and a scalar, one long axis, no axis)
and every sweep file in `sweeps/`.
"""

import json
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from helpers import file_tree

from springwing_jax.sweep import parse_sweep
from springwing_jax.sweep._chunks import output_variables
from springwing_jax.sweep._layout import data_compressors, write_layout
from springwing_jax.sweep._store import dataset, final_chunks

GRIDS = {
    # two swept axes and a scalar coordinate
    "2-d": """model = "series"\nform = "nondimensional"\n[grid]
weis_fogh = { geomspace = [0.5, 10, 3] }\nreduced_stiffness = { linspace = [0.3, 3, 2] }
loss = 0.1\n""",
    # one long axis (zarr chooses the coordinate's chunks) and four scalars, data blocks split
    "long axis": """model = "series"\nform = "dimensional"\n[grid]
inertia = 1e-2\nstiffness = { linspace = [0.1, 0.6, 300000] }\ndrag = 1e-3\nloss = 0.1
motor_amplitude = 30\nfrequency = 2\n""",
    # nothing swept: every array a scalar
    "no axis": """model = "parallel"\nform = "nondimensional"\n[grid]
weis_fogh = 2\nreduced_stiffness = 1\nloss = 0.1\n""",
}
# and every sweep file the repository ships (other analyses: other variables and dtypes)
SWEEPS = Path(__file__).resolve().parent.parent / "sweeps"
# Every shipped sweep file but the hysteresis analysis's, which has no chunked store: its
# branches are written as one Dataset by xarray itself (`sweep/_hysteresis.py`).
GRIDS.update({path.name: path.read_text() for path in sorted(SWEEPS.glob("*.toml"))
              if 'analysis = "hysteresis"' not in path.read_text()})


def _spec(text):
    return parse_sweep(tomllib.loads(text), source=text)


def _xarray_layout(path, spec, variables, chunks):
    import dask.array as da

    empty = {n: da.empty(spec.shape, chunks=spec.shape, dtype=d) for n, d in variables.items()}
    encoding = {n: {"compressors": data_compressors(), **({"chunks": chunks} if spec.shape
                                                          else {})} for n in empty}
    dataset(spec, empty).to_zarr(str(path), mode="w", consolidated=False, compute=False,
                                 encoding=encoding)


def _files(root):
    return sorted(str(p.relative_to(root)) for p in root.rglob("*") if p.is_file())


@pytest.mark.parametrize("grid", list(GRIDS))
def test_layout_is_xarrays(tmp_path, grid):
    import xarray as xr

    spec = _spec(GRIDS[grid])
    variables = {n: np.dtype(o.dtype) for n, o in output_variables(spec).items()}
    chunks = final_chunks(spec.shape)
    ours, theirs = tmp_path / "ours.zarr", tmp_path / "xarray.zarr"
    write_layout(ours, spec, variables, chunks)
    _xarray_layout(theirs, spec, variables, chunks)

    assert _files(ours) == _files(theirs)
    for name in _files(theirs):
        a, b = (ours / name).read_bytes(), (theirs / name).read_bytes()
        if name.endswith("zarr.json"):
            assert json.loads(a) == json.loads(b), name
        else:
            assert a == b, name
    with xr.open_zarr(ours, consolidated=False) as a, \
            xr.open_zarr(theirs, consolidated=False) as b:
        xr.testing.assert_identical(a, b)
        if grid == "long axis":
            assert a.attrs["sweep_file"] == GRIDS[grid]
            np.testing.assert_array_equal(a["stiffness"].values, spec.axes["stiffness"])
            assert float(a["frequency"]) == 2.0
            assert a["gain"].encoding["chunks"] == chunks


def test_layout_refuses_an_existing_store(tmp_path):
    spec = _spec(GRIDS["2-d"])
    variables = {n: np.dtype(o.dtype) for n, o in output_variables(spec).items()}
    write_layout(tmp_path / "a.zarr", spec, variables, final_chunks(spec.shape))
    with pytest.raises(Exception, match="a.zarr|exists|contains"):
        write_layout(tmp_path / "a.zarr", spec, variables, final_chunks(spec.shape))


def test_layout_imports_neither_xarray_nor_dask(tmp_path):
    code = f"""
import sys, tomllib
import numpy as np
from springwing_jax.sweep import parse_sweep
from springwing_jax.sweep._chunks import output_variables
from springwing_jax.sweep._layout import write_layout
from springwing_jax.sweep._store import final_chunks
text = {GRIDS["2-d"]!r}
spec = parse_sweep(tomllib.loads(text), source=text)
variables = {{n: np.dtype(o.dtype) for n, o in output_variables(spec).items()}}
write_layout({str(tmp_path / "a.zarr")!r}, spec, variables, final_chunks(spec.shape))
print(sorted(m for m in ("xarray", "dask", "pandas") if m in sys.modules))
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"


# ------------------------------------------------------------------ blocks written as zarr does


def _twin_arrays(tmp_path, dtype, shape, chunks, compressors=None):
    """The same empty data array twice (as `write_layout` makes one), in two stores."""
    import zarr

    from springwing_jax.sweep._layout import _fill

    arrays = []
    for name in ("ours", "zarrs"):
        group = zarr.open_group(str(tmp_path / f"{name}.zarr"), mode="w", zarr_format=3)
        arrays.append(group.create_array(
            "v", shape=shape, chunks=chunks, dtype=dtype, fill_value=_fill(dtype)[0],
            compressors=compressors or data_compressors()))
    return arrays


def _blocks_of(values, chunks):
    steps = [range(0, n, c) for n, c in zip(values.shape, chunks)]
    for corner in np.ndindex(*[len(s) for s in steps]):
        start = tuple(steps[d][i] for d, i in enumerate(corner))
        yield start, tuple(slice(s, s + c) for s, c in zip(start, chunks))


@pytest.mark.parametrize("dtype", ["float64", "bool", "int32"])
@pytest.mark.parametrize("shape,chunks", [((7, 5, 4), (3, 5, 4)), ((7, 5, 4), (3, 2, 4)),
                                          ((6,), (6,)), ((), ())])
def test_block_files_are_zarrs(tmp_path, dtype, shape, chunks):
    """`BlockFiles.write` writes each block's file byte for byte as zarr's `array[sl] = values`
    does: edge blocks cut short by the array (padded to the block shape with the fill value),
    a block that is the fill value throughout (no file), NaNs, and a 0-d array; it returns the
    values a reader then gets, and zarr reads them back from its files."""
    from springwing_jax.sweep._blockfiles import block_files

    ours, zarrs = _twin_arrays(tmp_path, dtype, shape, chunks)
    rng = np.random.default_rng(0)
    values = np.asarray(rng.normal(size=shape) > 0 if dtype == "bool"
                        else rng.normal(size=shape) * 100, dtype=dtype)
    if dtype == "float64" and values.ndim:
        values.reshape(-1)[::7] = np.nan
    if len(shape) == 3:
        values[3:6] = np.nan if dtype == "float64" else 0  # the middle block: fill throughout
    files = block_files(tmp_path / "ours.zarr" / "v", dtype)
    assert files is not None
    for corner, sl in _blocks_of(values, chunks):
        stored = files.write(corner, values[sl])
        assert stored.tobytes() == values[sl].tobytes()
        zarrs[sl] = values[sl]
    assert file_tree(tmp_path / "ours.zarr") == file_tree(tmp_path / "zarrs.zarr")
    if chunks == (3, 5, 4):
        assert "v/c/1/0/0" not in _files(tmp_path / "ours.zarr")
    assert np.asarray(ours[...]).tobytes() == values.tobytes()


def test_block_files_know_one_layout_only(tmp_path):
    """An array with another codec chain (zstd) gets no `BlockFiles`: the final store then
    writes it through zarr."""
    from zarr.codecs import ZstdCodec

    from springwing_jax.sweep._blockfiles import block_files

    _twin_arrays(tmp_path, "float64", (4,), (2,), compressors=(ZstdCodec(level=1),))
    assert block_files(tmp_path / "ours.zarr" / "v", "float64") is None
    # metadata of a shape it does not expect: None, not an exception
    _twin_arrays(tmp_path, "float64", (4,), (2,))
    meta_path = tmp_path / "zarrs.zarr" / "v" / "zarr.json"
    meta = json.loads(meta_path.read_text())
    assert block_files(meta_path.parent, "float64") is not None
    for change in ({"data_type": {"name": "float64"}}, {"chunk_grid": {"name": "regular"}},
                   {"codecs": ["bytes", "blosc"]}):
        meta_path.write_text(json.dumps({**meta, **change}))
        assert block_files(meta_path.parent, "float64") is None, change


def test_block_files_keep_the_bits_of_other_nans(tmp_path):
    """A block of NaNs whose bits are not the fill value's (`-NaN`, as `0 / 0` gives on x86) is
    written, so a reader gets those bits back; zarr's default would skip it as empty."""
    from springwing_jax.sweep._blockfiles import block_files

    ours, _ = _twin_arrays(tmp_path, "float64", (4,), (2,))
    values = -np.full(4, np.nan)
    files = block_files(tmp_path / "ours.zarr" / "v", "float64")
    for corner, sl in _blocks_of(values, (2,)):
        assert files.write(corner, values[sl]).tobytes() == values[sl].tobytes()
    assert np.asarray(ours[...]).tobytes() == values.tobytes()
    assert "v/c/0" in _files(tmp_path / "ours.zarr")
