"""One operating point in, every observable out: the unit that `jit`, `vmap` and `grad` act on."""

import equinox as eqx
import jax
import jax.numpy as jnp

from ._observables import period_observables, period_timeseries
from ._steady import SUCCESS, SolverConfig, steady_state


class PointResult(eqx.Module):
    """Observables of one operating point on its periodic steady state (spec section 3).

    Angles in rad, works in J for dimensional points (in units of `I w^2 th0^2` for
    non-dimensional ones). Where `converged` is False every observable is NaN: a point that did
    not converge is never returned as a plausible number.

    **Fields:**

    - `wing_amplitude`: first-harmonic wing amplitude `th0` (rad; 1 for non-dimensional points).
    - `phase`: phase `psi` of `th ~ th0 sin(w t + psi)` relative to the motor angle (series) or
      the applied torque (parallel), in (-pi, pi].
    - `gain`: kinematic gain `G_K = th0 / ph0` (series; NaN for parallel).
    - `efficiency`: dynamic efficiency `W_aero / W_motor+` with rectified motor power.
    - `weis_fogh`: `N = I / (Gamma th0)` from the emergent amplitude.
    - `reduced_stiffness`: `K_hat = k / (I w^2)`.
    - `forcing_amplitude`: non-dimensional forcing, `ph0 / th0` (series) or
      `T0 / (I th0 w^2)` (parallel).
    - `work_aero`, `work_structural`, `work_motor_net`, `work_motor_positive`: works per period.
    - `energy_residual`: `(W_motor_net - W_aero - W_struct) / W_motor_net`.
    - `converged`, `status`, `residual`, `newton_steps`: the solve's diagnostics.
    """

    wing_amplitude: jnp.ndarray
    phase: jnp.ndarray
    gain: jnp.ndarray
    efficiency: jnp.ndarray
    weis_fogh: jnp.ndarray
    reduced_stiffness: jnp.ndarray
    forcing_amplitude: jnp.ndarray
    work_aero: jnp.ndarray
    work_structural: jnp.ndarray
    work_motor_net: jnp.ndarray
    work_motor_positive: jnp.ndarray
    energy_residual: jnp.ndarray
    converged: jnp.ndarray
    status: jnp.ndarray
    residual: jnp.ndarray
    newton_steps: jnp.ndarray


def solve_steady_state(model, config=SolverConfig()):
    """The `SteadyState` (canonical periodic orbit) of a model's operating point."""
    return steady_state(model.canonical(), config, solve_drive=model.solve_drive)


def solve_point(model, config=SolverConfig()):
    """Periodic steady state and all observables of one operating point.

    **Arguments:**

    - `model`: a `SeriesSpringWing`, `ParallelSpringWing`, `NondimensionalSeries` or
      `NondimensionalParallel` holding scalars (use `jax.vmap` for batches).
    - `config`: a `SolverConfig`.

    **Returns:** a `PointResult`. Differentiable with `jax.grad` (implicit function theorem at
    the periodic orbit); never raises for a point that fails under `vmap`.
    """
    ss = solve_steady_state(model, config)
    obs = period_observables(ss, config.steps)
    osc = ss.oscillator
    scale = model.angle_scale()
    work = model.work_scale()
    nan = jnp.full_like(obs.amplitude, jnp.nan)
    converged = ss.status == SUCCESS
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
    )
    values = {k: jnp.where(converged, v, jnp.nan) for k, v in values.items()}
    return PointResult(
        **values,
        converged=converged,
        status=ss.status,
        residual=ss.residual,
        newton_steps=ss.newton_steps,
    )


def point_timeseries(model, config=SolverConfig()):
    """The steady period of one operating point as time series, in the model's units.

    **Returns:** a dict: `time` (s; drive-phase `tau` for non-dimensional points), `angle` (rad),
    `velocity`, `acceleration`, torques `aero`, `inertial`, `elastic`, `structural`, `motor`
    (N m for dimensional points, in units of `I w^2 th0` otherwise), `motor_power`.
    """
    ss = solve_steady_state(model, config)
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
    return jax.tree.map(lambda x: jnp.where(ss.status == SUCCESS, x, jnp.nan), out)


@eqx.filter_jit
def solve_point_jit(model, config=SolverConfig()):
    """`solve_point` under `equinox.filter_jit`: compiled once per shape and configuration."""
    return solve_point(model, config)
