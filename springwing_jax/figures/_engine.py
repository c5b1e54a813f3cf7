"""The engine calls behind the figures: batched steady states, time series and sweep analyses.

Every batch goes through ONE compiled `jit(vmap(...))` per model kind, on chunks of one fixed
size (padded by repeating the last point), so a run compiles each function once however many
figures use it. Analyses (resonance tables, minimum-gradient curves) are sweeps built in code
and run by `springwing_jax.sweep.run_sweep`.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np

import springwing_jax as sw

from ..sweep import parse_sweep, run_sweep

CHUNK = {True: 256, False: 4096}
"""Points per compiled batch: quick runs use a small one (less padding), full runs a big one."""

TIMESERIES_STEPS = 64
"""Runge-Kutta steps per half period of the time series (129 samples per period): the
interpolated angle at an arbitrary instant is then accurate to about 1e-9."""


@functools.cache
def _point_solver(cls):
    return jax.jit(jax.vmap(lambda m: sw.solve_point(m)))


@functools.cache
def _timeseries_solver(cls):
    config = sw.SolverConfig(steps=TIMESERIES_STEPS)
    return jax.jit(jax.vmap(lambda m: sw.point_timeseries(m, config)))


def _batched(fn, cls, arrays, chunk):
    """`fn(cls(**arrays))` over flat arrays in padded chunks of `chunk`; numpy leaves back."""
    names = list(arrays)
    flat = [np.ravel(np.asarray(arrays[n], dtype=float)) for n in names]
    size = flat[0].size
    parts = []
    for start in range(0, size, chunk):
        idx = np.minimum(np.arange(start, start + chunk), size - 1)
        model = cls(**{n: jnp.asarray(v[idx]) for n, v in zip(names, flat)})
        out = jax.device_get(fn(model))
        valid = min(chunk, size - start)
        parts.append(jax.tree.map(lambda x: np.asarray(x)[:valid], out))
    return jax.tree.map(lambda *xs: np.concatenate(xs), *parts)


def solve_points(ctx, cls, **arrays):
    """Steady states of the points `cls(**arrays)` (arrays broadcast together, any shape).

    **Returns:** the `PointResult` with numpy leaves of the broadcast shape.
    """
    bcast = np.broadcast_arrays(*[np.asarray(v, dtype=float) for v in arrays.values()])
    shape = bcast[0].shape
    res = _batched(_point_solver(cls), cls, dict(zip(arrays, bcast)), CHUNK[ctx.quick])
    return jax.tree.map(lambda x: x.reshape(shape), res)


def timeseries(ctx, cls, **arrays):
    """Steady periods (`point_timeseries`, `TIMESERIES_STEPS` steps per half period) of the
    points `cls(**arrays)` (1-D arrays). **Returns:** a dict of `(points, samples)` arrays."""
    chunk = 64
    return _batched(_timeseries_solver(cls), cls, arrays, chunk)


def analysis_sweep(ctx, analysis, model, form, grid, chunk_size=64):
    """Run a sweep analysis (`resonance`, `minimum_gradient`, ...) built in code over `grid`.

    **Returns:** the labelled `xarray.Dataset` of `run_sweep` (its attrs hold the sweep).
    """
    spec = parse_sweep(dict(analysis=analysis, model=model, form=form, grid=grid,
                            output=dict(chunk_size=chunk_size)), source="springwing figures")
    return run_sweep(spec, progress=False)
