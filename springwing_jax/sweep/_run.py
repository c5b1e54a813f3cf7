"""Chunked sweep execution: flatten the grid, pad to a fixed chunk, `jit(vmap(point))` per chunk.

Every chunk has the same shape (the last one is padded by repeating its final point), so the
compiled function is reused across chunks and across sweeps of the same chunk size. Memory is
bounded by the chunk size: only one chunk of parameters and results exists at a time.
"""

import functools
import json

import jax
import numpy as np
import xarray as xr

from .._parameters import UNITS, make_model
from .._point import solve_point
from .._steady import SolverConfig
from ._analyses import analysis_solver, variables
from ._progress import Progress
from ._store import WorkStore, check_output, fingerprint, remove, work_path

VARIABLES = {
    "wing_amplitude": ("rad", "first-harmonic wing amplitude th0"),
    "phase": ("rad", "phase of th ~ th0 sin(w t + psi) relative to the drive"),
    "gain": ("1", "kinematic gain G_K = th0 / ph0"),
    "efficiency": ("1", "dynamic efficiency W_aero / W_motor+ (rectified power)"),
    "weis_fogh": ("1", "Weis-Fogh number N = I / (Gamma th0)"),
    "reduced_stiffness": ("1", "reduced stiffness K_hat = k / (I w^2)"),
    "forcing_amplitude": ("1", "non-dimensional forcing: ph0/th0 (series), T0/(I th0 w^2)"),
    "work_aero": ("J", "aerodynamic work per period"),
    "work_structural": ("J", "structural (hysteretic) work per period"),
    "work_motor_net": ("J", "net motor work per period"),
    "work_motor_positive": ("J", "rectified positive motor work per period"),
    "energy_residual": ("1", "(W_motor_net - W_aero - W_struct) / W_motor_net"),
    "converged": ("1", "steady-state solve converged"),
    "residual": ("1", "periodicity residual of the shooting solve (canonical units)"),
    "newton_steps": ("1", "quasi-Newton (Broyden) iterations of the shooting solve"),
}


def _variables(spec):
    if spec.analysis == "steady_state":
        return {n: v[:2] for n, v in VARIABLES.items()}
    return {n: v[:2] for n, v in variables(spec.analysis).items()}


def output_variables(spec):
    """Names and dtypes of the data variables a sweep writes."""
    # A result that is also a coordinate (N and K_hat of a non-dimensional grid: equal to the
    # inputs by construction) is not written twice.
    coords = set(spec.axes) | set(spec.scalars)
    if spec.analysis != "steady_state":
        return {n: v[2] for n, v in variables(spec.analysis).items() if n not in coords}
    names = [n for n in VARIABLES
             if not (n == "gain" and spec.model == "parallel") and n not in coords]
    dtypes = {n: np.float64 for n in names}
    dtypes["converged"] = np.bool_
    dtypes["newton_steps"] = np.int32
    return dtypes


@functools.cache
def chunk_solver(model, form, solver_items):
    """`jit(vmap(solve_point))` for one system and solver configuration (cached per process)."""
    config = SolverConfig(**dict(solver_items))

    @jax.jit
    def run(values):
        system = make_model(model, form, values)
        return jax.vmap(lambda m: solve_point(m, config))(system)

    return run


def chunk_values(spec, start, chunk_size):
    """Parameter values (user units) of flat points `start ... start + chunk_size - 1`, padded."""
    n = spec.size
    idx = np.minimum(np.arange(start, start + chunk_size), n - 1)
    multi = np.unravel_index(idx, spec.shape) if spec.shape else ()
    values = {k: v[i] for (k, v), i in zip(spec.axes.items(), multi)}
    for k, v in spec.scalars.items():
        values[k] = np.full(chunk_size, v)
    return values, min(chunk_size, n - start)


def solve_chunk(spec, start):
    """Solve one chunk in this process; returns numpy arrays of the valid (unpadded) points."""
    values, valid = chunk_values(spec, start, spec.chunk_size)
    solver_items = tuple(sorted(spec.solver.items()))
    if spec.analysis == "steady_state":
        fn = chunk_solver(spec.model, spec.form, solver_items)
    else:
        fn = analysis_solver(spec.analysis, spec.model, spec.form, solver_items)
    result = jax.device_get(fn(values))
    out = {}
    for name, dtype in output_variables(spec).items():
        out[name] = np.asarray(getattr(result, name))[:valid].astype(dtype)
    return out


def _attrs(spec, version):
    from .. import __version__

    config = SolverConfig(**spec.solver)
    solver = {f: getattr(config, f) for f in ("steps", "rtol", "atol", "max_newton",
                                              "residual_tol")}
    return {
        "title": f"springwing-jax {spec.analysis} sweep: {spec.form} {spec.model} system",
        "analysis": spec.analysis,
        "model": spec.model,
        "form": spec.form,
        "sweep": json.dumps(spec.to_dict()),
        "sweep_file": spec.source,
        "springwing_jax_version": version or __version__,
        "solver": json.dumps(solver),
        "integrator": "Dormand-Prince 8 (diffrax.Dopri8 tableau), fixed steps per half period",
        "dimensions": "one per swept parameter (list or range); numbers are scalar coordinates",
    }


