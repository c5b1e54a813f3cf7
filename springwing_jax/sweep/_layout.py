"""The final Dataset's labels and its Zarr layout, written with zarr alone.

A sweep's final Zarr store is written while the sweep runs: first its layout (the group's
attributes, the coordinates, empty data arrays), then each block of the data as its chunks are
stored. The layout is the store `xarray.Dataset.to_zarr` writes for the same Dataset (zarr
format 3; `tests/test_store_layout.py` compares the two, file by file), but written here with
zarr directly: xarray and dask then stay out of a sweep's start-up, where their imports cost
about a second of the 2 cores the first chunks are solved on. `open_results` (xarray) reads the
store back as the labelled Dataset.

The conventions xarray follows, and this module with it:

- one array per coordinate and per data variable, each with `dimension_names`;
- floating-point arrays have the fill value NaN, also stated as the `_FillValue` attribute
  (base64 of its bytes); integer and boolean arrays have zarr's default fill value and no
  such attribute;
- each data variable names the scalar coordinates in its `coordinates` attribute (sorted,
  space-separated): that is how xarray restores them as coordinates;
- zarr's default chunks and codecs for the coordinates; for the data the block shape `chunks`
  and `data_compressors()`.
"""

import base64
import json

import numpy as np

from .. import __version__
from .._parameters import UNITS
from .._steady import SolverConfig
from ._analyses import integrator
from ._chunks import output_variables


def attributes(spec):
    """The final Dataset's global attributes: what was swept, how, and with which version."""
    solver = SolverConfig(**spec.solver).to_dict()
    return {
        "title": f"springwing-jax {spec.analysis} sweep: {spec.form} {spec.model} system",
        "analysis": spec.analysis,
        "model": spec.model,
        "form": spec.form,
        "sweep": json.dumps(spec.to_dict()),
        "sweep_file": spec.source,
        "springwing_jax_version": __version__,
        "solver": json.dumps(solver),
        "integrator": integrator(spec.analysis),
        "dimensions": "one per swept parameter (list or range); numbers are scalar coordinates",
    }


def _fill(dtype):
    """`(fill_value, extra attributes)` of an array of `dtype`, as xarray writes them."""
    dtype = np.dtype(dtype)
    if dtype.kind == "f":
        nan = np.array(np.nan, dtype=dtype.newbyteorder("<"))
        return np.nan, {"_FillValue": base64.standard_b64encode(nan.tobytes()).decode()}
    return None, {}


def data_compressors():
    """The data arrays' compressor: Blosc (a core zarr codec) with lz4 at level 5 and byte
    shuffling, zarr format 2's default compressor, instead of zarr format 3's default (zstd).
    Shuffling groups the bytes of equal significance across values, so the exponents of
    floating-point results compress: on W3's grids the files are about 10% smaller than with
    zstd level 1 (compression ratio 1.37-1.38 against 1.22-1.24), and encoding is 2.5-2.7x,
    decoding 4.0-4.6x as fast, time the writer would otherwise take from the solver's two
    cores (`python -m benchmarks.studies.codecs`). Blosc runs single-threaded here: numcodecs starts
    its own threads only when called from the main thread, and the writer thread is not."""
    from zarr.codecs import BloscCodec

    return (BloscCodec(cname="lz4", clevel=5, shuffle="shuffle"),)


def _create(group, name, shape, dtype, dims, attrs, **options):
    """An array of the layout: xarray's fill value and `_FillValue`; `options` are zarr's
    (`chunks`, `compressors`), its defaults otherwise."""
    fill, extra = _fill(dtype)
    return group.create_array(name, shape=shape, dtype=dtype, fill_value=fill,
                              dimension_names=dims or None, attributes={**attrs, **extra},
                              **options)


def _coordinate(group, name, values, dims):
    """A coordinate array holding `values` (float64), in zarr's default chunks."""
    values = np.asarray(values, dtype=np.float64)
    _create(group, name, values.shape, values.dtype, dims, {"units": UNITS[name]})[...] = values


def write_layout(path, spec, variables, chunks):
    """Write the final store's layout at `path` (a new folder): global attributes, coordinate
    values, and the data `variables` (`{name: dtype}`) as empty arrays of block shape `chunks`.

    Returns the zarr group, open for writing the blocks.
    """
    import zarr

    group = zarr.open_group(str(path), mode="w-", zarr_format=3, attributes=attributes(spec))
    for name, values in spec.axes.items():
        _coordinate(group, name, values, (name,))
    for name, value in spec.scalars.items():
        _coordinate(group, name, value, ())
    meta = output_variables(spec)
    scalars = " ".join(sorted(spec.scalars))
    for name, dtype in variables.items():
        attrs = {"units": meta[name].unit, "long_name": meta[name].description}
        if scalars:
            attrs["coordinates"] = scalars
        _create(group, name, spec.shape, np.dtype(dtype), tuple(spec.axes), attrs,
                chunks=chunks, compressors=data_compressors())
    return group
