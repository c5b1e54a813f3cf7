"""The shooting solve's quasi-Newton pieces (`springwing_jax._steady`) against numpy and
`jax.jacfwd`: the elementwise small-matrix inverse and products, the forward-difference start
Jacobian, and Broyden's iteration on a system with a known root, batched as the engine runs
them (under `jax.vmap`)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import springwing_jax  # noqa: F401  (float64)
from springwing_jax._steady import (
    SolverConfig,
    _broyden,
    _dot,
    _matvec,
    _small_inverse,
    _start_jacobian,
)


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_small_inverse_matches_lapack(n):
    rng = np.random.default_rng(n)
    m = rng.normal(size=(200, n, n)) + 2 * np.eye(n)
    got = np.asarray(jax.vmap(_small_inverse)(jnp.asarray(m)))
    want = np.linalg.inv(m)
    scale = np.max(np.abs(want), axis=(1, 2), keepdims=True)
    assert np.max(np.abs(got - want) / scale) < 1e-12


@pytest.mark.parametrize("n", [1, 2, 3])
def test_small_inverse_of_a_singular_matrix_is_not_finite(n):
    assert not np.all(np.isfinite(np.asarray(_small_inverse(jnp.zeros((n, n))))))


def test_products_match_numpy():
    rng = np.random.default_rng(0)
    m, v, w = rng.normal(size=(50, 3, 3)), rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    np.testing.assert_allclose(np.asarray(jax.vmap(_matvec)(m, v)),
                               np.einsum("bij,bj->bi", m, v), rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(np.asarray(jax.vmap(_dot)(v, w)), np.sum(v * w, -1),
                               rtol=1e-13, atol=1e-14)


def _system(c):
    """A smooth 3-unknown system with the root `(c, c^2, 1 / c)`."""
    def fn(x):
        return jnp.stack([x[0] ** 3 - c**3 + 0.1 * (x[1] - c**2),
                          x[1] - x[0] ** 2 + 0.2 * jnp.sin(x[2] - 1 / c),
                          x[0] * x[2] - 1.0])
    return fn


def test_start_jacobian_matches_forward_mode():
    x0 = jnp.array([[1.1, 1.3, 0.8], [2.2, 3.9, 0.6]])
    c = jnp.array([1.0, 2.0])
    jac, r0 = jax.vmap(lambda x, c: _start_jacobian(_system(c), x))(x0, c)
    want = jax.vmap(lambda x, c: jax.jacfwd(_system(c))(x))(x0, c)
    np.testing.assert_allclose(np.asarray(jac), np.asarray(want), rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(np.asarray(r0), np.asarray(jax.vmap(
        lambda x, c: _system(c)(x))(x0, c)), rtol=1e-14)


def test_broyden_finds_the_root_of_each_batch_member():
    c = jnp.array([1.0, 1.5, 2.0])
    x0 = jnp.stack([1.1 * c, 0.9 * c**2, 1.05 / c], -1)
    x, (res, iterations, ok) = jax.vmap(
        lambda x, c: _broyden(_system(c), x, SolverConfig()))(x0, c)
    want = np.stack([c, c**2, 1 / c], -1)
    np.testing.assert_allclose(np.asarray(x), want, rtol=1e-12)
    assert np.all(np.asarray(ok)) and np.all(np.asarray(res) < 1e-12)
    assert np.all(np.asarray(iterations) < 20)
