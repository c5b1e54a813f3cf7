"""One operating point in, every observable out: the unit that `jit`, `vmap` and `grad` act on
(docs/model.md §4)."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int

from ._floquet import floquet_modulus, settling_periods
from ._observable import observable
from ._observables import period_observables, period_timeseries
from ._steady import SolverConfig, Status, steady_state
from ._twins import jit_twin
from .models import AbstractSpringWing

WORK_UNIT = "(I w^2 th0^2)"
"""The unit of non-dimensional works."""


class PointResult(eqx.Module):
    """Observables of one operating point on its periodic steady state (docs/model.md §4).

    Angles in rad, works in J for dimensional points (in units of `I w^2 th0^2` for
    non-dimensional ones). Where `converged` is False every observable is NaN: a point that did
    not converge is never returned as a plausible number. Each field's unit and description are
    its `observable(...)` metadata (`springwing_jax.observables(PointResult, model)`).
    """

    wing_amplitude: Float[Array, "*batch"] = observable(
        "rad", "first-harmonic wing amplitude th0 (1 for non-dimensional points)")
    phase: Float[Array, "*batch"] = observable(
        "rad", "phase psi of th ~ th0 sin(w t + psi) relative to the motor angle (series) or "
        "the applied torque (parallel), in (-pi, pi]")
    gain: Float[Array, "*batch"] = observable(
        "1", "kinematic gain G_K = th0 / ph0", series_only=True)
    efficiency: Float[Array, "*batch"] = observable(
        "1", "dynamic efficiency W_aero / W_motor+ (rectified motor power)")
    weis_fogh: Float[Array, "*batch"] = observable(
        "1", "Weis-Fogh number N = I / (Gamma th0) from the emergent amplitude")
    reduced_stiffness: Float[Array, "*batch"] = observable("1", "K_hat = k / (I w^2)")
    forcing_amplitude: Float[Array, "*batch"] = observable(
        "1", "non-dimensional forcing: ph0 / th0 (series) or T0 / (I th0 w^2) (parallel)")
    work_aero: Float[Array, "*batch"] = observable(
        "J", "aerodynamic work per period", nondimensional_unit=WORK_UNIT)
    work_structural: Float[Array, "*batch"] = observable(
        "J", "structural (hysteretic) work per period", nondimensional_unit=WORK_UNIT)
    work_motor_net: Float[Array, "*batch"] = observable(
        "J", "net motor work per period", nondimensional_unit=WORK_UNIT)
    work_motor_positive: Float[Array, "*batch"] = observable(
        "J", "rectified positive motor work per period", nondimensional_unit=WORK_UNIT)
    energy_residual: Float[Array, "*batch"] = observable(
        "1", "(W_motor_net - W_aero - W_struct) / W_motor_net")
    floquet_modulus: Float[Array, "*batch"] = observable(
        "1", "largest Floquet multiplier modulus |rho| of the orbit (a perturbation shrinks by "
        "|rho| per period; >= 1 is flagged as not converged)")
    settling_periods: Float[Array, "*batch"] = observable(
        "1", "drive periods for a perturbation of the orbit to shrink 100-fold, "
        "ln 100 / -ln |rho|")
    converged: Bool[Array, "*batch"] = observable(
        "1", "steady-state solve converged", dtype=np.bool_)
    residual: Float[Array, "*batch"] = observable(
        "1", "periodicity residual of the shooting solve (canonical units)")
    iterations: Int[Array, "*batch"] = observable(
        "1", "quasi-Newton (Broyden) iterations of the shooting solve", dtype=np.int32)
    status: Status = observable("1", "outcome of the solve (a `Status` item)", dtype=np.int32,
                                sweep=False)


def solve_point(model: AbstractSpringWing, config: SolverConfig = SolverConfig(), *,
                throw: bool = False) -> PointResult:
    """Periodic steady state and all observables of one operating point.

    **Arguments:**

    - `model`: a `SeriesSpringWing`, `ParallelSpringWing`, `NondimensionalSeries` or
      `NondimensionalParallel` holding scalars (use `jax.vmap` for batches).
    - `config`: a `SolverConfig`.
    - `throw`: raise an error (`equinox.EquinoxRuntimeError`, with the `Status` message) when
      the point does not converge, instead of returning NaN observables with
      `converged = False`. For single points; sweeps keep the flags.

    **Returns:** a `PointResult`. Differentiable with `jax.grad` (implicit function theorem at
    the periodic orbit); with `throw=False`, never raises for a point that fails (under `vmap`
    or not).
    """
    ss = steady_state(model, config)
    obs = period_observables(ss, config.steps)
    osc = ss.oscillator
    scale = model.angle_scale()
    work = model.work_scale()
    nan = jnp.full_like(obs.amplitude, jnp.nan)
    modulus = floquet_modulus(obs.half_jacobian)
    status = Status.where((ss.status == Status.converged) & ~(modulus < 1), Status.unstable,
                          ss.status)
    converged = status == Status.converged
    values = dict(
        wing_amplitude=scale * obs.amplitude,
        phase=obs.phase,
        gain=obs.amplitude / osc.drive if model.series else nan,
        efficiency=obs.efficiency,
        weis_fogh=1 / (osc.drag * obs.amplitude),
        reduced_stiffness=osc.stiffness,
        forcing_amplitude=osc.drive / obs.amplitude,
        work_aero=work * obs.work_aero,
        work_structural=work * obs.work_structural,
        work_motor_net=work * obs.work_motor_net,
        work_motor_positive=work * obs.work_motor_positive,
        energy_residual=obs.energy_residual,
        floquet_modulus=modulus,
        settling_periods=settling_periods(modulus),
    )
    values = {k: jnp.where(converged, v, jnp.nan) for k, v in values.items()}
    result = PointResult(
        **values,
        converged=converged,
        residual=ss.residual,
        iterations=ss.iterations,
        status=status,
    )
    if throw:
        result = status.error_if(result, ~converged)
    return result


def point_timeseries(model: AbstractSpringWing,
                     config: SolverConfig = SolverConfig()) -> dict[str, Float[Array, " nodes"]]:
    """The steady period of one operating point as time series, in the model's units.

    **Returns:** a dict: `time` (s; drive-phase `tau` for non-dimensional points), `angle` (rad),
    `velocity`, `acceleration`, torques `aero`, `inertial`, `elastic`, `structural`, `motor`
    (N m for dimensional points, in units of `I w^2 th0` otherwise), `motor_power`.
    """
    ss = steady_state(model, config)
    ts = period_timeseries(ss, config.steps)
    scale = model.angle_scale()
    if model.dimensional:
        w = model.omega
        torque_unit = model.inertia * w**2 * scale
        time_unit = 1 / w
    else:
        w = torque_unit = time_unit = jnp.ones_like(scale)
    out = dict(
        time=ts["tau"] * time_unit,
        angle=ts["angle"] * scale,
        velocity=ts["velocity"] * scale * w,
        acceleration=ts["acceleration"] * scale * w**2,
        motor_power=ts["motor_power"] * torque_unit * scale * w,
    )
    for name in ("aero", "inertial", "elastic", "structural", "motor"):
        out[name] = ts[name] * torque_unit
    return jax.tree.map(lambda x: jnp.where(ss.converged, x, jnp.nan), out)


@jit_twin
def solve_point_jit(model, config=SolverConfig(), *, throw=False):
    """`solve_point` compiled by `jit_twin` (`equinox.filter_jit`, the model's Python numbers
    traced): once per model class, shape and configuration."""
    return solve_point(model, config, throw=throw)
