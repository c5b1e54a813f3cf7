"""One operating point in, every observable out: the unit that `jit`, `vmap` and `grad` act on
(docs/model.md §4)."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int

from ._floquet import floquet_modulus, settling_periods
from ._integrate import Refined, batch_max
from ._observable import observable
from ._observables import period_observables, period_timeseries
from ._steady import (
    SolverConfig,
    Status,
    harmonic_balance_start,
    refines,
    solve_canonical,
    solve_canonical_refined,
)
from ._twins import jit_twin
from .models import AbstractSpringWing
from .models._base import require_point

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
    work_friction: Float[Array, "*batch"] = observable(
        "J", "work of the Coulomb bearing friction per period (0 without friction)",
        nondimensional_unit=WORK_UNIT)
    energy_residual: Float[Array, "*batch"] = observable(
        "1", "(W_motor_net - W_aero - W_struct - W_friction) / W_motor_net")
    floquet_modulus: Float[Array, "*batch"] = observable(
        "1", "largest Floquet multiplier modulus |rho| of the orbit (a perturbation shrinks by "
        "|rho| per period; >= 1 is flagged as not converged)")
    settling_periods: Float[Array, "*batch"] = observable(
        "1", "drive periods for a perturbation of the orbit to shrink 100-fold, "
        "ln 100 / -ln |rho|")
    converged: Bool[Array, "*batch"] = observable(
        "1", "steady-state solve converged", dtype=np.bool_)
    error_estimate: Float[Array, "*batch"] = observable(
        "1", "estimated relative error of the observables: max(|energy residual|, "
        "quadrature residual) at the resolution used (NaN where not computed)")
    steps: Int[Array, "*batch"] = observable(
        "1", "Runge-Kutta steps per half period the point was solved with", dtype=np.int32)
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
    result, _, _ = _solve(model, config)
    if throw:
        result = result.status.error_if(result, ~result.converged)
    return result


def _solve(model, config):
    """`(PointResult, SteadyState, substeps)`: the point at the resolution it was accepted at
    (`config.steps` steps of `substeps` substeps each)."""
    require_point(model)
    osc = model.canonical()
    ss = solve_canonical(osc, config, solve_drive=model.solve_drive)
    one = jnp.ones((), jnp.int32)
    if not refines(config):
        return _result(model, config, ss, period_observables(ss, config.steps), one), ss, one
    result, ss = _floor(model, config, osc, ss)
    return _refine(model, config, osc, ss, result)


def _floor(model, config, osc, ss):
    """`(PointResult, SteadyState)` of the floor solve `ss`, as the refinement starts from it.

    A point whose floor solve failed outright is measured on a benign stand-in (its values
    are discarded), so that the discarded branch stays finite and passes no NaN to the
    derivatives of the re-solved one."""
    one = jnp.ones((), jnp.int32)
    return _result(model, config, ss, period_observables(_benign(ss), config.steps), one), ss


def solve_gathered(model: AbstractSpringWing, config: SolverConfig = SolverConfig(), *,
                   group: int = 8) -> PointResult:
    """`jax.vmap(solve_point)` over a batch of points, with the refinement (docs/model.md
    §5.10) run only on the points that need it.

    Under `vmap`, `solve_point` re-solves a batch at the finest resolution any of its points
    needs (a point takes only its own substeps, but the batch waits for its slowest). Here the
    batch is solved at the floor, the points not accepted there are gathered in groups of
    `group` (fixed shapes: one compiled program), like with like by the substeps their first
    re-solve will take, and only those groups are refined, so that one pathological point costs
    its own group, not the batch. Each point's result is bitwise the
    one `jax.vmap(solve_point)` gives (`tests/test_accuracy.py`).

    **Arguments:** `model`, a model whose fields are 1-D arrays of one length (the batch);
    `config`; `group`, the points refined together (static).

    **Returns:** the `PointResult` of every point. Not for `jax.grad` (a `while_loop`).
    """
    if not refines(config):
        return jax.vmap(lambda m: solve_point(m, config))(model)
    if not isinstance(group, int) or group < 1:
        raise ValueError(f"group must be a positive integer, got {group!r}")

    def floor(m):
        require_point(m)
        osc = m.canonical()
        ss = solve_canonical(osc, config, solve_drive=m.solve_drive)
        result, ss = _floor(m, config, osc, ss)
        amplitude = result.wing_amplitude / m.angle_scale()
        one = jnp.ones((), jnp.int32)
        ok = (result.status == Status.converged) & _accurate(osc, config, result, amplitude, one)
        # The first re-solve's substeps, a guess of what a point costs (where the floor solve
        # failed, the rates alone at the harmonic balance's amplitude, as `_refine` starts).
        hb = harmonic_balance_start(osc, m.solve_drive)
        guess = jnp.abs(hb[1]) if not m.solve_drive else jnp.ones_like(hb[1])
        amplitude = jnp.where(jnp.isfinite(amplitude), amplitude, guess)
        return result, ss, ok, _substeps_needed(osc, config, result, amplitude, one)

    result, ss, ok, want = jax.vmap(floor)(model)
    need = ~ok
    n = need.shape[0]
    padded = -(-n // group) * group
    # The points that need a refinement first, by their first re-solve's substeps (a group of
    # like points wastes least), then the others.
    order = jnp.argsort(jnp.where(need, want, config.max_substeps + 1), stable=True)
    order = jnp.concatenate([order, jnp.full(padded - n, order[0])]).astype(jnp.int32)
    groups = ((jnp.sum(need.astype(jnp.int32)) + group - 1) // group).astype(jnp.int32)

    def refine(m, s, r):
        return _refine(m, config, m.canonical(), s, r)[0]

    def body(carry):
        k, out = carry
        idx = jax.lax.dynamic_slice(order, (k * group,), (group,))
        take = lambda a: a[idx]  # noqa: E731
        fine = jax.vmap(refine)(jax.tree.map(take, model), jax.tree.map(take, ss),
                                jax.tree.map(take, result))
        keep = need[idx]
        merged = jax.tree.map(
            lambda a, b: jnp.where(keep.reshape(keep.shape + (1,) * (a.ndim - 1)), a, b),
            fine, jax.tree.map(take, out))
        return k + 1, jax.tree.map(lambda o, v: o.at[idx].set(v), out, merged)

    _, out = jax.lax.while_loop(lambda c: c[0] < groups, body, (jnp.zeros((), jnp.int32),
                                                                 result))
    return out


def _benign(ss):
    """`ss` with a damped stand-in orbit where its solve is not finite."""
    x = jnp.stack([ss.phase_start, ss.angle_start, ss.oscillator.drive])
    bad = ~jnp.all(jnp.isfinite(x))
    o = ss.oscillator
    stand_in = (o.stiffness, o.loss, o.drag, o.drive, ss.phase_start, ss.angle_start)
    values = (1.0, 1.0, 0.1, 0.1, 0.0, 0.1)
    new = tuple(jnp.where(bad, v, jnp.asarray(a, float)) for a, v in zip(stand_in, values))
    if o.cubic is not None:
        ss = eqx.tree_at(lambda s: s.oscillator.cubic, ss, jnp.where(bad, 0.0, o.cubic))
    return eqx.tree_at(lambda s: (s.oscillator.stiffness, s.oscillator.loss, s.oscillator.drag,
                                  s.oscillator.drive, s.phase_start, s.angle_start), ss, new)


# The smallest `direction * p' / max |p'|` at the nodes of a half period accepted as travel in
# one direction: the end nodes are reversals, where `p'` is zero to the solve's tolerance.
_TRAVEL_TOL = -1e-6

# The a priori resolution rule (docs/model.md §5.10): a step `h` (drive-phase units) may be at
# most `_STEP_RATE / rate` for the point's fastest rate `max(gamma K, 2 c A, 2 sqrt(K))`.
_STEP_RATE = 1.5


def _fastest_rate(osc, amplitude):
    """The point's fastest rate per unit drive phase: structural damping `gamma K`, the drag's
    linearisation `2 c A` at the orbit's amplitude `A`, and twice the spring's `sqrt(K)` (an
    oscillation must be resolved, not only kept stable). A Coulomb friction adds none: on each
    half period it is a constant torque, whose linearisation is zero (docs/model.md §5.10). A
    cubic spring's rate is that of its slope at the largest deflection. A stretch-activation
    feedback adds the filter's rates `a3 + a4` and stiffens the spring by at most
    `G a3 a4 / (a3 + a4)` (docs/model.md §5.13)."""
    rate = jnp.maximum(jnp.maximum(osc.loss * osc.stiffness, 2 * osc.drag * amplitude),
                       2 * jnp.sqrt(osc.stiffness))
    if osc.cubic is not None:
        # A cubic spring's stiffest slope `|K + 3 K3 d^2|` at the largest deflection, at most
        # `A + D` (series) or `A` (parallel).
        d = amplitude + osc.drive if osc.series else amplitude
        rate = jnp.maximum(rate, 2 * jnp.sqrt(jnp.abs(osc.stiffness + 3 * osc.cubic * d**2)))
    if osc.feedback is not None:
        fb = osc.feedback
        stiffest = osc.stiffness + fb.gain * fb.rise * fb.decay / (fb.rise + fb.decay)
        rate = jnp.maximum(rate, jnp.maximum(fb.rise + fb.decay, 2 * jnp.sqrt(stiffest)))
    return rate


def _substeps_needed(osc, config, result, amplitude, substeps):
    """The substeps a point needs after a solve at `substeps`: from its time scales and, where
    its estimate is finite, from the estimate (an error of order `h^6` or better, the
    rectified work's interpolant; twice that for safety); at least twice as many as now."""
    step = np.pi / config.steps
    # a quarter more than the rule asks: the amplitude is only estimated before the solve
    by_rate = jnp.ceil(1.25 * step * _fastest_rate(osc, amplitude) / _STEP_RATE)
    est = result.error_estimate
    now = substeps.astype(est.dtype)
    ratio = jnp.where(jnp.isfinite(est), est / config.accuracy, 1.0)
    by_estimate = jnp.ceil(now * 2 * jnp.maximum(ratio, 1.0) ** (1 / 6))
    wanted = jnp.maximum(jnp.maximum(by_rate, by_estimate), 2 * now)
    return jnp.minimum(wanted, float(config.max_substeps)).astype(jnp.int32)


def _accurate(osc, config, result, amplitude, substeps):
    """Whether a solve at `substeps` meets the resolution rule and the accuracy."""
    step = np.pi / (config.steps * substeps.astype(amplitude.dtype))
    fast_ok = step * _fastest_rate(osc, amplitude) <= _STEP_RATE
    return fast_ok & (result.error_estimate <= config.accuracy)


def _refine(model, config, osc, ss, result):
    """Re-solve, at a finer resolution, the points whose time scales or error estimate ask for
    it, up to `config.refinements` times; a point still short of the accuracy at the finest
    resolution is flagged `inaccurate` (NaN observables). A batch in which no point needs a
    refinement skips it (`batch_max`): the points that are comfortable pay nothing.

    **Returns:** `(result, steady_state, substeps)` of each point as accepted or flagged.
    """
    solve_drive = model.solve_drive
    hb = harmonic_balance_start(osc, solve_drive)
    hb_amp = jnp.abs(hb[1]) if not solve_drive else jnp.ones_like(hb[1])

    def unknowns(s):
        return jnp.stack([s.phase_start, s.angle_start]
                         + ([s.oscillator.drive] if solve_drive else []))

    def amplitude_of(r):
        a = r.wing_amplitude / model.angle_scale()
        return jax.lax.stop_gradient(jnp.where(jnp.isfinite(a), a, hb_amp))

    def ok_of(r, sub):
        return (r.status == Status.converged) & _accurate(osc, config, r, amplitude_of(r), sub)

    sub = jnp.ones((), jnp.int32)
    ok = ok_of(result, sub)
    # Each re-solve starts from the last finite root; where the solve failed outright, from
    # the harmonic balance (and its estimate says nothing: the rates alone set the resolution).
    x = unknowns(ss)
    x = jnp.where(jnp.all(jnp.isfinite(x)) & (result.status == Status.converged), x, hb)

    def round_(_, carry):
        raw, ss, x, sub, ok = carry
        want = jnp.where(ok, sub, _substeps_needed(osc, config, raw, amplitude_of(raw), sub))
        need = ~ok & (want > sub)
        if osc.friction is not None:
            # Sticking is a property of the motion, not of the resolution: a finer solve would
            # find the same one-reversal orbit and lose the node check that flagged it.
            need = need & (raw.status != Status.sticking)

        # Rematerialised in reverse mode: a `cond` keeps the residuals of both branches, so the
        # refined solve's would be allocated (at `max_substeps`) even where it is skipped.
        @jax.checkpoint
        def resolve():
            fine = solve_canonical_refined(osc, config, want, x, solve_drive=solve_drive)
            res = Refined(substeps=want, steps=config.steps, max_substeps=config.max_substeps)
            return _result(model, config, fine, period_observables(fine, res), want), fine

        new, fine = jax.lax.cond(batch_max(need.astype(jnp.int32)) > 0, resolve,
                                 lambda: (raw, ss))
        pick = lambda a, b: jnp.where(need, a, b)  # noqa: E731
        raw, ss = jax.tree.map(pick, new, raw), jax.tree.map(pick, fine, ss)
        xf = unknowns(fine)
        x = jnp.where(need & jnp.all(jnp.isfinite(xf)), xf, x)
        sub = jnp.where(need, want, sub)
        return raw, ss, x, sub, ok | (need & ok_of(raw, sub))

    raw, ss, _, sub, ok = jax.lax.fori_loop(0, config.refinements, round_,
                                            (result, ss, x, sub, ok))
    flag = (raw.status == Status.converged) & ~ok
    status = Status.where(flag, Status.inaccurate, raw.status)
    converged = status == Status.converged
    result = eqx.tree_at(
        lambda r: (r.status, r.converged) + tuple(getattr(r, k) for k in _OBSERVED), raw,
        (status, converged) + tuple(jnp.where(converged, getattr(raw, k), jnp.nan)
                                    for k in _OBSERVED))
    ss = eqx.tree_at(lambda s: s.status, ss, Status.where(flag, Status.inaccurate, ss.status))
    return result, ss, sub


def _result(model, config, ss, obs, substeps):
    """The `PointResult` of a solve `ss` and its observables `obs` at `substeps` substeps."""
    osc = ss.oscillator
    scale = model.angle_scale()
    work = model.work_scale()
    nan = jnp.full_like(obs.amplitude, jnp.nan)
    modulus = floquet_modulus(obs.half_jacobian)
    status = Status.where((ss.status == Status.converged) & ~(modulus < 1), Status.unstable,
                          ss.status)
    if obs.min_travel is not None:
        # A velocity reversal inside the half period: the constant friction direction the orbit
        # was integrated with is wrong there (docs/model.md §5.11).
        status = Status.where((status == Status.converged) & ~(obs.min_travel > _TRAVEL_TOL),
                              Status.sticking, status)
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
        work_friction=(jnp.zeros_like(obs.amplitude) if obs.work_friction is None
                       else work * obs.work_friction),
        energy_residual=obs.energy_residual,
        floquet_modulus=modulus,
        settling_periods=settling_periods(modulus),
    )
    values = {k: jnp.where(converged, v, jnp.nan) for k, v in values.items()}
    return PointResult(
        **values,
        error_estimate=jnp.where(ss.status == Status.converged, obs.error_estimate, jnp.nan),
        steps=config.steps * substeps,
        converged=converged,
        residual=ss.residual,
        iterations=ss.iterations,
        status=status,
    )


