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

from .._observable import observable
from .._observables import period_observables
from .._point import WORK_UNIT
from .._steady import SolverConfig, Status, steady_state
from ..models import ParallelSpringWing, SeriesSpringWing
from ._drives import AmplitudeStep
from ._plant import plant_of
from ._simulate import TransientConfig, transient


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

    amplitudes: jnp.ndarray = observable(
        "rad", "first-harmonic wing amplitude of each period after the step",
        nondimensional_unit="th0", sweep=False)
    amplitude_before: jnp.ndarray = observable(
        "rad", "wing amplitude of the exact steady state before the step",
        nondimensional_unit="th0")
    amplitude_after: jnp.ndarray = observable(
        "rad", "wing amplitude of the exact steady state after the step",
        nondimensional_unit="th0")
    drive_before: jnp.ndarray = observable(
        "rad", "drive amplitude before the step (motor angle; N m for parallel; forcing "
        "amplitude for non-dimensional points)", nondimensional_unit="1")
    drive_after: jnp.ndarray = observable(
        "rad", "drive amplitude after the step", nondimensional_unit="1")
    fraction: jnp.ndarray = observable(
        "1", "fraction of the amplitude change covered, per period", sweep=False)
    rise_periods_63: jnp.ndarray = observable(
        "1", "first period (from 1) whose amplitude covers 63% of the change")
    rise_periods_90: jnp.ndarray = observable(
        "1", "first period (from 1) whose amplitude covers 90% of the change")
    overshoot: jnp.ndarray = observable(
        "1", "largest excess over the new amplitude, as a fraction of the change")
    transient_energy: jnp.ndarray = observable(
        "J", "net motor work of the transient above the new steady state",
        nondimensional_unit=WORK_UNIT)
    settled: jnp.ndarray = observable(
        "1", "last period within 1% of the change of the new steady state", dtype=np.bool_)
    converged: jnp.ndarray = observable(
        "1", "both steady states converged and the transient integration succeeded",
        dtype=np.bool_)


def _dimensional_equivalent(model, config):
    """A dimensional model with the same canonical equation (a non-dimensional point becomes
    `I = 1`, `k = K_hat`, `Gamma = 1 / N`, `w = 1`, drive = the solved forcing amplitude, whose
    steady wing amplitude is 1), and its drive amplitude."""
    if model.dimensional:
        amp = model.motor_amplitude if model.series else model.torque_amplitude
        return model, amp
    forcing = steady_state(model, config).oscillator.drive  # wing amplitude 1: ph0 / th0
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
    # Both steady states in one vmapped shooting solve and observables pass (one trace of
    # each, no Floquet or other extras of `solve_point`).
    pair = jax.tree.map(lambda u, v: jnp.stack([u, v]), system, after_model)
    ss = jax.vmap(lambda m: steady_state(m, config))(pair)
    obs = jax.vmap(lambda s: period_observables(s, config.steps))(ss)
    amp0, amp1 = pair.angle_scale() * obs.amplitude
    work_after = (pair.work_scale() * obs.work_motor_net)[1]
    converged = ss.status == Status.converged
    # Start on the old orbit at its velocity reversal before drive phase 0 (`tau0 - 2 pi`,
    # the state `(s p0, 0)` exactly), under the old drive; the drive steps at `t = 0`.
    plant = plant_of(system, 1.0)
    period = 2 * jnp.pi / plant.omega
    tau0 = jnp.mod(ss.phase_start[0], 2 * jnp.pi) - 2 * jnp.pi
    s0 = plant.angle_scale
    initial = jnp.stack([s0 * ss.angle_start[0], jnp.zeros_like(s0)])
    ts = period * jnp.arange(periods + 1.0)
    drive = AmplitudeStep(time=jnp.zeros_like(new), amplitude=new)
    run = transient(system, ts, drive=drive, initial=initial, config=transient_config,
                    solver_config=config, t0=tau0 / plant.omega)
    # Per-period first harmonic: differences of the running Fourier integrals (canonical), in
    # units of the after-step plant's angle scale.
    a = jnp.diff(run.fourier_sin) / jnp.pi
    b = jnp.diff(run.fourier_cos) / jnp.pi
    amps = s0 * jnp.sqrt(a**2 + b**2)
    fraction = (amps - amp0) / (amp1 - amp0)
    energy = run.work_motor_net[-1] - run.work_motor_net[0] - periods * work_after
    ok = converged[0] & converged[1] & run.success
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

