"""Step response: how many wingbeats the wing amplitude needs to follow a step in the drive.

The question is the agility half of the follow-up to the paper (Lynch, Wold, Gau, Sponberg,
Gravish, "Energetic and control trade-offs in spring-wing systems"): a wing driven at its
steady state has its drive amplitude stepped at the start of a drive period; how fast does
the wing amplitude settle on the new steady state, against the Weis-Fogh number `N`?

Both steady states are the engine's exact periodic orbits (`solve_point`); only the transient
between them is integrated, from the exact old orbit's last velocity reversal before drive
phase 0: at fixed steps by the engine's own Dopri8 `lax.scan` (`_integrate.py`) on the
canonical equation (`_canonical.py`), adaptively by diffrax (`_simulate.py`). The wing
amplitude of period `k` (counted from 1 after the step) is the first-harmonic amplitude of that
period, from its Fourier integrals, so no sampling enters it.
"""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._canonical import ANGLE, FOURIER_COS, FOURIER_SIN, VELOCITY, WORK_MOTOR
from .._flow import tableau
from .._integrate import Refined, batch_max, integrate, tableau_from_diffrax
from .._observable import observable
from .._point import _STEP_RATE, WORK_UNIT, _fastest_rate, _solve
from .._steady import SolverConfig
from .._twins import jit_twin
from ..models import ParallelSpringWing, SeriesSpringWing
from ._drives import AmplitudeStep
from ._plant import plant_of
from ._simulate import TransientConfig, carry_to_period_end, transient

STEP_TRANSIENT = TransientConfig(steps_per_period=256)
"""The default `TransientConfig` of `step_response`: 256 fixed Dopri8 steps per drive period
(measured accuracy in `step_response`)."""
SWEEP_TRANSIENT = TransientConfig(steps_per_period=64)
"""The `TransientConfig` of the step-response sweep analyses: 64 fixed Dopri8 steps per drive
period, the fewest that keep every per-period amplitude within 1e-6 (relative) of the adaptive
rtol-1e-10 transient on the measured spread (see `step_response`)."""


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


def _steady_pair(model, new_amplitude, amplitude_ratio, config):
    """The exact steady states before and after the step, each at the resolution the engine
    accepts it at (`solve_point`'s, docs/model.md §5.10).

    **Returns:** `(system, old, new, start, converged, amplitudes, work_after)`: a dimensional
    `system` with the model's canonical equation (a non-dimensional point becomes `I = 1`,
    `k = K_hat`, `Gamma = 1 / N`, `w = 1`, motor amplitude = the solved forcing, so that its
    wing amplitude is 1), the drive amplitudes, the old orbit's velocity reversal
    `(tau0, p0)` in `system`'s canonical units, whether both solves converged (within the
    engine's accuracy), the two wing amplitudes (model units) and the net motor work of a
    period after the step.

    A dimensional model's two orbits come from one vmapped solve. A non-dimensional one needs
    the solve for its forcing anyway, whose orbit is the one before the step (the same equation
    with the angle in units of the forcing), so only the orbit after is solved again.
    """
    if model.dimensional:
        system = model
        old = model.motor_amplitude if model.series else model.torque_amplitude
    else:
        solved, solved_ss, _ = _solve(model, config)
        old = solved_ss.oscillator.drive  # wing amplitude 1: ph0 / th0
        one = jnp.ones_like(old)
        cls = SeriesSpringWing if model.series else ParallelSpringWing
        system = cls(one, model.reduced_stiffness * one, 1 / model.weis_fogh * one,
                     model.loss * one, old, one / (2 * jnp.pi))
    new = old * amplitude_ratio if new_amplitude is None else jnp.asarray(new_amplitude, float)
    after_model = _with_amplitude(system, new)
    if model.dimensional:
        pair = jax.tree.map(lambda u, v: jnp.stack([u, v]), system, after_model)
        res, ss, _ = jax.vmap(lambda m: _solve(m, config))(pair)
        start = (ss.phase_start[0], ss.angle_start[0])
        converged = jnp.all(res.converged)
        amps = res.wing_amplitude
        work_after = res.work_motor_net[1]
    else:
        # The old orbit in `system`'s canonical units (angles divided by the forcing).
        start = (solved_ss.phase_start, solved_ss.angle_start / old)
        after, _, _ = _solve(after_model, config)
        converged = solved.converged & after.converged
        amps = jnp.stack([solved.wing_amplitude, after.wing_amplitude])
        work_after = after.work_motor_net
    return system, old, new, start, converged, amps, work_after