# The observables a point that is not converged reports as NaN.
_OBSERVED = ("wing_amplitude", "phase", "gain", "efficiency", "weis_fogh", "reduced_stiffness",
             "forcing_amplitude", "work_aero", "work_structural", "work_motor_net",
             "work_motor_positive", "work_friction", "energy_residual", "floquet_modulus",
             "settling_periods")


def point_timeseries(model: AbstractSpringWing,
                     config: SolverConfig = SolverConfig()) -> dict[str, Float[Array, " nodes"]]:
    """The steady period of one operating point as time series, in the model's units.

    **Returns:** a dict: `time` (s; drive-phase `tau` for non-dimensional points), `angle` (rad),
    `velocity`, `acceleration`, torques `aero`, `inertial`, `elastic`, `structural`, `motor`
    (and `friction`, the Coulomb torque `f sign(th')`, for a model with friction)
    (N m for dimensional points, in units of `I w^2 th0` otherwise), `motor_power`.
    """
    _, ss, substeps = _solve(model, config)
    ts = period_timeseries(ss, config.steps)
    if refines(config):
        res = Refined(substeps=substeps, steps=config.steps, max_substeps=config.max_substeps)
        fine = jax.lax.cond(batch_max(substeps) > 1, lambda: period_timeseries(ss, res),
                            lambda: ts)
        ts = jax.tree.map(lambda a, b: jnp.where(substeps > 1, a, b), fine, ts)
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
    for name in ("aero", "inertial", "elastic", "structural", "motor", "friction"):
        if name in ts:
            out[name] = ts[name] * torque_unit
    return jax.tree.map(lambda x: jnp.where(ss.converged, x, jnp.nan), out)


@jit_twin
def solve_point_jit(model, config=SolverConfig(), *, throw=False):
    """`solve_point` compiled by `jit_twin` (`equinox.filter_jit`, the model's Python numbers
    traced): once per model class, shape and configuration."""
    return solve_point(model, config, throw=throw)
