"""The shooting residual's exact Jacobians (`springwing_jax._residual.residual_jacobians`),
which the implicit-function derivative of every solve uses, against forward mode through the
integration (`jax.jacfwd` / `jax.jvp` of `residual`) and central differences, for all four
model types, batched as the engine runs them; and the derivative rule's use of symbolic zeros."""

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import slow_except

import springwing_jax as sw
from springwing_jax._residual import FIELDS, residual, residual_jacobians
from springwing_jax._steady import SolverConfig, _shoot, solve_canonical

CONFIG = SolverConfig()

MODELS = {
    "nondimensional series": lambda: sw.NondimensionalSeries(
        jnp.array([3.0, 0.4, 12.0]), jnp.array([1.1, 0.6, 2.5]), jnp.array([0.1, 0.0, 0.3])),
    "nondimensional parallel": lambda: sw.NondimensionalParallel(
        jnp.array([0.5, 2.0, 8.0]), jnp.array([0.7, 1.0, 3.0]), jnp.array([0.0, 0.2, 0.05])),
    "series": lambda: sw.SeriesSpringWing(
        inertia=jnp.array([1.0, 2e-9, 3.0]), stiffness=jnp.array([2.0, 4e-5, 1.0]),
        drag=jnp.array([0.3, 1e-9, 0.05]), loss=jnp.array([0.05, 0.0, 0.2]),
        motor_amplitude=jnp.array([1.0, 0.7, 0.3]), frequency=jnp.array([0.2, 25.0, 0.1])),
    "parallel": lambda: sw.ParallelSpringWing(
        inertia=jnp.array([1.0, 2e-9, 3.0]), stiffness=jnp.array([2.0, 4e-5, 1.0]),
        drag=jnp.array([0.3, 1e-9, 0.05]), loss=jnp.array([0.05, 0.0, 0.2]),
        torque_amplitude=jnp.array([1.0, 3e-5, 0.3]), frequency=jnp.array([0.2, 25.0, 0.1])),
}


@jax.jit
def _roots(model):
    osc = jax.vmap(lambda m: m.canonical())(model)
    x = jax.vmap(lambda o: _shoot(o, CONFIG, model.solve_drive)[0])(osc)
    return osc, x


def _with(osc, field, value):
    return eqx.tree_at(lambda o: getattr(o, field), osc, value)


# Each test's batched computation is one jitted program, as the engine runs it (an eager vmap
# compiles every primitive and every scan apart, which cost this file several times the time).
@functools.partial(jax.jit, static_argnums=(2, 3))
def _jacobians(osc, x, solve_drive, fields=FIELDS):
    return jax.vmap(lambda o, z: residual_jacobians(o, z, CONFIG.steps, solve_drive, fields))(
        osc, x)


@functools.partial(jax.jit, static_argnums=(2, 3))
def _forward_mode(osc, x, solve_drive, fields):
    """Forward mode through the integration: `jax.jacfwd` of `residual` by the unknowns and by
    the oscillator's `fields` (one one-hot tangent per field: the derivative along each)."""

    def one(o, z):
        by_x = jax.jacfwd(lambda y: residual(o, y, CONFIG.steps, solve_drive))(z)

        def of(v):
            changed = eqx.tree_at(lambda q: [getattr(q, f) for f in fields], o, list(v))
            return residual(changed, z, CONFIG.steps, solve_drive)

        by_fields = jax.jacfwd(of)(jnp.stack([getattr(o, f) for f in fields]))
        return by_x, {f: by_fields[:, i] for i, f in enumerate(fields)}

    return jax.vmap(one)(osc, x)


# The default tier keeps the two kinds furthest apart (non-dimensional series, whose drive
# amplitude is solved for, and dimensional parallel, whose is not); the other two are slow
# (each compiles its own Jacobians and forward-mode reference; `.ci/run` runs all four).
@pytest.mark.parametrize("name", slow_except(MODELS, ("nondimensional series", "parallel")))
def test_jacobians_match_forward_mode_through_the_integration(name):
    model = MODELS[name]()
    solve_drive = model.solve_drive
    osc, x = _roots(model)
    jac, columns = _jacobians(osc, x, solve_drive)
    expected_fields = tuple(f for f in FIELDS if not (solve_drive and f == "drive"))
    want, want_columns = _forward_mode(osc, x, solve_drive, expected_fields)
    scale = np.max(np.abs(np.asarray(want)))
    np.testing.assert_allclose(np.asarray(jac), np.asarray(want), rtol=0, atol=1e-13 * scale)
    assert sorted(columns) == sorted(expected_fields)
    for field, column in columns.items():
        want = np.asarray(want_columns[field])
        np.testing.assert_allclose(np.asarray(column), want, rtol=0,
                                   atol=1e-13 * max(np.max(np.abs(want)), 1.0), err_msg=field)


def test_jacobians_match_central_differences():
    """Independent of any automatic differentiation: differences of the residual itself."""
    model = MODELS["nondimensional series"]()
    steps = CONFIG.steps
    osc, x = _roots(model)
    jac, columns = _jacobians(osc, x, True)
    h = 1e-6
    fn = jax.jit(jax.vmap(lambda o, z: residual(o, z, steps, True)))
    for k in range(3):
        e = jnp.zeros((1, 3)).at[0, k].set(h)
        fd = (fn(osc, x + e) - fn(osc, x - e)) / (2 * h)
        np.testing.assert_allclose(np.asarray(jac[:, :, k]), np.asarray(fd), atol=2e-8)
    fd = (fn(_with(osc, "stiffness", osc.stiffness + h), x)
          - fn(_with(osc, "stiffness", osc.stiffness - h), x)) / (2 * h)
    np.testing.assert_allclose(np.asarray(columns["stiffness"]), np.asarray(fd), atol=2e-8)


def test_only_the_fields_asked_for_are_integrated():
    model = MODELS["series"]()
    osc, x = _roots(model)
    jac, columns = _jacobians(osc, x, False, ("stiffness",))
    assert list(columns) == ["stiffness"] and jac.shape == (3, 2, 2)


def test_the_derivative_rule_skips_zero_tangents_and_agrees_with_all_of_them():
    """`jax.grad` by one field (the others' tangents symbolically zero) and the same
    derivative from `jax.jacfwd` by all four fields (every tangent live) agree."""
    model = MODELS["nondimensional series"]()
    osc = jax.vmap(lambda m: m.canonical())(model)

    def solve(o):
        return solve_canonical(o, CONFIG, solve_drive=True)

    def phase_by_stiffness(o):
        return jax.grad(lambda k: solve(_with(o, "stiffness", k)).phase_start)(o.stiffness)

    def phase_by_all(o):
        leaves = jnp.stack([getattr(o, f) for f in FIELDS])

        def of(v):
            return solve(eqx.tree_at(lambda q: [getattr(q, f) for f in FIELDS], o,
                                          list(v))).phase_start

        return jax.jacfwd(of)(leaves)[0]

    one = np.asarray(jax.jit(jax.vmap(phase_by_stiffness))(osc))
    every = np.asarray(jax.jit(jax.vmap(phase_by_all))(osc))
    np.testing.assert_allclose(one, every, rtol=1e-12, atol=1e-14)
