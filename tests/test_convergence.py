"""Order study of the fixed-step integration: the errors in gain, phase and efficiency fall at
the rate of an eighth-order method (gain, phase) and at least sixth order (efficiency, limited by
the quintic Hermite interpolant of the rectified work), which is what makes 16 steps per half
period enough; and the default reaches 1e-7 against a 128-step solution across the ranges of
the core issue."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import springwing_jax as sw

# The order study compiles the engine at three step counts.
pytestmark = pytest.mark.slow

RNG = np.random.default_rng(7)
N_POINTS = 64
POINTS = sw.NondimensionalSeries(
    jnp.asarray(np.exp(RNG.uniform(np.log(0.3), np.log(30.0), N_POINTS))),
    jnp.asarray(RNG.uniform(0.2, 5.0, N_POINTS)),
    jnp.asarray(RNG.uniform(0.0, 0.5, N_POINTS)),
)


def _solve(steps):
    # Exactly `steps` (no per-point refinement): the study is of the fixed-step method.
    config = sw.SolverConfig(steps=steps, max_substeps=1)
    return jax.jit(jax.vmap(lambda m: sw.solve_point(m, config)))(POINTS)


@pytest.fixture(scope="module")
def solutions():
    return {steps: _solve(steps) for steps in (8, 16, 128)}


def _err(a, b, name):
    x, y = np.asarray(getattr(a, name)), np.asarray(getattr(b, name))
    if name == "phase":
        return np.max(np.abs(np.angle(np.exp(1j * (x - y)))))
    return np.max(np.abs(x / y - 1))


def test_all_converged(solutions):
    for sol in solutions.values():
        assert bool(jnp.all(sol.converged))


@pytest.mark.parametrize("name, min_order", [("gain", 7.0), ("phase", 7.0), ("efficiency", 5.0)])
def test_observed_order(solutions, name, min_order):
    ref = solutions[128]
    e8, e16 = _err(solutions[8], ref, name), _err(solutions[16], ref, name)
    order = np.log2(e8 / e16)
    assert order > min_order, (name, e8, e16, order)


@pytest.mark.parametrize("name", ["gain", "phase", "efficiency"])
def test_default_accuracy(solutions, name):
    # The default (16 steps) against a solution with 8x the steps: 1e-7 relative.
    assert _err(solutions[16], solutions[128], name) < 1e-7