def _with_amplitude(model, amplitude):
    name = "motor_amplitude" if model.series else "torque_amplitude"
    return eqx.tree_at(lambda m: getattr(m, name), model, amplitude)


def _tableau(solver):
    """The fixed-step tableau of a `TransientConfig.solver`: Dopri8 (the engine's) or Tsit5."""
    if solver == "dopri8":
        return tableau()
    import diffrax as dfx

    return tableau_from_diffrax(dfx.Tsit5)


def transient_substeps(osc, amplitude, steps, max_substeps):
    """Substeps per step that the transient's fixed step needs at a point: the resolution rule
    of the steady state (docs/model.md §5.10), `h lambda <= 1.5` for the step `h = 2 pi /
    (steps * substeps)` and the point's fastest rate `lambda` at the canonical `amplitude`,
    with a quarter more for the transient's overshoot; at most `max_substeps`.

    **Returns:** `(substeps, resolved)`: the count, and whether it meets the rule.
    """
    rate = _fastest_rate(osc, amplitude)
    h = 2 * np.pi / steps
    wanted = jnp.ceil(1.25 * h * rate / _STEP_RATE)
    substeps = jnp.clip(wanted, 1, max_substeps).astype(jnp.int32)
    return substeps, h * rate <= _STEP_RATE * substeps.astype(rate.dtype)


def fixed_step_transient(osc, drive_after, y0, periods, steps, tab, substeps=None,
                         max_substeps=1):
    """The step response's transient on the engine's fixed-step integrator (`integrate`).

    From the canonical state `y0 = (p, p')` of the old orbit at drive phase 0, `periods` periods
    of `steps` steps each under the drive `drive_after` (canonical units), every period from
    drive phase 0 with its Fourier and motor-work integrals started at zero. `substeps` (traced,
    one per point, with the static bound `max_substeps`) splits every step of a point that
    needs it (`transient_substeps`); a batch none of whose points needs it runs at `steps`
    alone, and each point's result does not depend on its batch.

    **Returns:** `(fs, fc, work, success)`: per period `integral p sin tau`, `integral p cos tau`
    and the net motor work (canonical, shape `(periods,)`), and whether every number is finite.
    """
    zero = jnp.zeros_like(y0[0])
    after = osc.with_drive(drive_after + 0 * osc.drive)

    def rates(sc, y):
        # The work states the step response does not read are left out of the carry (XLA
        # drops their arithmetic): five states where `STATE_SIZE` carries seven.
        p, v, fs, fc, work = y
        r = after.rates(sc, (p, v, fs, fc, zero, work, zero))
        return r[ANGLE], r[VELOCITY], r[FOURIER_SIN], r[FOURIER_COS], r[WORK_MOTOR]

    def run(resolution):
        def period(pv, _):
            out = integrate(rates, 0.0, pv + (zero, zero, zero), 2 * np.pi, resolution, tab)
            return out[:2], out[2:]

        return jax.lax.scan(period, tuple(y0), None, length=periods)

    plain = lambda: run(steps)  # noqa: E731
    if substeps is None or max_substeps <= 1:
        y_end, (fs, fc, work) = plain()
    else:
        need = substeps > 1

        def both():
            fine = run(Refined(substeps=substeps, steps=steps, max_substeps=max_substeps))
            return jax.tree.map(lambda a, b: jnp.where(need, a, b), fine, plain())

        y_end, (fs, fc, work) = jax.lax.cond(batch_max(need.astype(jnp.int32)) > 0, both, plain)
    finite = jnp.all(jnp.isfinite(jnp.stack(y_end))) & jnp.all(
        jnp.isfinite(jnp.stack([fs, fc, work])))
    return fs, fc, work, finite