def _dataset(spec, arrays):
    """Labelled Dataset from flat arrays (numpy or dask) of length `spec.size`."""
    dims = tuple(spec.axes)
    coords = {k: (k, v, {"units": UNITS[k]}) for k, v in spec.axes.items()}
    for k, v in spec.scalars.items():
        coords[k] = ((), v, {"units": UNITS[k]})
    data = {}
    meta = _variables(spec)
    for name, arr in arrays.items():
        units, long_name = meta[name]
        if name.startswith("work_") and spec.form == "nondimensional":
            units = "I w^2 th0^2"
        if arr.shape != spec.shape:
            arr = arr.reshape(spec.shape)
        data[name] = (dims, arr, {"units": units, "long_name": long_name})
    return xr.Dataset(data, coords=coords)


def _chunks(spec):
    return [(i, i * spec.chunk_size) for i in range(-(-spec.size // spec.chunk_size))]


def _run_chunks(spec, todo, on_result, *, progress, scheduler=None, workers=None):
    if scheduler is None and workers is None:
        for index, start in todo:
            on_result(index, start, solve_chunk(spec, start))
            progress.update(min(spec.chunk_size, spec.size - start))
        return
    from ._distributed import run_distributed

    run_distributed(spec, todo, on_result, progress=progress, scheduler=scheduler,
                    workers=workers)


def run_sweep(spec, out=None, *, resume=False, overwrite=False, progress=None,
              scheduler=None, workers=None):
    """Run a validated sweep; return the labelled `xarray.Dataset`.

    **Arguments:**

    - `spec`: a `SweepSpec` (from `load_sweep` / `parse_sweep`).
    - `out`: optional output path ending in `.zarr` or `.nc`; results are streamed to it chunk
      by chunk and the Dataset returned is opened from it. Without `out` everything stays in
      memory.
    - `resume`: finish an interrupted sweep at `out`, recomputing only unfinished chunks.
    - `overwrite`: replace an existing output.
    - `progress`: `True`/`False` to force the progress line; default: only on a terminal.
    - `scheduler`, `workers`: farm chunks to a dask.distributed cluster at that address, or to
      a local cluster of `workers` processes.
    """
    from .. import __version__

    todo = _chunks(spec)
    bar = Progress(spec.size, enabled=progress)
    variables = output_variables(spec)
    if out is None:
        parts = {}
        _run_chunks(spec, todo, lambda i, s, r: parts.__setitem__(i, r), progress=bar,
                    scheduler=scheduler, workers=workers)
        bar.close()
        arrays = {n: np.concatenate([parts[i][n] for i, _ in todo]) for n in variables}
        ds = _dataset(spec, arrays)
        ds.attrs.update(_attrs(spec, __version__))
        return ds

    from pathlib import Path

    out = Path(out)
    check_output(out, resume=resume, overwrite=overwrite)
    partial = work_path(out)
    if overwrite:
        remove(out)
        remove(partial)
    if resume and out.exists() and not partial.exists():
        return _open(out)  # already complete
    fp = fingerprint(spec.to_dict(), __version__)
    store = WorkStore.open(partial, fingerprint=fp) if resume and partial.exists() else None
    n_padded = len(todo) * spec.chunk_size
    if store is None:
        store = WorkStore.create(partial, fingerprint=fp, n_padded=n_padded,
                                 chunk_size=spec.chunk_size, variables=variables)
    done = store.done_chunks()
    remaining = [(i, s) for i, s in todo if i not in done]
    bar.skip(sum(min(spec.chunk_size, spec.size - s) for i, s in todo if i in done))
    try:
        _run_chunks(spec, remaining, store.write_chunk, progress=bar, scheduler=scheduler,
                    workers=workers)
    finally:
        bar.close()
    _finalize(spec, store, out, __version__)
    remove(partial)
    return _open(out)


def _finalize(spec, store, out, version):
    import dask.array as da

    arrays = {}
    chunks = _uniform_chunks(spec.shape)
    for name, dtype in output_variables(spec).items():
        # Native byte order: netCDF4 rejects the explicit little-endian dtype zarr reports.
        flat = da.from_zarr(store.array(name))[: spec.size].astype(np.dtype(dtype))
        # Zarr needs uniform chunks; reshaping the flat chunks onto the grid does not give them.
        arrays[name] = flat.reshape(spec.shape).rechunk(chunks) if spec.shape else flat
    ds = _dataset(spec, arrays)
    ds.attrs.update(_attrs(spec, version))
    tmp = out.with_name(out.name + ".tmp")
    remove(tmp)
    if out.suffix == ".zarr":
        ds.to_zarr(str(tmp), mode="w", consolidated=False)
    else:
        import warnings

        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="endian-ness")
            ds.to_netcdf(str(tmp))
    remove(out)
    tmp.rename(out)


def _uniform_chunks(shape, limit=2**20):
    """Chunk shape for the final store: trailing dimensions whole, at most `limit` elements."""
    chunks = []
    room = limit
    for n in reversed(shape):
        take = max(1, min(n, room))
        chunks.append(take)
        room = max(1, room // n) if take == n else 1
    return tuple(reversed(chunks))


def _open(out):
    from pathlib import Path

    out = Path(out)
    if out.suffix == ".zarr":
        return xr.open_zarr(str(out), consolidated=False)
    return xr.open_dataset(str(out))


def open_results(path):
    """Open a sweep's results (Zarr or netCDF) as an `xarray.Dataset`."""
    return _open(path)

