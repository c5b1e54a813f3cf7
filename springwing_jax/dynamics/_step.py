"""Step response: how many wingbeats the wing amplitude needs to follow a step in the drive.

The question is the agility half of the follow-up to the paper (Lynch, Wold, Gau, Sponberg,
Gravish, "Energetic and control trade-offs in spring-wing systems"): a wing driven at its
steady state has its drive amplitude stepped at the start of a drive period; how fast does
the wing amplitude settle on the new steady state, against the Weis-Fogh number `N`?

Both steady states are the engine's exact periodic orbits (`solve_point`); only the transient
between them is integrated (diffrax, `_simulate.py`), from the exact old orbit at drive phase 0.
The wing amplitude of period `k` (counted from 1 after the step) is the first-harmonic
amplitude of that period, from the running Fourier integrals of the transient, so no sampling
enters it.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._point import solve_point
from .._steady import SolverConfig
from ..models import ParallelSpringWing, SeriesSpringWing
from ._simulate import TransientConfig, steady_start, transient


class StepResponse(eqx.Module):
    """Cycle-by-cycle response of the wing amplitude to a step in the drive amplitude.

    Amplitudes in rad (in units of the old wing amplitude for non-dimensional models), works in
    J (in units of `I w^2 th0^2`).

    **Fields:**

    - `amplitudes`: first-harmonic wing amplitude of each drive period after the step.
    - `amplitude_before`, `amplitude_after`: wing amplitudes of the exact steady states.
    - `drive_before`, `drive_after`: the drive amplitudes (model units).
    - `fraction`: `(amplitudes - before) / (after - before)`, per period.
    - `rise_periods_63`, `rise_periods_90`: the first period (from 1) whose amplitude has
      covered 63% / 90% of the change; NaN if none within the run.
    - `overshoot`: `max(fraction) - 1` when positive, else 0 (a fraction of the change).
    - `transient_energy`: net motor work over the run minus the same number of periods of the
      new steady state: the energy the motor spends on the transient.
    - `settled`: the last period is within 1% of the change of the new steady state.
    - `converged`: both steady states converged and the integration succeeded.
    """

    amplitudes: jnp.ndarray
    amplitude_before: jnp.ndarray
    amplitude_after: jnp.ndarray
    drive_before: jnp.ndarray
    drive_after: jnp.ndarray
    fraction: jnp.ndarray
    rise_periods_63: jnp.ndarray
    rise_periods_90: jnp.ndarray
    overshoot: jnp.ndarray
    transient_energy: jnp.ndarray
    settled: jnp.ndarray
    converged: jnp.ndarray


def _dimensional_equivalent(model, config):
    """A dimensional model with the same canonical equation (a non-dimensional point becomes
    `I = 1`, `k = K_hat`, `Gamma = 1 / N`, `w = 1`, drive = the solved forcing amplitude, whose
    steady wing amplitude is 1), and its drive amplitude."""
    if model.dimensional:
        amp = model.motor_amplitude if model.series else model.torque_amplitude
        return model, amp
    forcing = solve_point(model, config).forcing_amplitude
    one = jnp.ones_like(forcing)
    cls = SeriesSpringWing if model.series else ParallelSpringWing
    return cls(one, model.reduced_stiffness * one, 1 / model.weis_fogh * one, model.loss * one,
               forcing, one / (2 * jnp.pi)), forcing


def _with_amplitude(model, amplitude):
    name = "motor_amplitude" if model.series else "torque_amplitude"
    return eqx.tree_at(lambda m: getattr(m, name), model, amplitude)


def _first_period(fraction, level):
    hit = fraction >= level
    k = jnp.argmax(hit)
    return jnp.where(jnp.any(hit), k.astype(float) + 1, jnp.nan)


def step_response(model, new_amplitude=None, *, amplitude_ratio=None, periods=40,
                  config=SolverConfig(), transient_config=TransientConfig()):
    """Step the drive amplitude at drive phase 0 of a model on its steady state.

    **Arguments:**

    - `model`: a spring-wing model of scalars (`jax.vmap` for batches).
    - `new_amplitude`: the drive amplitude after the step: motor amplitude (rad, series),
      torque amplitude (N m, parallel), or the forcing amplitude (`forcing_amplitude` units)
      of a non-dimensional model. Or, instead:
    - `amplitude_ratio`: the new drive amplitude as a multiple of the old one.
    - `periods`: drive periods integrated after the step (static).
    - `config`: `SolverConfig` of the steady states; `transient_config`: a `TransientConfig`.

    **Returns:** a `StepResponse`. Never raises under `vmap`; `converged` flags failures.
    """
    if (new_amplitude is None) == (amplitude_ratio is None):
        raise ValueError("step_response: give exactly one of new_amplitude and amplitude_ratio")
    if not isinstance(periods, int) or periods < 1:
        raise ValueError(f"periods must be a positive integer, got {periods!r}")
    for name, value in (("new_amplitude", new_amplitude), ("amplitude_ratio", amplitude_ratio)):
        if value is not None and not isinstance(value, jax.core.Tracer):
            v = np.asarray(value, float)
            if not (np.all(np.isfinite(v)) and np.all(v > 0)):
                raise ValueError(f"{name} must be positive, got {float(v.ravel()[0])!r}")
    system, old = _dimensional_equivalent(model, config)
    new = old * amplitude_ratio if new_amplitude is None else jnp.asarray(new_amplitude, float)
    after_model = _with_amplitude(system, new)
    # Both steady states in one vmapped solve: one trace of the solver, not two.
    pair = jax.tree.map(lambda u, v: jnp.stack([u, v]), system, after_model)
    both = jax.vmap(lambda m: solve_point(m, config))(pair)
    before = jax.tree.map(lambda x: x[0], both)
    after = jax.tree.map(lambda x: x[1], both)
    plant, y0, _ = steady_start(system, config)
    period = 2 * jnp.pi / plant.omega
    ts = period * jnp.arange(periods + 1.0)
    initial = jnp.stack([y0[0] * plant.angle_scale, y0[1] * plant.angle_scale * plant.omega])
    run = transient(after_model, ts, initial=initial, config=transient_config,
                    solver_config=config)
    # Per-period first harmonic: differences of the running Fourier integrals (canonical), in
    # units of the after-step plant's angle scale.
    scale_after = after_model.angle_scale()
    a = jnp.diff(run.fourier_sin) / jnp.pi
    b = jnp.diff(run.fourier_cos) / jnp.pi
    amps = scale_after * jnp.sqrt(a**2 + b**2)
    amp0, amp1 = before.wing_amplitude, after.wing_amplitude
    fraction = (amps - amp0) / (amp1 - amp0)
    energy = run.work_motor_net[-1] - periods * after.work_motor_net
    ok = before.converged & after.converged & run.success
    nan = jnp.nan
    return StepResponse(
        amplitudes=jnp.where(ok, amps, nan),
        amplitude_before=amp0,
        amplitude_after=amp1,
        drive_before=old,
        drive_after=new,
        fraction=jnp.where(ok, fraction, nan),
        rise_periods_63=jnp.where(ok, _first_period(fraction, 0.63), nan),
        rise_periods_90=jnp.where(ok, _first_period(fraction, 0.9), nan),
        overshoot=jnp.where(ok, jnp.maximum(jnp.max(fraction) - 1, 0.0), nan),
        transient_energy=jnp.where(ok, energy, nan),
        settled=ok & (jnp.abs(fraction[-1] - 1) < 0.01),
        converged=ok,
    )


@eqx.filter_jit
def step_response_jit(model, new_amplitude=None, *, amplitude_ratio=None, periods=40,
                      config=SolverConfig(), transient_config=TransientConfig()):
    """`step_response` under `equinox.filter_jit`."""
    return step_response(model, new_amplitude, amplitude_ratio=amplitude_ratio, periods=periods,
                         config=config, transient_config=transient_config)