def _diffrax_transient(system, new, tau0, angle0, periods, transient_config, config):
    """The step response's transient by `transient` (diffrax), sampled at the period
    boundaries: per-period Fourier integrals and motor work (canonical) as for
    `fixed_step_transient`."""
    plant = plant_of(system, 1.0)
    period = 2 * jnp.pi / plant.omega
    s0 = plant.angle_scale
    initial = jnp.stack([s0 * angle0, jnp.zeros_like(s0)])
    ts = period * jnp.arange(periods + 1.0)
    drive = AmplitudeStep(time=jnp.zeros_like(new), amplitude=new)
    run = transient(system, ts, drive=drive, initial=initial, config=transient_config,
                    solver_config=config, t0=tau0 / plant.omega)
    return (jnp.diff(run.fourier_sin), jnp.diff(run.fourier_cos),
            jnp.diff(run.work_motor_net) / plant.work_unit, run.success)


def _refuse_friction(model):
    """The step response's fixed-step transient has no friction term (its scan integrates the
    smooth equation): a model with a Coulomb friction is refused, not silently smoothed."""
    if getattr(model, "friction", None) is not None or getattr(
            model, "reduced_friction", None) is not None:
        raise ValueError("friction: the step response has no friction term; give the model no "
                         "friction (`transient` integrates one exactly)")


def _first_period(fraction, level):
    hit = fraction >= level
    k = jnp.argmax(hit)
    return jnp.where(jnp.any(hit), k.astype(float) + 1, jnp.nan)


