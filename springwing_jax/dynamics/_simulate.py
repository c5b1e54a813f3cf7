"""Transients with `diffrax.diffeqsolve`: from rest or any state, under a drive schedule.

Where the steady-state engine shoots for the periodic orbit, a transient is a genuine initial
value problem, so it uses diffrax's adaptive solvers (Tsit5 or Dopri8 with a PID controller),
with the drive's change times as `jump_ts` (the controller steps exactly onto them and restarts,
so a step in amplitude or frequency costs no rejected steps) and dense output at the requested
times. The drag `c |w| w` has a continuous first derivative across the wing's velocity
reversals, so the error estimate stays bounded there: the controller shortens a few steps
around each reversal and never stalls (no event location is needed; `num_steps` and
`num_rejected` report what it cost, see `benchmarks/w5_dynamics.py`). A fixed-step option
(`TransientConfig(steps_per_period=...)`) serves batches of many short runs, such as the
step-response sweeps.

A Coulomb friction (`docs/model.md` §2.5) is integrated as the hybrid system it is (`_hybrid`):
one adaptive solve per sliding or stuck phase, each ended by a `diffrax.Event` located by
Newton's method on the dense output (a velocity zero while sliding; the net torque of everything
else reaching the friction while stuck), the mode decided there (slide on along the net torque
`R` if `|R| > f`, else stick; a stuck wing breaks free along `R`). No smoothing: a wing at rest
stays at rest, exactly, while `|R| <= f`. Fixed steps have no friction term (a model with one is
refused there).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._twins import jit_twin
from ._drives import AbstractDrive, as_drive
from ._plant import (
    ANGLE,
    FOURIER_COS,
    FOURIER_SIN,
    MODE,
    SIZE,
    VELOCITY,
    WORK_AERO,
    WORK_FRICTION,
    WORK_MOTOR,
    WORK_STRUCT,
    plant_of,
)

SOLVERS = ("tsit5", "dopri8")


class TransientConfig(eqx.Module):
    """Settings of a transient integration.

    **Fields:** `solver` (`"tsit5"` or `"dopri8"`), `rtol`, `atol` (of the PID controller, on the
    canonical state: angles in units of the model's angle scale), `max_steps` (static), and
    `steps_per_period` (static): `None` (default) for the adaptive PID-controlled solve; an
    integer for fixed steps instead, `dfx.ConstantStepSize` with `dt = 2 pi / steps_per_period`
    in drive-phase time (of the model's own drive frequency), the run split at the drive's
    change times so that every step lies on one side of each change (`rtol` and `atol` are then
    unused). From `t0 = 0` the steps land exactly on every period boundary. Under `jax.vmap`
    every point then takes the same number of steps, where the adaptive solve advances the
    whole batch at the pace of its slowest point. The drag `c |w| w` is only C^1 at a velocity
    reversal, so a fixed step across one is locally of order 4 there, not 8. `step_response`
    takes the same fixed steps (of `solver`'s tableau) on the engine's own `lax.scan`
    integrator instead (`fixed_step_transient`; with Dopri8 its per-period amplitudes and works
    equal this path's to 1e-10, `tests/test_dynamics.py`): under `vmap` the loop of
    `diffeqsolve` costs about 100x the scan per point per step on a system this small (`python -m
    benchmarks.studies.step_cost --baseline`). The `step_response` docstring gives the method's
    measured accuracy against the adaptive solve
    (`python -m benchmarks.studies.step_cost --accuracy`).
    """

    solver: str = eqx.field(static=True, default="dopri8")
    rtol: float = eqx.field(static=True, default=1e-10)
    atol: float = eqx.field(static=True, default=1e-12)
    max_steps: int = eqx.field(static=True, default=1_000_000)
    steps_per_period: int | None = eqx.field(static=True, default=None)

    def __check_init__(self):
        if self.solver not in SOLVERS:
            raise ValueError(f"solver must be one of {', '.join(SOLVERS)}, got {self.solver!r}")
        for name in ("rtol", "atol"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0 < value < 1):
                raise ValueError(f"{name} must be in (0, 1), got {value!r}")
        if not (isinstance(self.max_steps, int) and self.max_steps >= 1):
            raise ValueError(f"max_steps must be a positive integer, got {self.max_steps!r}")
        spp = self.steps_per_period
        if spp is not None and (isinstance(spp, bool) or not isinstance(spp, int) or spp < 1):
            raise ValueError(f"steps_per_period must be None or a positive integer, got {spp!r}")


class Transient(eqx.Module):
    """A transient sampled at `time`, in the model's units (s, rad, N m, W, J; for
    non-dimensional models drive-phase time and the canonical units of the model).

    **Fields:** `time`, `motor_angle` (series; the applied torque for parallel models is
    `torque_motor`), `motor_velocity`, `wing_angle`, `wing_velocity`, `wing_acceleration`,
    torques `torque_motor`, `torque_aero`, `torque_inertial`, `torque_elastic`,
    `torque_structural`, `motor_power`, the works done since the start `work_motor_net`,
    `work_aero`, `work_structural`, the running Fourier integrals
    `fourier_sin`, `fourier_cos` (`integral p sin(phi) dtau`, canonical), and the solver's
    `num_steps`, `num_rejected` and `success`; with a Coulomb friction its torque
    `torque_friction` (`f sign(th')` sliding, `-(the net torque)` stuck) and work
    `work_friction` since the start, and `stuck` (whether the wing is stuck), else zeros.
    """

    time: jnp.ndarray
    motor_angle: jnp.ndarray
    motor_velocity: jnp.ndarray
    wing_angle: jnp.ndarray
    wing_velocity: jnp.ndarray
    wing_acceleration: jnp.ndarray
    torque_motor: jnp.ndarray
    torque_aero: jnp.ndarray
    torque_inertial: jnp.ndarray
    torque_elastic: jnp.ndarray
    torque_structural: jnp.ndarray
    motor_power: jnp.ndarray
    work_motor_net: jnp.ndarray
    work_aero: jnp.ndarray
    work_structural: jnp.ndarray
    fourier_sin: jnp.ndarray
    fourier_cos: jnp.ndarray
    torque_friction: jnp.ndarray
    work_friction: jnp.ndarray
    stuck: jnp.ndarray
    num_steps: jnp.ndarray
    num_rejected: jnp.ndarray
    success: jnp.ndarray


def _solver(name):
    import diffrax as dfx

    return {"tsit5": dfx.Tsit5, "dopri8": dfx.Dopri8}[name]()


def _steady_of(model, solver_config):
    """The model's steady state at the resolution the engine accepted it at (`solve_point`'s
    per-point resolution, docs/model.md §5.10): a point the engine flags (`inaccurate`,
    `non_finite`, ...) carries that status."""
    from .._point import _solve

    return _solve(model, solver_config)[1]


# Adaptive steps allowed from a velocity reversal to the end of its period: a point at the stiff
# corner of the domain (`gamma K_hat = 1e4`) takes about 13,000 stability-limited Dopri8 steps.
_START_MAX_STEPS = 65_536


def carry_to_period_end(plant, phase_start, angle_start):
    """The canonical state `(p, p')` at drive phase `2 pi` of the orbit through the velocity
    reversal `(phase_start, angle_start)` (`SteadyState`'s section), carried by Dopri8 at 1e-13.

    **Returns:** `(y, ok)`.
    """
    import diffrax as dfx

    tau0 = jnp.mod(phase_start, 2 * jnp.pi)
    p0 = angle_start
    v0 = plant.flow * jnp.cos(plant.angle_scale * p0)
    if plant.friction is not None:
        # From the reversal, sliding the way the orbit travels (`-sign(p0)`).
        y0 = jnp.stack([p0, v0] + [jnp.zeros_like(p0)] * (plant.size - 3) + [-jnp.sign(p0)])
        ys, _, done = _hybrid(plant, as_drive(None), TransientConfig(rtol=1e-13, atol=1e-13),
                              tau0, jnp.full((1,), 2 * jnp.pi), y0, [])
        return ys[-1, :2], done
    y0 = jnp.stack([p0, v0] + [jnp.zeros_like(p0)] * (SIZE - 2))
    sol = dfx.diffeqsolve(
        dfx.ODETerm(plant.vector_field), dfx.Dopri8(), tau0, 2 * jnp.pi, None, y0,
        args=as_drive(None),
        stepsize_controller=dfx.PIDController(rtol=1e-13, atol=1e-13),
        max_steps=_START_MAX_STEPS, throw=False,
    )
    return sol.ys[-1][:2], sol.result == dfx.RESULTS.successful


def steady_start(model, solver_config=None):
    """The exact periodic steady state of `model` at drive phase 0 (`t = 0`).

    **Returns:** `(plant, y0, steady_state)`: the `Plant` (with the solved drive of a
    non-dimensional model), the canonical state `(p, p')` at `tau = 0`, from the shooting
    solution (at the resolution the engine accepted it at) carried from its velocity reversal to
    the end of the period by Dopri8 at 1e-13 (with a friction, its sliding and stuck phases,
    `_hybrid`), and the `SteadyState`. NaN where either failed.
    """
    from .._steady import SolverConfig, Status

    ss = _steady_of(model, solver_config or SolverConfig())
    plant = plant_of(model, ss.oscillator.drive if not model.dimensional else 1.0)
    y, carried = carry_to_period_end(plant, ss.phase_start, ss.angle_start)
    ok = (ss.status == Status.converged) & carried
    return plant, jnp.where(ok, y, jnp.full_like(y, jnp.nan)), ss


def _initial_state(model, initial, solver_config, flow):
    if isinstance(initial, str):
        if initial == "steady":
            plant, y, _ = steady_start(model, solver_config)
            return plant_of(model, plant.drive, flow), y
        if initial != "rest":
            raise ValueError(f"initial must be 'rest', 'steady' or (angle, velocity), "
                             f"got {initial!r}")
        if model.dimensional:
            plant = plant_of(model, 1.0, flow)
        else:
            plant, _, _ = steady_start(model, solver_config)
        return plant, jnp.zeros(2)
    y = jnp.asarray(initial, dtype=float)
    if y.shape[-1:] != (2,):
        raise ValueError(f"initial must be (angle, velocity), got shape {y.shape}")
    if not isinstance(y, jax.core.Tracer) and not np.all(np.isfinite(np.asarray(y))):
        raise ValueError("initial must be finite")
    plant = (plant_of(model, 1.0, flow) if model.dimensional
             else steady_start(model, solver_config)[0])
    # Model units (rad, rad/s) to canonical.
    return plant, jnp.stack([y[0] / plant.angle_scale, y[1] / (plant.angle_scale * plant.omega)])


def transient(model, ts, *, drive=None, initial="rest", config=TransientConfig(),
              solver_config=None, t0=0.0, flow=None):
    """Integrate one model from `t = t0` (default 0) under a drive schedule, sampled at `ts`.

    **Arguments:**

    - `model`: any spring-wing model holding scalars (`jax.vmap` for batches).
    - `ts`: increasing sample times (s; `tau` for non-dimensional models), the last one the end.
    - `drive`: a drive schedule (`Constant`, `AmplitudeStep`, `FrequencyStep`, `LinearRamp`),
      in the model's units; default the model's own constant drive.
    - `initial`: `"rest"` (zero angle and velocity), `"steady"` (the exact periodic steady state
      of the model's own drive at drive phase 0), or `(angle, velocity)` (rad, rad/s).
    - `config`: a `TransientConfig`; `solver_config`: the `SolverConfig` of steady-state solves.
    - `t0`: start time (`<= ts[0]`); `initial` is the state there.
    - `flow`: an external `Flow` (dimensional models); `initial="steady"` is then the orbit
      without flow, which the flow perturbs.

    **Returns:** a `Transient`. Not jitted (see `transient_jit`); never raises under `vmap`:
    `success` is False where the integration failed and every sample is then NaN.
    """
    import diffrax as dfx

    drive = as_drive(drive)
    plant, y2 = _initial_state(model, initial, solver_config, flow)
    y0 = jnp.concatenate([y2, jnp.zeros(SIZE - 2, dtype=y2.dtype)])
    taus = jnp.asarray(ts, float) * plant.omega
    jumps = [jnp.asarray(t, float) * plant.omega for t in drive.change_times()]
    term = dfx.ODETerm(plant.vector_field)
    start = jnp.asarray(t0, float) * plant.omega
    if plant.friction is not None:
        if config.steps_per_period is not None:
            raise ValueError("config.steps_per_period: fixed steps have no friction term; use "
                             "the adaptive solve (steps_per_period=None) for a model with "
                             "friction")
        rest = plant.rest_acceleration(drive, start, y2[0])
        mode = jnp.where(y2[1] != 0, jnp.sign(y2[1]),
                         jnp.where(jnp.abs(rest) > plant.friction, jnp.sign(rest), 0.0))
        y0 = jnp.concatenate([y0, jnp.stack([jnp.zeros_like(mode), mode])])
        ys, stats, result = _hybrid(plant, drive, config, start, taus, y0, jumps)
    elif config.steps_per_period is None:
        # PI(D) coefficients rather than diffrax's default integral-only controller: after each
        # velocity reversal shrinks the step, the integral controller regrows it too fast and
        # is rejected again (45% rejected steps against 17%, benchmarks/w5_dynamics.py).
        controller = dfx.PIDController(rtol=config.rtol, atol=config.atol, pcoeff=0.3,
                                       icoeff=0.3)
        if jumps:
            controller = dfx.ClipStepSizeController(controller, jump_ts=jnp.stack(jumps))
        sol = dfx.diffeqsolve(
            term, _solver(config.solver), start, taus[-1], None, y0,
            args=drive, saveat=dfx.SaveAt(ts=taus), stepsize_controller=controller,
            max_steps=config.max_steps, throw=False,
        )
        ys, stats, result = sol.ys, sol.stats, sol.result == dfx.RESULTS.successful
    else:
        ys, stats, result = _fixed_steps(plant, drive, config, start, taus, y0, jumps)
    ok = result & jnp.all(jnp.isfinite(y2))
    ys = jnp.where(ok, ys, jnp.nan)
    return _outputs(plant, drive, taus, ys, stats, ok)


def _hybrid(plant, drive, config, start, taus, y0, jumps):
    """The transient of a plant with a Coulomb friction, sampled at `taus`: one adaptive
    `diffeqsolve` per sliding or stuck phase in a `while_loop`, each ended by an event located
    by Newton's method (`optimistix.Newton` on the dense output) and the next mode decided at
    it (`_plant.py`). **Returns:** `(ys, stats, ok)` as the smooth solve's."""
    import diffrax as dfx
    import optimistix as optx

    end = taus[-1]
    mu = plant.friction
    controller = dfx.PIDController(rtol=config.rtol, atol=config.atol, pcoeff=0.3, icoeff=0.3)
    if jumps:
        controller = dfx.ClipStepSizeController(controller, jump_ts=jnp.stack(jumps))

    def cond_fn(t, y, args, **kwargs):
        # Positive while the phase lasts: the velocity along the sliding direction, or the
        # margin by which the friction still holds a stuck wing.
        mode = y[MODE]
        hold = mu - jnp.abs(plant.rest_acceleration(args, t, y[ANGLE]))
        return jnp.where(mode != 0, mode * y[VELOCITY], hold)

    event = dfx.Event(cond_fn, root_finder=optx.Newton(rtol=1e-12, atol=1e-12),
                      direction=False)
    term = dfx.ODETerm(plant.vector_field)

    def body(c):
        tau, y, ys, steps, rejected, ok, n = c
        # The samples and the end state as separate saves: after an event the samples past it
        # are `inf`, and the end state is the event's.
        saveat = dfx.SaveAt(subs=[dfx.SubSaveAt(ts=jnp.clip(taus, tau, end)),
                                  dfx.SubSaveAt(t1=True)])
        sol = dfx.diffeqsolve(
            term, _solver(config.solver), tau, end, None, y, args=drive, saveat=saveat,
            stepsize_controller=controller, event=event, max_steps=config.max_steps,
            throw=False,
        )
        samples, (y1,) = sol.ys[0], sol.ys[1]
        t1 = sol.ts[1][0]
        inside = ((taus >= tau) & (taus <= t1))[:, None]
        ys = jnp.where(inside, samples, ys)
        hit = sol.result == dfx.RESULTS.event_occurred
        rest = plant.rest_acceleration(drive, t1, y1[ANGLE])
        mode = y1[MODE]
        slides_on = jnp.abs(rest) > mu
        new_mode = jnp.where(mode != 0, jnp.where(slides_on, jnp.sign(rest), 0.0),
                             jnp.sign(rest))
        y1 = y1.at[MODE].set(jnp.where(hit, new_mode, mode))
        y1 = y1.at[VELOCITY].set(jnp.where(hit, 0.0, y1[VELOCITY]))
        good = hit | (sol.result == dfx.RESULTS.successful)
        return (jnp.where(hit, t1, end), y1, ys, steps + sol.stats["num_steps"],
                rejected + sol.stats["num_rejected_steps"], ok & good, n + 1)

    def cond(c):
        tau, _, _, _, _, ok, n = c
        return (tau < end) & ok & (n < config.max_steps)

    zero = jnp.zeros((), jnp.int32)
    ys = jnp.full((taus.shape[0], y0.shape[0]), jnp.nan, y0.dtype)
    init = (jnp.asarray(start, float) + 0.0 * y0[0], y0, ys, zero, zero,
            jnp.ones((), bool) | (y0[0] != y0[0]), zero)
    _, _, ys, steps, rejected, ok, _ = jax.lax.while_loop(cond, body, init)
    return ys, dict(num_steps=steps, num_rejected_steps=rejected), ok


def _fixed_steps(plant, drive, config, start, taus, y0, jumps):
    """Constant steps of `2 pi / steps_per_period` (drive phase), one `diffeqsolve` per piece
    between the drive's change times. Inside a piece the vector field is evaluated strictly
    inside it (time clipped `1e-12 (|a| + |b| + 2 pi)` inside its ends: not one ulp, which
    flushing subnormals to zero undoes next to `t = 0`), so the step that ends on a change sees
    the schedule before it and the next one the schedule after: what `jump_ts` does for the
    adaptive solve."""
    import diffrax as dfx

    end = taus[-1]
    edges = [start] + [jnp.clip(j, start, end) for j in jumps] + [end]
    dt = 2 * jnp.pi / config.steps_per_period
    ys = jnp.zeros((taus.shape[0], y0.shape[0]), y0.dtype)
    y, steps, ok = y0, 0, True
    for a, b in zip(edges[:-1], edges[1:]):
        inset = 1e-12 * (jnp.abs(a) + jnp.abs(b) + 2 * jnp.pi)
        lo, hi = jnp.minimum(a + inset, b), jnp.maximum(b - inset, a)

        def field(tau, state, args, lo=lo, hi=hi):
            return plant.vector_field(jnp.clip(tau, lo, hi), state, args)

        # An empty piece (a change at the start or the end) is integrated over a zero-length
        # span, which diffrax returns at once.
        sol = dfx.diffeqsolve(
            dfx.ODETerm(field), _solver(config.solver), a, b, dt, y,
            args=drive, saveat=dfx.SaveAt(ts=jnp.clip(taus, a, b), t1=True),
            stepsize_controller=dfx.ConstantStepSize(), max_steps=config.max_steps,
            throw=False,
        )
        inside = (taus >= a)[:, None]
        ys = jnp.where(inside, sol.ys[:-1], ys)
        y = sol.ys[-1]
        steps = steps + sol.stats["num_steps"]
        ok = ok & (sol.result == dfx.RESULTS.successful)
    return ys, dict(num_steps=steps, num_rejected_steps=0 * steps), ok


def _outputs(plant, drive, taus, ys, stats, ok):
    p, v = ys[:, ANGLE], ys[:, VELOCITY]
    motor, aero, structural, elastic, mdot, m, _ = plant.torques(drive, taus, p, v)
    s, w, tq, wk = plant.angle_scale, plant.omega, plant.torque_unit, plant.work_unit
    if plant.friction is None:
        acc = plant.acceleration(drive, taus, p, v)
        friction = work_friction = stuck = jnp.zeros_like(p)
    else:
        mode = ys[:, MODE]
        acc = plant.acceleration(drive, taus, p, v, mode)
        rest = plant.rest_acceleration(drive, taus, p)
        friction = jnp.where(mode != 0, plant.friction * mode, rest)
        work_friction = ys[:, WORK_FRICTION]
        stuck = jnp.where(ok, (mode == 0).astype(p.dtype), jnp.nan)
    return Transient(
        time=taus / w,
        motor_angle=(m * s) if plant.series else jnp.full_like(p, jnp.nan),
        motor_velocity=(mdot * s * w) if plant.series else jnp.full_like(p, jnp.nan),
        wing_angle=p * s,
        wing_velocity=v * s * w,
        wing_acceleration=acc * s * w**2,
        torque_motor=motor * tq,
        torque_aero=aero * tq,
        torque_inertial=acc * tq,
        torque_elastic=elastic * tq,
        torque_structural=structural * tq,
        motor_power=motor * mdot * tq * s * w,
        work_motor_net=ys[:, WORK_MOTOR] * wk,
        work_aero=ys[:, WORK_AERO] * wk,
        work_structural=ys[:, WORK_STRUCT] * wk,
        fourier_sin=ys[:, FOURIER_SIN],
        fourier_cos=ys[:, FOURIER_COS],
        torque_friction=friction * tq,
        work_friction=work_friction * wk,
        stuck=stuck,
        num_steps=stats["num_steps"],
        num_rejected=stats["num_rejected_steps"],
        success=ok,
    )


@jit_twin
def transient_jit(model, ts, *, drive=None, initial="rest", config=TransientConfig(),
                  solver_config=None, t0=0.0, flow=None):
    """`transient`, compiled by `jit_twin` (`equinox.filter_jit`; the Python numbers
    in its models traced)."""
    return transient(model, ts, drive=drive, initial=initial, config=config,
                     solver_config=solver_config, t0=t0, flow=flow)


def check_run(duration, drive):
    """Reject a non-positive duration and change times outside `[0, duration)`, naming them."""
    d = np.asarray(duration, dtype=float)
    if d.ndim or not np.isfinite(d) or d <= 0:
        raise ValueError(f"duration must be a positive number, got {duration!r}")
    names = {"amplitude_step": ("time",), "frequency_step": ("time",),
             "linear_ramp": ("start", "end")}.get(drive.kind, ())
    for name in names:
        t = np.asarray(getattr(drive, name), dtype=float)
        bad = (t < 0) | (t > d) if name == "end" else (t < 0) | (t >= d)
        if np.any(bad):
            raise ValueError(
                f"drive.{name} = {float(t[bad].ravel()[0])!r} lies outside the run "
                f"[0, {float(d)!r}]"
            )


_FIELDS_1D = ("motor_angle", "motor_velocity", "wing_angle", "wing_velocity",
              "wing_acceleration", "torque_motor", "torque_aero", "torque_inertial",
              "torque_elastic", "torque_structural", "motor_power", "work_motor_net",
              "work_aero", "work_structural")


def _units(model):
    if model.dimensional:
        return dict(time="s", motor_angle="rad", motor_velocity="rad/s", wing_angle="rad",
                    wing_velocity="rad/s", wing_acceleration="rad/s^2", torque="N m",
                    motor_power="W", work="J")
    return dict(time="tau (drive phase)", motor_angle="th0", motor_velocity="th0 w",
                wing_angle="th0", wing_velocity="th0 w", wing_acceleration="th0 w^2",
                torque="I w^2 th0", motor_power="I w^3 th0^2", work="I w^2 th0^2")


def simulate(model, duration, *, drive=None, initial="rest", samples_per_period=32,
             config=TransientConfig(), solver_config=None, flow=None):
    """A transient of one model (or a batch) as a labelled `xarray.Dataset`.

    **Arguments:**

    - `model`: a spring-wing model; fields may be 1-D arrays of one length (a batch, run as
      one `jax.vmap`), giving a `point` dimension.
    - `duration`: length of the run (s; `tau` for non-dimensional models), positive.
    - `drive`, `initial`, `config`, `solver_config`, `flow`: as for `transient`.
    - `samples_per_period`: dense-output samples per period of the model's drive.

    **Returns:** an `xarray.Dataset` over `time` (and `point`): `motor_angle`,
    `motor_velocity`, `wing_angle`, `wing_velocity`, `wing_acceleration`, the torques
    (`torque_motor`, `torque_aero`, `torque_inertial`, `torque_elastic`,
    `torque_structural`), `motor_power` and the works since the start, with units; the
    solver's step counts per point. Raises `ValueError` for a non-positive duration, a change
    time outside the run or an unknown schedule.
    """
    import xarray as xr

    drive = as_drive(drive)
    if not isinstance(drive, AbstractDrive):  # pragma: no cover - as_drive raises first
        raise ValueError(f"unknown drive {drive!r}")
    check_run(duration, drive)
    if not isinstance(samples_per_period, int) or samples_per_period < 2:
        raise ValueError(f"samples_per_period must be an integer >= 2, got {samples_per_period!r}")
    leaves = [np.asarray(x) for x in jax.tree.leaves((model, drive))]
    batch = max((x.size for x in leaves if x.ndim), default=None)
    omega = np.asarray(model.omega if model.dimensional else 1.0, float)
    periods = float(duration) * float(np.max(omega)) / (2 * np.pi)
    n = int(np.ceil(periods * samples_per_period)) + 1
    ts = jnp.linspace(0.0, float(duration), n)
    if flow is not None and not model.dimensional:
        raise ValueError("flow: an external flow needs a dimensional model")
    if batch is None:
        out = transient_jit(model, ts, drive=drive, initial=initial, config=config,
                            solver_config=solver_config, flow=flow)
        dims = ("time",)
    else:
        def widen(x):
            x = jnp.asarray(x, float)
            return jnp.broadcast_to(x.reshape(-1) if x.ndim else x, (batch,))

        model_b = jax.tree.map(widen, model)
        drive_b = jax.tree.map(widen, drive)
        out = _batched(model_b, ts, drive_b, initial, config, solver_config, flow)
        dims = ("point", "time")
    units = _units(model)
    data = {}
    for name in _FIELDS_1D:
        if name.startswith("motor_") and name != "motor_power" and not model.series:
            continue
        unit = units.get(name) or (units["torque"] if name.startswith("torque_")
                                   else units["work"])
        data[name] = (dims, np.asarray(getattr(out, name)), {"units": unit})
    if getattr(model, "friction", None) is not None or getattr(
            model, "reduced_friction", None) is not None:
        data["torque_friction"] = (dims, np.asarray(out.torque_friction),
                                   {"units": units["torque"]})
        data["work_friction"] = (dims, np.asarray(out.work_friction), {"units": units["work"]})
        data["stuck"] = (dims, np.asarray(out.stuck) == 1)
    counts = dims[:-1]
    for name in ("num_steps", "num_rejected", "success"):
        data[name] = (counts, np.asarray(getattr(out, name)))
    time = np.asarray(out.time if batch is None else out.time[0])
    return xr.Dataset(
        data, coords={"time": ("time", time, {"units": units["time"]})},
        attrs={"model": type(model).__name__, "drive": drive.kind,
               "solver": config.solver, "rtol": config.rtol, "atol": config.atol},
    )


@jit_twin
def _batched(model, ts, drive, initial, config, solver_config, flow):
    return jax.vmap(lambda m, d: transient(m, ts, drive=d, initial=initial, config=config,
                                           solver_config=solver_config, flow=flow))(model, drive)
