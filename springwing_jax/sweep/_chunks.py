"""Sweep chunks: the flat points of one chunk, the compiled `jit(vmap(...))` that solves them,
and the names, units and dtypes of what a sweep stores.

The grid is flattened in C order and cut into chunks of `chunk_size` points. Every chunk has the
same shape (the last one is padded by repeating the grid's final point), so one compilation
serves every chunk of every sweep with the same system, solver settings and chunk size, and
memory is bounded by the chunk size whatever the grid size.

`dispatch` starts a chunk's computation and returns at once (JAX dispatches asynchronously);
`collect` waits for it and returns numpy arrays. The runner dispatches the next chunk before it
collects the current one, so the solver never waits for the storage.
"""

import functools

import jax
import numpy as np

from .._observable import as_array
from .._parameters import make_model
from .._point import solve_point
from .._steady import SolverConfig
from ._analyses import analysis_solver, variables


def output_variables(spec):
    """`name -> Observable` of the data variables a sweep of `spec` writes, in order (the result
    type's observables: units follow the form, the gain is absent for parallel systems)."""
    # A result that is also a coordinate (N and K_hat of a non-dimensional grid: equal to the
    # inputs by construction) is not written twice.
    coords = set(spec.axes) | set(spec.scalars)
    return {n: o for n, o in variables(spec.analysis, spec.model, spec.form).items()
            if n not in coords}


@functools.cache
def chunk_solver(model, form, solver_items):
    """`jit(vmap(solve_point))` for one system and solver configuration (cached per process)."""
    config = SolverConfig(**dict(solver_items))

    @jax.jit
    def run(values):
        system = make_model(model, form, values)
        return jax.vmap(lambda m: solve_point(m, config))(system)

    return run


def _solver(spec):
    solver_items = tuple(sorted(spec.solver.items()))
    if spec.analysis == "steady_state":
        return chunk_solver(spec.model, spec.form, solver_items)
    return analysis_solver(spec.analysis, spec.model, spec.form, solver_items)


def chunk_starts(spec):
    """`(index, start)` of every chunk of the flat grid, in order."""
    return [(i, i * spec.chunk_size) for i in range(-(-spec.size // spec.chunk_size))]


def chunk_values(spec, start, chunk_size):
    """Parameter values (user units) of flat points `start ... start + chunk_size - 1`, padded.

    **Returns:** `(values, valid)`: a dict of arrays of length `chunk_size`, and the number of
    points that belong to the grid.
    """
    n = spec.size
    idx = np.minimum(np.arange(start, start + chunk_size), n - 1)
    multi = np.unravel_index(idx, spec.shape) if spec.shape else ()
    values = {k: v[i] for (k, v), i in zip(spec.axes.items(), multi)}
    for k, v in spec.scalars.items():
        values[k] = np.full(chunk_size, v)
    return values, min(chunk_size, n - start)


def dispatch(spec, start):
    """Start solving the chunk at `start`; returns a handle for `collect` without waiting."""
    values, valid = chunk_values(spec, start, spec.chunk_size)
    return _solver(spec)(values), valid


def collect(spec, handle):
    """Wait for a dispatched chunk: numpy arrays of its valid (unpadded) points, per variable."""
    result, valid = handle
    names = output_variables(spec)
    fetched = jax.device_get({n: as_array(getattr(result, n)) for n in names})
    return {n: np.ascontiguousarray(np.asarray(fetched[n])[:valid], dtype=o.dtype)
            for n, o in names.items()}


def solve_chunk(spec, start):
    """Solve the chunk at `start` in this process (what a dask worker runs)."""
    return collect(spec, dispatch(spec, start))
