"""Optimal springs and minimum-gradient curves: true optima, exact second derivatives."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import springwing_jax as sw
from springwing_jax import (
    efficiency_gradient,
    minimum_gradient_stiffness,
    optimal_stiffness,
    optimal_stiffness_jit,
)

N = jnp.array([1.0, 3.0, 10.0])
LOSS = jnp.array([0.1, 0.1, 0.2])


def _dense_scan(n, loss, k_star, objective, half_width=0.05, count=201):
    ks = k_star * jnp.linspace(1 - half_width, 1 + half_width, count)
    res = jax.jit(jax.vmap(lambda k: sw.solve_point(sw.NondimensionalSeries(n, k, loss))))(ks)
    return np.asarray(getattr(res, objective))


@pytest.mark.parametrize("objective", ["gain", "efficiency"])
def test_optimal_reduced_stiffness_is_a_true_maximum(objective):
    opt = jax.jit(jax.vmap(lambda n, g: optimal_stiffness(sw.NondimensionalSeries(n, 1.0, g),
                                                          objective)))(N, LOSS)
    assert bool(jnp.all(opt.converged))
    for i in range(len(N)):
        best = float(getattr(opt, objective)[i])
        scan = _dense_scan(N[i], LOSS[i], float(opt.reduced_stiffness[i]), objective)
        assert np.nanmax(scan) <= best * (1 + 1e-12), (objective, i)
    # Bennett's closed form assumes sinusoidal motion: the exact optimum differs from it
    # (stated, not asserted equal).
    diff = np.asarray(opt.reduced_stiffness - opt.bennett_reduced_stiffness)
    assert np.all(np.isfinite(diff))


def test_gain_optimum_matches_describing_function_at_low_drag():
    # K* = 1 + c^2 + ... with c = gamma + 8/(3 pi N): the harmonic-balance optimum of the gain,
    # exact as N -> infinity. At N = 30, gamma = 0 the non-sinusoidal correction is tiny.
    opt = optimal_stiffness_jit(sw.NondimensionalSeries(30.0, 1.0, 0.0), "gain")
    c = 8 / (3 * np.pi * 30.0)
    assert float(opt.reduced_stiffness) == pytest.approx(1 + c**2, rel=2e-4)


def test_dimensional_optimal_stiffness_is_a_true_maximum():
    inertia, drag, loss, amp, freq = 11.5e-3, 1.07e-3, 0.1, np.deg2rad(30.0), 1.0
    opt = optimal_stiffness_jit(sw.SeriesSpringWing(inertia, 1.0, drag, loss, amp, freq))
    assert bool(opt.converged)
    k_star = float(opt.stiffness)
    ks = k_star * jnp.linspace(0.95, 1.05, 201)
    res = jax.jit(jax.vmap(lambda k: sw.solve_point(
        sw.SeriesSpringWing(inertia, k, drag, loss, amp, freq))))(ks)
    assert float(jnp.nanmax(res.efficiency)) <= float(opt.efficiency) * (1 + 1e-12)
    assert float(opt.reduced_stiffness) == pytest.approx(
        k_star / (inertia * (2 * np.pi * freq) ** 2), rel=1e-12)


@jax.jit
def _gradient_and_hvp(n, k, g):
    """`grad eta` over (N, K_hat) and its K_hat derivative `H e_K`, in one compiled function."""
    return jax.jvp(lambda kk: efficiency_gradient(sw.NondimensionalSeries(n, kk, g)), (k,),
                   (jnp.ones_like(k),))


def test_hessian_vector_product_against_finite_differences():
    n, k, g = jnp.array(3.0), jnp.array(1.2), jnp.array(0.1)
    _, hvp = _gradient_and_hvp(n, k, g)
    h = 1e-4
    fd = (_gradient_and_hvp(n, k + h, g)[0] - _gradient_and_hvp(n, k - h, g)[0]) / (2 * h)
    np.testing.assert_allclose(np.asarray(hvp), np.asarray(fd), rtol=1e-5, atol=1e-8)


def test_minimum_gradient_is_a_true_minimum():
    n, g = jnp.array(3.0), jnp.array(0.2)
    res = jax.jit(minimum_gradient_stiffness)(sw.NondimensionalSeries(n, 1.0, g))
    assert bool(res.converged)
    k_star = float(res.reduced_stiffness)
    norms = [float(jnp.linalg.norm(_gradient_and_hvp(n, jnp.array(k), g)[0]))
             for k in k_star * np.linspace(0.9, 1.1, 41)]
    assert min(norms) >= float(res.gradient_norm) * (1 - 1e-9)
    # The reported norm is the norm of the exact gradient at the reported stiffness.
    direct = float(jnp.linalg.norm(_gradient_and_hvp(n, jnp.array(k_star), g)[0]))
    assert direct == pytest.approx(float(res.gradient_norm), rel=1e-9)


def test_bad_objective():
    with pytest.raises(ValueError, match="objective"):
        optimal_stiffness(sw.NondimensionalSeries(3.0, 1.0, 0.1), "speed")
