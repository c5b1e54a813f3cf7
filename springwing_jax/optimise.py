"""Optimal springs: resonant and most-efficient stiffness, minimum-gradient-of-efficiency curves.

All optima come from exact derivatives through the steady state (`_maximise.py`): a coarse scan
brackets the optimum, bisection on the sign of the forward-mode derivative pins it down.
Optimisation runs in `log K_hat` (or `log k`), where the objective is well scaled.
"""

import equinox as eqx
import jax
import jax.numpy as jnp

from ._maximise import search
from ._point import solve_point
from ._steady import SolverConfig
from .closed_forms import bennett_reduced_stiffness
from .models import NondimensionalSeries, SeriesSpringWing

OBJECTIVES = ("gain", "efficiency")


def _check_objective(objective):
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {', '.join(OBJECTIVES)}, got {objective!r}")


class StiffnessOptimum(eqx.Module):
    """An optimal spring. `reduced_stiffness` always; `stiffness` (N m/rad) for dimensional
    problems (NaN otherwise); the `gain` and `efficiency` there; `bennett_reduced_stiffness`
    `sqrt(1 + 4/N^2)` at the optimum's `weis_fogh`; `converged` False when the optimum lies at a
    bound of the search or a solve failed."""

    reduced_stiffness: jnp.ndarray
    stiffness: jnp.ndarray
    gain: jnp.ndarray
    efficiency: jnp.ndarray
    weis_fogh: jnp.ndarray
    bennett_reduced_stiffness: jnp.ndarray
    converged: jnp.ndarray


def _optimum(point_at, log_grid, objective, stiffness_of):
    def score(log_x):
        res = point_at(jnp.exp(log_x))
        return getattr(res, objective), res

    found = search(score, log_grid)
    res = found.aux
    ok = found.ok & res.converged
    nan = jnp.nan
    return StiffnessOptimum(
        reduced_stiffness=jnp.where(ok, res.reduced_stiffness, nan),
        stiffness=jnp.where(ok, stiffness_of(jnp.exp(found.x)), nan),
        gain=jnp.where(ok, res.gain, nan),
        efficiency=jnp.where(ok, res.efficiency, nan),
        weis_fogh=res.weis_fogh,
        bennett_reduced_stiffness=bennett_reduced_stiffness(res.weis_fogh),
        converged=ok,
    )


def optimal_reduced_stiffness(weis_fogh, loss, objective="gain", config=SolverConfig(), *,
                              bounds=(0.2, 5.0), scan_points=32):
    """The `K_hat` maximising gain or efficiency of the series system at fixed `(N, gamma)`.

    Compare with Bennett's `sqrt(1 + 4/N^2)`, which assumes sinusoidal wing motion.

    **Returns:** a `StiffnessOptimum` (`stiffness` NaN: non-dimensional).
    """
    _check_objective(objective)
    log_grid = jnp.linspace(jnp.log(bounds[0]), jnp.log(bounds[1]), scan_points)

    def at(k_hat):
        return solve_point(NondimensionalSeries(weis_fogh, k_hat, loss), config)

    return _optimum(at, log_grid, objective, lambda k: jnp.full_like(k, jnp.nan))


def optimal_stiffness(inertia, drag, loss, motor_amplitude, frequency, objective="efficiency",
                      config=SolverConfig(), *, bounds=(0.2, 5.0), scan_points=32):
    """The spring stiffness `k` (N m/rad) maximising efficiency or gain of a dimensional series
    wing driven at `motor_amplitude` (rad) and `frequency` (Hz).

    `bounds` are in reduced stiffness `K_hat = k / (I w^2)`; `jax.vmap` over many wings.

    **Returns:** a `StiffnessOptimum`.
    """
    _check_objective(objective)
    omega = 2 * jnp.pi * frequency
    unit = inertia * omega**2
    log_grid = jnp.linspace(jnp.log(bounds[0]), jnp.log(bounds[1]), scan_points)

    def at(k_hat):
        return solve_point(
            SeriesSpringWing(inertia, k_hat * unit, drag, loss, motor_amplitude, frequency), config
        )

    return _optimum(at, log_grid, objective, lambda k_hat: k_hat * unit)


class MinimumGradient(eqx.Module):
    """The `K_hat` at which `|grad eta|` over `(N, K_hat)` is smallest, at one `(N, gamma)`:
    `reduced_stiffness`, `gradient_norm` there, `efficiency` there, `converged`."""

    reduced_stiffness: jnp.ndarray
    gradient_norm: jnp.ndarray
    efficiency: jnp.ndarray
    converged: jnp.ndarray


def efficiency_gradient(weis_fogh, reduced_stiffness, loss, config=SolverConfig()):
    """`(d eta / d N, d eta / d K_hat)` of the series system, exactly (forward mode)."""

    def eta(x):
        return solve_point(NondimensionalSeries(x[0], x[1], loss), config).efficiency

    return jax.jacfwd(eta)(jnp.stack([weis_fogh, reduced_stiffness]))


def minimum_gradient_stiffness(weis_fogh, loss, config=SolverConfig(), *, bounds=(0.2, 5.0),
                               scan_points=32):
    """The minimum-gradient-of-efficiency stiffness at `(N, gamma)` (paper Fig. DynEff a,
    dashed lines): the `K_hat` minimising `|grad eta|^2` over the `(N, K_hat)` plane.

    The minimum is where `d/dK |grad eta|^2 = 2 grad eta . (H e_K) = 0`, `H` the Hessian of
    `eta`, computed exactly by forward-over-forward differentiation through the steady state
    (the gradient by `jax.jacfwd`, its `K` derivative by `jax.jvp` in `_maximise.search`);
    bisection on its sign inside the bracket of a coarse scan of `|grad eta|` (in `log K_hat`).
    """
    def negative_norm(log_k):
        k = jnp.exp(log_k)

        def eta(x):
            res = solve_point(NondimensionalSeries(x[0], x[1], loss), config)
            return res.efficiency, res

        grad, res = jax.jacfwd(eta, has_aux=True)(jnp.stack([weis_fogh, k]))
        return -jnp.sum(grad**2), (jnp.linalg.norm(grad), res)

    log_grid = jnp.linspace(jnp.log(bounds[0]), jnp.log(bounds[1]), scan_points)
    found = search(negative_norm, log_grid)
    norm, res = found.aux
    ok = found.ok & res.converged
    nan = jnp.nan
    return MinimumGradient(
        reduced_stiffness=jnp.where(ok, jnp.exp(found.x), nan),
        gradient_norm=jnp.where(ok, norm, nan),
        efficiency=jnp.where(ok, res.efficiency, nan),
        converged=ok,
    )


@eqx.filter_jit
def solve_optimal_reduced_stiffness(weis_fogh, loss, objective="gain", config=SolverConfig(),
                                    bounds=(0.2, 5.0)):
    """`optimal_reduced_stiffness` under `equinox.filter_jit` (what the CLI calls)."""
    return optimal_reduced_stiffness(weis_fogh, loss, objective, config, bounds=bounds)


@eqx.filter_jit
def solve_optimal_stiffness(inertia, drag, loss, motor_amplitude, frequency,
                            objective="efficiency", config=SolverConfig(), bounds=(0.2, 5.0)):
    """`optimal_stiffness` under `equinox.filter_jit` (what the CLI calls)."""
    return optimal_stiffness(inertia, drag, loss, motor_amplitude, frequency, objective, config,
                             bounds=bounds)
