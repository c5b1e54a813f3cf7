"""Optimal springs: resonant and most-efficient stiffness, minimum-gradient-of-efficiency curves.

All optima come from exact derivatives through the steady state (`_maximise.py`): a coarse scan
brackets the optimum, bisection on the sign of the forward-mode derivative pins it down.
Optimisation runs in `log K_hat` (or `log k`), where the objective is well scaled.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float

from ._maximise import search
from ._observable import observable
from ._point import solve_point
from ._steady import SolverConfig
from ._twins import jit_twin
from .closed_forms import bennett_reduced_stiffness
from .models import AbstractSpringWing, SeriesSpringWing
from .models._base import require_point

OBJECTIVES = ("gain", "efficiency")


class StiffnessOptimum(eqx.Module):
    """An optimal spring. `converged` is False when the optimum lies at a bound of the search or
    a solve failed (then the other fields are NaN)."""

    reduced_stiffness: Float[Array, "*batch"] = observable("1", "optimal reduced stiffness")
    stiffness: Float[Array, "*batch"] = observable(
        "N m/rad", "optimal stiffness (NaN for non-dimensional problems)")
    gain: Float[Array, "*batch"] = observable(
        "1", "kinematic gain at the optimum", series_only=True)
    efficiency: Float[Array, "*batch"] = observable("1", "dynamic efficiency at the optimum")
    weis_fogh: Float[Array, "*batch"] = observable("1", "Weis-Fogh number at the optimum")
    error_estimate: Float[Array, "*batch"] = observable(
        "1", "estimated relative error of the solve at the optimum (PointResult.error_estimate)")
    bennett_reduced_stiffness: Float[Array, "*batch"] = observable(
        "1", "Bennett's sqrt(1 + 4/N^2) at that N")
    converged: Bool[Array, "*batch"] = observable(
        "1", "optimum bracketed inside the bounds and solves converged", dtype=np.bool_)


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
        error_estimate=res.error_estimate,
        bennett_reduced_stiffness=bennett_reduced_stiffness(res.weis_fogh),
        converged=ok,
    )


def optimal_stiffness(system: AbstractSpringWing, objective: str = "efficiency",
                      config: SolverConfig = SolverConfig(), *,
                      bounds: tuple[float, float] = (0.2, 5.0),
                      scan_points: int = 32) -> StiffnessOptimum:
    """The spring that maximises the efficiency or the gain of `system` (docs/model.md §6).

    **Arguments:**

    - `system`: a `SeriesSpringWing` (its `stiffness` is ignored: the optimum `k` in N m/rad is
      sought at its inertia, drag, loss, motor amplitude and frequency), or a
      `NondimensionalSeries` / `NondimensionalParallel` (its `reduced_stiffness` is ignored:
      the optimum `K_hat` at its `(N, gamma)`; compare with Bennett's `sqrt(1 + 4/N^2)`, which
      assumes sinusoidal wing motion). `jax.vmap` over many systems.
    - `objective`: `"efficiency"` or `"gain"` (series only). With `gamma = 0` the series
      efficiency equals 1 at ONE `K_hat = K*` per `N`, not on a band: `eta = 1` needs the motor
      power `T_motor ph'` never to go negative, i.e. the spring torque to vanish exactly at the
      motor reversal, one equation in `K_hat`. Off `K*`, `1 - eta` grows as `|K_hat - K*|^3`
      on both sides (a touch point), so the optimum is unique but flat: at `N = 3`,
      `1 - eta < 1e-6` within about `+-0.006` of `K* = 1.082`, which lies next to the gain
      maximiser (`1.083`), not on Bennett's curve (`1.202`); `springwing figures --only
      efficiency_touch` computes `K*` by a root solve.
    - `config`: solver settings.
    - `bounds`: the search interval in reduced stiffness `K_hat = k / (I w^2)`.
    - `scan_points`: the bracketing scan (geometric in `K_hat`).

    **Returns:** a `StiffnessOptimum` (`stiffness` NaN for non-dimensional systems).
    """
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {', '.join(OBJECTIVES)}, got {objective!r}")
    if objective == "gain" and not system.series:
        raise ValueError("objective='gain' needs a series system (the parallel model has no "
                         "kinematic gain)")
    log_grid = jnp.linspace(jnp.log(bounds[0]), jnp.log(bounds[1]), scan_points)
    if system.dimensional:
        if not isinstance(system, SeriesSpringWing):
            raise TypeError("optimal_stiffness: a dimensional system must be a SeriesSpringWing")
        unit = system.inertia * system.omega**2

        def at(k_hat):
            return solve_point(eqx.tree_at(lambda s: s.stiffness, system, k_hat * unit), config)

        return _optimum(at, log_grid, objective, lambda k_hat: k_hat * unit)

    def at(k_hat):
        return solve_point(eqx.tree_at(lambda s: s.reduced_stiffness, system, k_hat), config)

    return _optimum(at, log_grid, objective, lambda k: jnp.full_like(k, jnp.nan))


@jit_twin
def optimal_stiffness_jit(system, objective="efficiency", config=SolverConfig(), *,
                          bounds=(0.2, 5.0), scan_points=32):
    """`optimal_stiffness`, compiled by `jit_twin` (`equinox.filter_jit`; the Python numbers
    in its models traced)."""
    return optimal_stiffness(system, objective, config, bounds=bounds, scan_points=scan_points)


class MinimumGradient(eqx.Module):
    """The `K_hat` at which `|grad eta|` over `(N, K_hat)` is smallest, at one `(N, gamma)`."""

    reduced_stiffness: Float[Array, "*batch"] = observable(
        "1", "K_hat minimising |grad eta| over (N, K_hat)")
    gradient_norm: Float[Array, "*batch"] = observable("1", "|grad eta| there")
    efficiency: Float[Array, "*batch"] = observable("1", "dynamic efficiency there")
    error_estimate: Float[Array, "*batch"] = observable(
        "1", "estimated relative error of the solve at the minimum-gradient point "
        "(PointResult.error_estimate)")
    converged: Bool[Array, "*batch"] = observable(
        "1", "minimum bracketed and solves converged", dtype=np.bool_)


def _check_nondimensional(system, name):
    if system.dimensional:
        raise TypeError(f"{name}: system must be non-dimensional (NondimensionalSeries or "
                        f"NondimensionalParallel), got {type(system).__name__}")


def efficiency_gradient(system: AbstractSpringWing,
                        config: SolverConfig = SolverConfig()) -> Float[Array, "2"]:
    """`(d eta / d N, d eta / d K_hat)` of a non-dimensional `system`, exactly (forward mode)."""
    _check_nondimensional(system, "efficiency_gradient")

    def eta(x):
        return solve_point(_at(system, x), config).efficiency

    return jax.jacfwd(eta)(jnp.stack([system.weis_fogh, system.reduced_stiffness]))


def _at(system, x):
    """`system` with `(N, K_hat) = x`."""
    return eqx.tree_at(lambda s: (s.weis_fogh, s.reduced_stiffness), system, (x[0], x[1]))


def minimum_gradient_stiffness(system: AbstractSpringWing,
                               config: SolverConfig = SolverConfig(), *,
                               bounds: tuple[float, float] = (0.2, 5.0),
                               scan_points: int = 32) -> MinimumGradient:
    """The minimum-gradient-of-efficiency stiffness at the `(N, gamma)` of a non-dimensional
    `system` (its `reduced_stiffness` is ignored; paper Fig. DynEff a, dashed lines): the
    `K_hat` minimising `|grad eta|^2` over the `(N, K_hat)` plane.

    The minimum is where `d/dK |grad eta|^2 = 2 grad eta . (H e_K) = 0`, `H` the Hessian of
    `eta`, computed exactly by forward-over-forward differentiation through the steady state
    (the gradient by `jax.jacfwd`, its `K` derivative by `jax.jvp` in `_maximise.search`);
    bisection on its sign inside the bracket of a coarse scan of `|grad eta|` (in `log K_hat`).

    **Returns:** a `MinimumGradient`.
    """
    _check_nondimensional(system, "minimum_gradient_stiffness")
    require_point(system)

    def negative_norm(log_k):
        def eta(x):
            res = solve_point(_at(system, x), config)
            return res.efficiency, res

        grad, res = jax.jacfwd(eta, has_aux=True)(jnp.stack([system.weis_fogh, jnp.exp(log_k)]))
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
        error_estimate=res.error_estimate,
        converged=ok,
    )


@jit_twin
def minimum_gradient_stiffness_jit(system, config=SolverConfig(), *, bounds=(0.2, 5.0),
                                   scan_points=32):
    """`minimum_gradient_stiffness`, compiled by `jit_twin` (`equinox.filter_jit`; the Python
    numbers in its models traced)."""
    return minimum_gradient_stiffness(system, config, bounds=bounds, scan_points=scan_points)
