"""Floquet multipliers of the periodic orbit against an independent estimate: the monodromy
matrix fitted to the decay of small perturbations of a scipy DOP853 integration of the
non-dimensional series equation (paper, non-dimensional form; docs/model.md), written here
without package code."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import FLOOR, solve_batch
from scipy.integrate import solve_ivp

import springwing_jax as sw
from springwing_jax import dynamics as dy

POINTS = [(1.2, 1.5, 0.1), (9.0, 1.02, 0.1)]  # (N, K_hat, gamma): low and high N


def _models():
    return sw.NondimensionalSeries(*(jnp.asarray(c, float) for c in zip(*POINTS)))


@functools.cache
def _solved():
    return solve_batch(_models())  # the session's shared compiled batch solve


@functools.cache
def _multipliers():
    """Both multipliers of every point, `(points, 2)`, from one compiled
    `vmap(floquet_multipliers)`."""
    return np.stack(jax.jit(jax.vmap(dy.floquet_multipliers))(_models()), axis=-1)


def _rhs(n, k, g, a):
    def rhs(t, y):
        q, v = y
        force = k * (a * np.sin(t) - q) + g * k * (a * np.cos(t) - v)
        return [v, force - abs(v) * v / n]

    return rhs


def _period_map(rhs, y0, periods):
    sol = solve_ivp(rhs, (0.0, 2 * np.pi * periods), y0, method="DOP853", rtol=1e-13,
                    atol=1e-14, t_eval=2 * np.pi * np.arange(periods + 1))
    return sol.y.T


@functools.cache
def _orbit(i):
    """The scipy equation of point `i` (at the engine's forcing amplitude, which fixes the wing
    amplitude to 1) and its state on the orbit, settled for 200 periods from rest."""
    n, k, g = POINTS[i]
    rhs = _rhs(n, k, g, float(_solved().forcing_amplitude[i]))
    return rhs, _period_map(rhs, [0.0, 0.0], 200)[-1]


def _fitted_monodromy(rhs, y_star):
    """Follow central-difference perturbations of 1e-4 of the orbit's state `y_star` along
    each state axis for up to 12 periods and fit `d_{k+1} = M d_k` by least squares over
    every period whose perturbation is still above 1e-9."""
    before, after = [], []
    for axis in range(2):
        e = np.zeros(2)
        e[axis] = 1e-4
        plus = _period_map(rhs, y_star + e, 12)
        minus = _period_map(rhs, y_star - e, 12)
        d = 0.5 * (plus - minus)
        keep = np.linalg.norm(d[:-1], axis=1) > 1e-9
        before.append(d[:-1][keep])
        after.append(d[1:][keep])
    x, y = np.concatenate(before), np.concatenate(after)
    m_t, *_ = np.linalg.lstsq(x, y, rcond=None)
    return m_t.T


@pytest.mark.parametrize("i", range(len(POINTS)))
def test_floquet_modulus_against_perturbation_decay(i):
    r = jax.tree.map(lambda x: x[i], _solved())
    assert bool(r.converged)
    m = _fitted_monodromy(*_orbit(i))
    expected = np.max(np.abs(np.linalg.eigvals(m)))
    assert 0 < expected < 1
    assert abs(float(r.floquet_modulus) - expected) < 1e-4
    np.testing.assert_allclose(float(r.settling_periods), np.log(100) / -np.log(expected),
                               rtol=1e-3)


@pytest.mark.parametrize("i", range(len(POINTS)))
def test_monodromy_determinant_is_liouvilles(i):
    """`det M = exp(-integral (gamma K + 2 |q'| / N) dtau)` over a period of the scipy orbit:
    the product of the multipliers, checked against the engine's."""
    n, k, g = POINTS[i]
    rhs, y_star = _orbit(i)
    sol = solve_ivp(rhs, (0.0, 2 * np.pi), y_star, method="DOP853", rtol=1e-13, atol=1e-14,
                    dense_output=True)
    tau = np.linspace(0, 2 * np.pi, 20001)
    from scipy.integrate import simpson

    integral = simpson(g * k + 2 * np.abs(sol.sol(tau)[1]) / n, x=tau)
    m1, m2 = (complex(x) for x in _multipliers()[i])
    np.testing.assert_allclose(abs(m1 * m2), np.exp(-integral), rtol=1e-6)


def test_an_orbit_that_is_not_attracting_is_flagged(monkeypatch):
    """A multiplier of modulus >= 1 (forced here: the damped models always give attracting
    orbits) makes the point `Status.unstable`, not converged, with NaN observables: an orbit
    that does not attract is never reported as a steady state. A NaN modulus counts as one."""
    from springwing_jax import _point

    model = sw.NondimensionalSeries(jnp.asarray(3.0), jnp.asarray(1.2), jnp.asarray(0.1))

    @jax.jit
    def solve(m, forced):  # the forced modulus is an input: one compilation serves both
        with monkeypatch.context() as patch:
            patch.setattr(_point, "floquet_modulus", lambda jac: jnp.full(
                jac.shape[:-2], forced, dtype=jac.dtype))
            return sw.solve_point(m, FLOOR)

    for forced in (1.0, np.nan):
        r = solve(model, jnp.asarray(forced))
        assert bool(r.status == sw.Status.unstable), forced
        assert not bool(r.converged)
        assert np.isnan(float(r.efficiency)) and np.isnan(float(r.gain))