def step_response(model, new_amplitude=None, *, amplitude_ratio=None, periods=40,
                  config=SolverConfig(), transient_config=STEP_TRANSIENT):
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

    **Cost and accuracy.** With `transient_config.steps_per_period` an integer (the default
    `STEP_TRANSIENT`, 256 per period; the sweeps' `SWEEP_TRANSIENT`, 64) the transient takes
    fixed Dopri8 steps on the engine's own `lax.scan` integrator (`fixed_step_transient`):
    `steps_per_period` equal steps from the old orbit's velocity reversal to the step, then
    each period from drive phase 0 (every period boundary a step end) with its Fourier and work
    integrals started at zero, so a vmapped batch advances in lockstep instead of at the pace
    of its slowest point under the adaptive controller. Not `diffrax.diffeqsolve` with
    `ConstantStepSize` (what `transient` does at fixed steps, the same method): its per-step
    overhead dominates a system this small, 9.4 us per point per step against 84 ns on the scan
    (112x, 64 points, same process; `python -m benchmarks.studies.step_cost --baseline`). The
    drag is only C^1 at velocity reversals, so the error falls irregularly (order 3-4). Measured
    against the adaptive rtol-1e-10 transient on 60 series points (`N` 1..10, `K_hat` 0.8..2,
    `gamma` 0..0.3, 40 periods, 20% step; `python -m benchmarks.studies.step_cost --accuracy`),
    largest relative error of a per-period amplitude: 4.5e-6 (32 steps), 6.8e-7 (64), 2.0e-7 (96),
    7.2e-8 (128), 2.3e-8 (192), 1.2e-8 (256), the same within 1.5x on 64 parallel points;
    `rise_periods_63` / `_90` agreed at every point for all of these; `transient_energy` (a
    small difference of works) to 2.3e-3 (64) and 4.1e-5 (256) relative (parallel: 1.2e-2 and
    5.6e-5). On the paper's wing (30 -> 40 deg) the 256-step amplitudes are within 1.9e-10 of
    a dense scipy DOP853 transient (64 steps: 6.4e-8). `TransientConfig()` gives the adaptive
    diffrax solve (`transient`), the reference of these figures. Both steady states are the
    engine's at the resolution it accepts (`solve_point`), and a point whose fastest rate the
    fixed step does not resolve takes substeps (`transient_substeps`; unresolved within
    `config.max_substeps`: not `converged`), so the domain of docs/model.md §5.10 holds: at its
    dimensional corners the per-period amplitudes are within 5e-8 of the adaptive transient
    (`tests/test_corners.py`).
    """
    _refuse_friction(model)
    if (new_amplitude is None) == (amplitude_ratio is None):
        raise ValueError("step_response: give exactly one of new_amplitude and amplitude_ratio")
    if not isinstance(periods, int) or periods < 1:
        raise ValueError(f"periods must be a positive integer, got {periods!r}")
    for name, value in (("new_amplitude", new_amplitude), ("amplitude_ratio", amplitude_ratio)):
        if value is not None and not isinstance(value, jax.core.Tracer):
            v = np.asarray(value, float)
            if not (np.all(np.isfinite(v)) and np.all(v > 0)):
                raise ValueError(f"{name} must be positive, got {float(v.ravel()[0])!r}")
    pair = _steady_pair(model, new_amplitude, amplitude_ratio, config)
    return _response(pair, periods, transient_config, config)


def _response(pair, periods, transient_config, config):
    """`step_response` from the `_steady_pair`: the transient and what is read from it."""
    system, old, new, (phase0, angle0), converged, (amp0, amp1), work_after = pair
    # Start on the old orbit at its velocity reversal before drive phase 0 (`tau0 - 2 pi`,
    # the canonical state `(p0, 0)` exactly), under the old drive; the drive steps at `t = 0`.
    tau0 = jnp.mod(phase0, 2 * jnp.pi) - 2 * jnp.pi
    s0 = system.angle_scale()
    if transient_config.steps_per_period is None:
        fs, fc, work, success = _diffrax_transient(system, new, tau0, angle0, periods,
                                                   transient_config, config)
    else:
        # The canonical drive is the drive amplitude in units of the old one (series: motor
        # angle in units of `s`, the old motor amplitude; parallel: torque in units of
        # `I w^2 s`, the old torque amplitude). The old orbit is carried from its velocity
        # reversal to the step adaptively (its span is the point's own).
        osc = system.canonical()
        steps = transient_config.steps_per_period
        tab = _tableau(transient_config.solver)
        amplitude = jnp.where(converged, jnp.maximum(amp0, amp1) / s0, 0.0)
        sub, resolved = transient_substeps(osc, amplitude, steps, config.max_substeps)
        need = sub > 1
        zero = jnp.zeros_like(angle0)

        def fixed():
            # From the reversal to the step in `steps` equal steps (a traced span): enough
            # where the point's rates need no substeps.
            y = integrate(lambda sc, y: osc.rates(sc, y)[:2], tau0, (angle0, zero), -tau0,
                          steps, tab)
            return jnp.stack(y), jnp.ones_like(need)

        def adaptive():
            y, ok = carry_to_period_end(plant_of(system, 1.0), phase0, angle0)
            y_fixed, _ = fixed()
            return jnp.where(need, y, y_fixed), jnp.where(need, ok, True)

        # A batch none of whose points needs substeps keeps the fixed first piece (and its
        # cost); a point's result does not depend on its batch.
        y0, carried = jax.lax.cond(batch_max(need.astype(jnp.int32)) > 0, adaptive, fixed)
        fs, fc, work, success = fixed_step_transient(
            osc, new / old, (y0[0], y0[1]), periods, steps, tab, sub, config.max_substeps)
        success = success & carried & resolved
    # Per-period first harmonic from the period's Fourier integrals (canonical), in units of
    # `system`'s angle scale; works in its canonical work unit.
    amps = s0 * jnp.sqrt(fs**2 + fc**2) / jnp.pi
    fraction = (amps - amp0) / (amp1 - amp0)
    energy = system.work_scale() * jnp.sum(work) - periods * work_after
    ok = converged & success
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


@jit_twin
def step_response_jit(model, new_amplitude=None, *, amplitude_ratio=None, periods=40,
                      config=SolverConfig(), transient_config=STEP_TRANSIENT):
    """`step_response`, compiled by `jit_twin` (`equinox.filter_jit`; the Python numbers
    in its models traced)."""
    return step_response(model, new_amplitude, amplitude_ratio=amplitude_ratio, periods=periods,
                         config=config, transient_config=transient_config)



class ResonantStepResponse(StepResponse):
    """A `StepResponse` of a series system put at its resonance first, with the resonance it
    was put at. The step-response fields are as for `StepResponse`; `converged` also needs the
    resonance found.

    **Fields (beyond `StepResponse`'s):** `reduced_stiffness` (`K_hat` at resonance: the
    gain-maximising one at the point's `(N, gamma)` for a non-dimensional point),
    `frequency` (the resonant drive frequency, Hz; NaN for non-dimensional points, whose
    drive frequency is the unit), `weis_fogh` (`N` at resonance).
    """

    reduced_stiffness: jnp.ndarray = observable(
        "1", "reduced stiffness at resonance (non-dimensional: the gain-maximising K_hat)")
    frequency: jnp.ndarray = observable(
        "Hz", "resonant frequency: maximum kinematic gain at the motor amplitude "
        "(dimensional systems)")
    weis_fogh: jnp.ndarray = observable("1", "Weis-Fogh number at resonance")


def resonant_step_response(system, *, amplitude_ratio, periods=40, config=SolverConfig(),
                           transient_config=STEP_TRANSIENT):
    """Put a series system at resonance, then step its drive amplitude (`step_response`).

    The agility question of Lynch, Wold, Gau, Sponberg, Gravish ("Energetic and control
    trade-offs in spring-wing systems") is asked of a wing driven at resonance. A
    `NondimensionalSeries` is put at the reduced stiffness of maximum kinematic gain at its
    `(N, gamma)` (`optimal_stiffness(system, "gain")`; its own `reduced_stiffness` is ignored);
    a `SeriesSpringWing` is driven at its resonant frequency at its motor amplitude
    (`resonance(system)`; its own `frequency` is ignored). `docs/model.md` ("Beyond the steady
    state") describes both.

    **Arguments:** `system` (scalars; `jax.vmap` for batches), `amplitude_ratio` (the new drive
    amplitude as a multiple of the old), `periods`, `config`, `transient_config`: as for
    `step_response`.

    **Returns:** a `ResonantStepResponse`.
    """
    _refuse_friction(system)
    from .._optimise import optimal_stiffness
    from .._resonance import resonance
    from ..models import NondimensionalSeries

    if not system.series:
        raise TypeError("resonant_step_response: system must be a series model (the resonance "
                        "is the maximum of the kinematic gain)")
    if system.dimensional:
        res = resonance(system, config)
        at = eqx.tree_at(lambda m: m.frequency, system, res.resonant_frequency)
        found, stiffness, frequency, n = (res.converged, res.reduced_stiffness,
                                          res.resonant_frequency, res.weis_fogh)
    else:
        opt = optimal_stiffness(system, "gain", config)
        at = NondimensionalSeries(system.weis_fogh, opt.reduced_stiffness, system.loss)
        found, stiffness, frequency, n = (opt.converged, opt.reduced_stiffness,
                                          jnp.full_like(opt.reduced_stiffness, jnp.nan),
                                          jnp.asarray(system.weis_fogh, float))
    step = step_response(at, amplitude_ratio=amplitude_ratio, periods=periods, config=config,
                         transient_config=transient_config)
    fields = {f.name: getattr(step, f.name) for f in dataclasses.fields(StepResponse)}
    fields.update(converged=step.converged & found, settled=step.settled & found)
    return ResonantStepResponse(**fields, reduced_stiffness=stiffness, frequency=frequency,
                                weis_fogh=n)


@jit_twin
def resonant_step_response_jit(system, *, amplitude_ratio, periods=40, config=SolverConfig(),
                               transient_config=STEP_TRANSIENT):
    """`resonant_step_response`, compiled by `jit_twin` (`equinox.filter_jit`; the Python numbers
    in its models traced)."""
    return resonant_step_response(system, amplitude_ratio=amplitude_ratio, periods=periods,
                                  config=config, transient_config=transient_config)
