"""Sweep chunks: the flat points of one chunk, the compiled `jit(vmap(...))` that solves them,
and the names, units and dtypes of what a sweep stores.

The grid is flattened in C order and cut into chunks of `chunk_size` points. Every chunk has the
same shape (the last one is padded by repeating the grid's final point), so one compilation
serves every chunk of every sweep with the same system, solver settings and chunk size, and
memory is bounded by the chunk size whatever the grid size.

`dispatch` starts a chunk's computation and returns at once (JAX dispatches asynchronously);
`collect` waits for it and returns numpy arrays. The runner solves a few chunks at once on
solver threads and stores them on a writer thread, so the solver never waits for the storage.
"""

import functools
import hashlib
import os
from pathlib import Path

import jax
import numpy as np

from .. import __version__
from .._exported import _source_hash
from .._integrate import compiler_options
from .._observable import as_array
from .._parameters import FLOW, make_model
from .._point import solve_gathered
from .._steady import SolverConfig
from ._analyses import analysis_parameters, analysis_solver, solved_parameter, variables


def output_variables(spec):
    """`name -> Observable` of the data variables a sweep of `spec` writes, in order (the result
    type's observables: units follow the form, the gain is absent for parallel systems)."""
    # A result that is also a coordinate (N and K_hat of a non-dimensional grid: equal to the
    # inputs by construction) is not written twice.
    coords = set(spec.axes) | set(spec.scalars)
    return {n: o for n, o in variables(spec.analysis, spec.model, spec.form).items()
            if n not in coords}


# Points of a chunk refined together (`solve_gathered`): a chunk's pathological point costs
# its group of this many, not the chunk.
REFINE_GROUP = 8


@functools.cache
def chunk_solver(model, form, solver_items):
    """`vmap(solve_point)` for one system and solver configuration, jitted (cached per
    process), with the refinement run on the gathered points that need it (`solve_gathered`):
    bitwise the same results."""
    config = SolverConfig(**dict(solver_items))

    @jax.jit
    def run(values):
        system = make_model(model, form, values)
        return solve_gathered(system, config, group=REFINE_GROUP)

    return run


def _solver(spec, exported=True):
    # The optional parameters the grid gives (a friction): inputs of the exported function.
    optional = tuple(n for n in analysis_parameters(spec.analysis, spec.model, spec.form)[1]
                     if n in spec.axes or n in spec.scalars)
    key = (spec.analysis, spec.model, spec.form, tuple(sorted(spec.solver.items())),
           spec.chunk_size, optional)
    return compiled_chunk(*key) if exported else traced_chunk(*key)


@functools.cache
def _chunk_function(analysis, model, form, solver_items):
    """`jit` of the chunk function `values -> {variable: array}` (no compile options: it is
    exported, and nested in the top-level jits below)."""
    if analysis == "steady_state":
        fn = chunk_solver(model, form, solver_items)
    else:
        fn = analysis_solver(analysis, model, form, solver_items)
    names = tuple(variables(analysis, model, form))

    @jax.jit
    def run(values):
        result = fn(values)
        return {n: as_array(getattr(result, n)) for n in names}

    return run


@functools.cache
def traced_chunk(analysis, model, form, solver_items, chunk_size, optional=()):
    """The chunk function traced in this process, compiled with the engine's XLA:CPU options
    (`_integrate.compiler_options`: 512-bit vectors, bitwise the same results; compile options
    are only accepted on a top-level `jax.jit`)."""
    return jax.jit(_chunk_function(analysis, model, form, solver_items),
                   compiler_options=compiler_options())


@functools.cache
def compiled_chunk(analysis, model, form, solver_items, chunk_size, optional=()):
    """The chunk function `values -> {variable: array}` for one kind of sweep and chunk size.

    Tracing the solver costs seconds at every start of a process, so when a persistent
    compilation cache is set (the CLI always sets one) the traced function is also stored there
    (`jax.export`), keyed by the sweep kind, the chunk size and a hash of the package's sources
    and versions, and a later process only deserialises it. Any problem with the stored file
    falls back to tracing.
    """
    run = _chunk_function(analysis, model, form, solver_items)
    names = tuple(variables(analysis, model, form))
    cache = jax.config.jax_compilation_cache_dir
    if not cache:
        return traced_chunk(analysis, model, form, solver_items, chunk_size)
    parts = (analysis, model, form, solver_items, chunk_size, names, __version__,
             _source_hash(), jax.__version__) + ((optional,) if optional else ())
    key = hashlib.sha256(repr(parts).encode())
    path = Path(cache) / f"sweep-chunk-{key.hexdigest()[:24]}.jaxexport"
    try:
        exported = jax.export.deserialize(path.read_bytes())
    except Exception:  # noqa: BLE001 - missing, stale or corrupt: trace again
        inputs = analysis_parameters(analysis, model, form)[0] + optional + (
            tuple(FLOW) if analysis == "flow_response" else ())
        shapes = {n: jax.ShapeDtypeStruct((chunk_size,), np.float64)
                  for n in inputs if n != solved_parameter(analysis, form)}
        try:
            exported = jax.export.export(run)(shapes)
            tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
            tmp.write_bytes(exported.serialize())
            tmp.replace(path)
        except Exception:  # noqa: BLE001 - an unwritable cache must not stop the sweep
            return traced_chunk(analysis, model, form, solver_items, chunk_size, optional)
    return jax.jit(exported.call, compiler_options=compiler_options())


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


def prepare(spec):
    """Lower this process's chunk function for `spec` and return the step left before the first
    dispatch: its compilation (or its load from the persistent cache), as a function of no
    arguments that `dispatch` then finds done.

    Lowering holds Python's global lock; the load from the cache mostly does not, so the runner
    starts its writer thread (imports, the final store's layout) between the two.
    """
    values, _ = chunk_values(spec, 0, spec.chunk_size)
    return _solver(spec).lower(values).compile


def dispatch(spec, start):
    """Start solving the chunk at `start`; returns a handle for `collect` without waiting."""
    values, valid = chunk_values(spec, start, spec.chunk_size)
    return _solver(spec)(values), valid


def collect(spec, handle):
    """Wait for a dispatched chunk: numpy arrays of its valid (unpadded) points, per variable."""
    result, valid = handle
    names = output_variables(spec)
    fetched = jax.device_get({n: result[n] for n in names})
    return {n: np.ascontiguousarray(np.asarray(fetched[n])[:valid], dtype=o.dtype)
            for n, o in names.items()}


def solve_chunk(spec, start):
    """Solve the chunk at `start` in this process (what a dask worker runs).

    Workers trace the function themselves (once per worker process) rather than load the
    exported one: a worker lives for many chunks, and a dask worker computing the exported
    program was measured to differ from the client's in the last bits of some values."""
    values, valid = chunk_values(spec, start, spec.chunk_size)
    return collect(spec, (_solver(spec, exported=False)(values), valid))
