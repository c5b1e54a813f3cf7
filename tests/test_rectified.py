"""The rectified motor work's root search is converged at its default Newton count: with more
Newton steps per root the efficiency is the same to rounding, over random points of both models,
in wide non-dimensional boxes and in random dimensional units."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import FLOOR, batched, random_dimensional, slow_except

import springwing_jax as sw
from springwing_jax import _rectified

N_POINTS = 20000


def _wide(cls, seed):
    rng = np.random.default_rng(seed)
    return cls(jnp.asarray(10 ** rng.uniform(-1, 2, N_POINTS)),
               jnp.asarray(10 ** rng.uniform(-1.3, 1, N_POINTS)),
               jnp.asarray(rng.uniform(0, 0.8, N_POINTS)))


MODELS = {
    "non-dimensional series": lambda: _wide(sw.NondimensionalSeries, 1),
    "non-dimensional parallel": lambda: _wide(sw.NondimensionalParallel, 2),
    "dimensional series": lambda: batched(
        sw.SeriesSpringWing, **random_dimensional(np.random.default_rng(3), N_POINTS, True)),
    "dimensional parallel": lambda: batched(
        sw.ParallelSpringWing, **random_dimensional(np.random.default_rng(4), N_POINTS, False)),
}


def _efficiency(model):
    # A new function per call: the Newton count is read when the solve is traced.
    return jax.jit(jax.vmap(lambda m: sw.solve_point(m, FLOOR)))(model)


# The sweeps' kind in the default tier, the other kinds in the slow one (each compiles two solves
# of its own; `.ci/run` runs all four).
@pytest.mark.parametrize("name", slow_except(MODELS, ("non-dimensional series",)))
def test_more_newton_steps_change_nothing(name, monkeypatch):
    model = MODELS[name]()
    default = _efficiency(model)
    monkeypatch.setattr(_rectified, "_ROOT_NEWTON", _rectified._ROOT_NEWTON + 4)
    more = _efficiency(model)
    ok = np.asarray(default.converged) & np.asarray(more.converged)
    assert ok.mean() > 0.99
    for field in ("efficiency", "work_motor_positive"):
        a, b = np.asarray(getattr(default, field))[ok], np.asarray(getattr(more, field))[ok]
        assert np.max(np.abs(a / b - 1)) < 1e-14, field
