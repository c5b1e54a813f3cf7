"""Self-excited and blended flight: one model with the stretch-activation drive in, its orbit
and every observable out (docs/model.md §2.7, §4.7, §5.13).

A `ParallelSpringWing` with a `stretch_activation` and a `sync_fraction` `K_r`:

- `K_r = 0`: the asynchronous drive alone. The rest state is stable below the onset time to
  peak (`quiescent`); above it the wing oscillates by itself on a limit cycle whose frequency
  emerges (`self_excited`), solved by the autonomous shooting (`_autonomous.solve_autonomous`).
- `0 < K_r <= 1`: the orbit locked to the synchronous drive (forced shooting with the filter
  states, `_autonomous.solve_forced`). Stable: `entrained`. Where it is unstable or not found,
  the motion is not locked to the drive: `unlocked` (`self_excited_regime` in `_regime.py`
  then classifies the point from a transient and gives its dominant frequency).

Each orbit is solved at the floor resolution first and re-solved finer where the resolution
rule or the error estimate asks for it, up to `SolverConfig.refinements` times; a point still
short of `accuracy` is flagged `inaccurate` (docs/model.md §5.10), as `solve_point` does.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Complex, Float, Int

from ._autonomous import autonomous_start, forced_start, solve_autonomous, solve_forced
from ._filtered_observables import filtered_observables, floquet_modulus, multipliers
from ._floquet import settling_periods
from ._integrate import Refined, batch_max
from ._observable import observable
from ._onset import onset_time_to_peak
from ._point import _accurate, _substeps_needed
from ._steady import SolverConfig, Status, refines
from ._twins import jit_twin
from .models import ParallelSpringWing
from .models._base import ParameterError, require_point


class Regime(eqx.Enumeration):
    """How the wing moves under the blended drive (docs/model.md §4.7)."""

    quiescent = "no oscillation: the rest state is stable (K_r = 0, below the onset)"
    self_excited = "a limit cycle of the asynchronous drive alone (K_r = 0), at its own frequency"
    entrained = "locked to the synchronous drive: a stable orbit at the drive's period"
    unlocked = ("not locked to the drive: no stable orbit at its period (quasi-periodic, locked "
                "at another frequency ratio, or irregular)")


class SelfExcitedResult(eqx.Module):
    """The motion of one model with the stretch-activation drive (docs/model.md §4.7).

    On an orbit (`self_excited`, `entrained`) every quantity is that of the exact periodic
    orbit over one of its periods. A `quiescent` point reports zero amplitude, power and works
    (NaN wingbeat frequency). An `unlocked` point reports, from `solve_self_excited`, NaN
    observables; `self_excited_regime` fills its frequency, amplitude and spread from a
    transient. Each field's unit and description are its `observable(...)` metadata.
    """

    regime: Regime = observable("1", "regime of the motion: 0 quiescent, 1 self_excited, "
                                "2 entrained, 3 unlocked (a `Regime` item)", dtype=np.int32)
    wingbeat_frequency: Float[Array, "*batch"] = observable(
        "Hz", "wingbeat frequency: the emergent (self-excited), the drive's (entrained) or the "
        "dominant one of a transient (unlocked)")
    frequency_ratio: Float[Array, "*batch"] = observable(
        "1", "wingbeat frequency over the synchronous drive's, f / f_s")
    wing_amplitude: Float[Array, "*batch"] = observable(
        "rad", "first-harmonic wing amplitude th0 (an unlocked point: the mean stroke amplitude "
        "of the transient's cycles)")
    amplitude_spread: Float[Array, "*batch"] = observable(
        "1", "(max - min) / mean of the cycles' stroke amplitudes (0 on an orbit)")
    phase: Float[Array, "*batch"] = observable(
        "rad", "phase of th ~ th0 sin(w t + psi) relative to the synchronous torque (entrained; "
        "NaN otherwise), in (-pi, pi]")
    muscle_torque: Float[Array, "*batch"] = observable(
        "N m", "first-harmonic amplitude of the muscle torque K_r T0 sin(w_s t) - (1 - K_r) g z")
    muscle_phase: Float[Array, "*batch"] = observable(
        "rad", "phase of the muscle torque's first harmonic relative to the wing angle's "
        "(positive: the torque leads), in (-pi, pi]")
    mean_power: Float[Array, "*batch"] = observable(
        "W", "mean muscle power: the muscle torque times the wing velocity, averaged over the "
        "orbit")
    efficiency: Float[Array, "*batch"] = observable(
        "1", "dynamic efficiency W_aero / W_muscle+ (rectified muscle power)")
    weis_fogh: Float[Array, "*batch"] = observable(
        "1", "Weis-Fogh number N = I / (Gamma th0) at the orbit's amplitude")
    reduced_stiffness: Float[Array, "*batch"] = observable(
        "1", "K_hat = k / (I w^2) at the orbit's frequency")
    work_aero: Float[Array, "*batch"] = observable("J", "aerodynamic work per period")
    work_structural: Float[Array, "*batch"] = observable(
        "J", "structural (hysteretic) work per period")
    work_motor_net: Float[Array, "*batch"] = observable("J", "net muscle work per period")
    work_motor_positive: Float[Array, "*batch"] = observable(
        "J", "rectified positive muscle work per period")
    energy_residual: Float[Array, "*batch"] = observable(
        "1", "(W_muscle_net - W_aero - W_struct) / W_muscle_net")
    floquet_modulus: Float[Array, "*batch"] = observable(
        "1", "largest modulus of the orbit's Floquet multipliers, the trivial one (1, along "
        "the flow of an autonomous orbit) excluded; >= 1 is flagged unstable")
    trivial_multiplier: Float[Array, "*batch"] = observable(
        "1", "|rho - 1| of the trivial Floquet multiplier of an autonomous orbit (a check: "
        "zero on an exact orbit; NaN for a forced one)")
    settling_periods: Float[Array, "*batch"] = observable(
        "1", "periods for a perturbation of the orbit to shrink 100-fold, ln 100 / -ln |rho|")
    onset_time_to_peak: Float[Array, "*batch"] = observable(
        "s", "time to peak above which the rest state of the asynchronous drive (gain "
        "(1 - K_r) g) self-excites: the Hopf point of the linearisation (NaN: none)")
    converged: Bool[Array, "*batch"] = observable(
        "1", "the motion was resolved: an orbit solved to the accuracy, or a stable rest state",
        dtype=np.bool_)
    error_estimate: Float[Array, "*batch"] = observable(
        "1", "estimated relative error of the orbit's observables (PointResult.error_estimate)")
    steps: Int[Array, "*batch"] = observable(
        "1", "Runge-Kutta steps per half period the orbit was solved with", dtype=np.int32)
    residual: Float[Array, "*batch"] = observable(
        "1", "periodicity residual of the shooting solve (relative to the start angle)")
    iterations: Int[Array, "*batch"] = observable(
        "1", "quasi-Newton (Broyden) iterations of the shooting solve", dtype=np.int32)
    status: Status = observable("1", "outcome of the orbit's solve (a `Status` item)",
                                dtype=np.int32, sweep=False)
    floquet_multipliers: Complex[Array, "*batch 4"] = observable(
        "1", "the orbit's Floquet multipliers by decreasing modulus (an autonomous orbit's "
        "trivial one excluded: its slot NaN)", dtype=np.complex128, sweep=False)


REGIMES = tuple(Regime._name_to_item)
"""The regimes' names in the order of their integer codes."""


def regime_name(regime):
    """The name of a regime (`"quiescent"`, `"self_excited"`, `"entrained"`, `"unlocked"`) from a
    `Regime` item or its integer code (as sweeps store it): a `str` for one point, a NumPy
    array of names of the batch's shape for a batch."""
    code = np.asarray(regime._value if hasattr(regime, "_enumeration") else regime)
    if code.ndim == 0:
        return REGIMES[int(code)]
    return np.asarray(REGIMES)[code]


# The observables that are NaN on a point that is not resolved (zero where quiescent).
_MOTION = ("wingbeat_frequency", "frequency_ratio", "wing_amplitude", "amplitude_spread",
           "phase", "muscle_torque", "muscle_phase", "mean_power", "efficiency", "weis_fogh",
           "reduced_stiffness", "work_aero", "work_structural", "work_motor_net",
           "work_motor_positive", "energy_residual", "floquet_modulus", "trivial_multiplier",
           "settling_periods")
_AT_REST = {"wing_amplitude": 0.0, "amplitude_spread": 0.0, "muscle_torque": 0.0,
            "mean_power": 0.0, "work_aero": 0.0, "work_structural": 0.0,
            "work_motor_net": 0.0, "work_motor_positive": 0.0}


def _require(model):
    if not isinstance(model, ParallelSpringWing) or model.stretch_activation is None:
        raise ParameterError("stretch_activation", "is required: solve_self_excited takes a "
                                                   "ParallelSpringWing with a StretchActivation")
    require_point(model, feedback=True)


def _resolve(osc, config, autonomous):
    """The orbit of `osc` at the resolution it is accepted at: `(orbit, observables, substeps,
    accurate)`, re-solved finer where the rule or the estimate asks (as `_point._refine`)."""
    if autonomous:
        start = autonomous_start(osc)[1]

        def solve(substeps, x0):
            return solve_autonomous(osc, config, substeps=substeps, x0=x0)
    else:
        start = forced_start(osc)

        def solve(substeps, x0):
            return solve_forced(osc, config, substeps=substeps, x0=x0)

    orbit = solve(None, None)
    obs = filtered_observables(orbit, config.steps)
    sub = jnp.ones((), jnp.int32)

    def amplitude_of(obs):
        a = jax.lax.stop_gradient(obs.amplitude)
        return jnp.where(jnp.isfinite(a), a, 1.0)

    def rule_oscillator(orbit):
        # the orbit's clock where it is finite, else the start's (a failed solve)
        fine = jnp.isfinite(orbit.unknowns[-1] if autonomous else 1.0)
        ref = autonomous_start(osc)[0][0] if autonomous else osc
        return jax.tree.map(lambda a, b: jnp.where(fine, a, b),
                            jax.lax.stop_gradient(orbit.oscillator), ref)

    def ok_of(orbit, obs, sub):
        return (orbit.status == Status.converged) & _accurate(
            rule_oscillator(orbit), config, obs, amplitude_of(obs), sub)

    ok = ok_of(orbit, obs, sub)
    if not refines(config):
        return orbit, obs, sub, ok
    for _ in range(config.refinements):
        want = jnp.where(ok, sub, _substeps_needed(rule_oscillator(orbit), config, obs,
                                                   amplitude_of(obs), sub))
        need = ~ok & (want > sub) & (orbit.status != Status.quiescent)
        good = (orbit.status == Status.converged) & jnp.all(jnp.isfinite(orbit.unknowns))
        x0 = jnp.where(good, orbit.unknowns, start)

        @jax.checkpoint
        def resolve(want=want, x0=x0):
            fine = solve(want, x0)
            res = Refined(substeps=want, steps=config.steps, max_substeps=config.max_substeps)
            return fine, filtered_observables(fine, res)

        new_orbit, new_obs = jax.lax.cond(batch_max(need.astype(jnp.int32)) > 0, resolve,
                                          lambda: (orbit, obs))
        pick = lambda a, b: jnp.where(need, a, b)  # noqa: E731
        orbit = jax.tree.map(pick, new_orbit, orbit)
        obs = jax.tree.map(pick, new_obs, obs)
        sub = jnp.where(need, want, sub)
        ok = ok | (need & ok_of(orbit, obs, sub))
    return orbit, obs, sub, ok


def _orbit_values(model, config, autonomous):
    """The dimensional observables of the autonomous (`K_r = 0`) or the forced orbit."""
    if autonomous:
        osc = model.canonical_autonomous()
        clock, unit = model.natural_omega, jnp.ones_like(model.natural_omega)
    else:
        osc = model.canonical_blended()
        clock, unit = model.omega, model.angle_scale()
    orbit, obs, sub, ok = _resolve(osc, config, autonomous)
    w = clock * orbit.frequency
    s = unit * orbit.scale
    work = model.inertia * w**2 * s**2
    amplitude = s * obs.amplitude
    rho, trivial = multipliers(obs.half_jacobian, autonomous)
    modulus = floquet_modulus(rho)
    status = orbit.status
    status = Status.where((status == Status.converged) & ~(modulus < 1), Status.unstable, status)
    status = Status.where((status == Status.converged) & ~ok, Status.inaccurate, status)
    nan = jnp.full_like(amplitude, jnp.nan)
    f = w / (2 * jnp.pi)
    values = dict(
        wingbeat_frequency=f,
        frequency_ratio=f / model.frequency,
        wing_amplitude=amplitude,
        amplitude_spread=jnp.zeros_like(amplitude),
        phase=nan if autonomous else obs.phase,
        muscle_torque=model.inertia * w**2 * s * obs.torque_amplitude,
        muscle_phase=obs.torque_phase,
        mean_power=work * obs.work_motor_net * f,
        efficiency=obs.efficiency,
        weis_fogh=model.inertia / (model.drag * amplitude),
        reduced_stiffness=model.stiffness / (model.inertia * w**2),
        work_aero=work * obs.work_aero,
        work_structural=work * obs.work_structural,
        work_motor_net=work * obs.work_motor_net,
        work_motor_positive=work * obs.work_motor_positive,
        energy_residual=obs.energy_residual,
        floquet_modulus=modulus,
        trivial_multiplier=jnp.abs(trivial - jnp.ones_like(trivial)) if autonomous else nan,
        settling_periods=settling_periods(modulus),
    )
    diagnostics = dict(error_estimate=jnp.where(orbit.status == Status.converged,
                                                obs.error_estimate, jnp.nan),
                       steps=config.steps * sub, residual=orbit.residual,
                       iterations=orbit.iterations, multipliers=rho)
    return values, diagnostics, status


def _skipped(fn):
    """NaN (or -1) stand-ins shaped like `fn()`'s outputs: the branch no point of a batch
    takes."""
    def fill(x):
        if jnp.issubdtype(x.dtype, jnp.inexact):
            return jnp.full(x.shape, jnp.nan, x.dtype)
        return jnp.full(x.shape, -1, x.dtype)
    return lambda: jax.tree.map(fill, jax.eval_shape(fn))


BRANCHES = (None, "autonomous", "forced")


def solve_self_excited(model: ParallelSpringWing, config: SolverConfig = SolverConfig(), *,
                       branch: str | None = None) -> SelfExcitedResult:
    """The motion of a `ParallelSpringWing` with a `stretch_activation`, on its exact periodic
    orbit (docs/model.md §4.7, §5.13).

    **Arguments:**

    - `model`: the model of scalars (`jax.vmap` for batches); its `sync_fraction` `K_r`
      (default 0) blends the synchronous sine (`torque_amplitude` at `frequency`) with the
      feedback.
    - `config`: a `SolverConfig`.
    - `branch` (static): `None` (default) decides between the autonomous (`K_r = 0`) and the
      forced orbit at run time, point by point (a batch solves only the branches its points
      need); `"autonomous"` or `"forced"` traces that one alone (for a caller that knows
      `K_r`: the program is then half as large), the other points flagged `non_finite`.

    **Returns:** a `SelfExcitedResult`. At `K_r = 0`: the self-excited limit cycle (its
    emergent frequency, amplitude, muscle power, ...) or `quiescent`; at `K_r > 0`: the orbit
    locked to the drive, `entrained` where it is stable, else `unlocked` with NaN observables
    (`self_excited_regime` classifies those from a transient). Differentiable with `jax.grad`
    (implicit-function theorem at the orbit). Never raises for a point that fails: `status`.
    """
    _require(model)
    if branch not in BRANCHES:
        raise ValueError(f"branch must be one of {BRANCHES}, got {branch!r}")
    kr = model.blend
    autonomous = kr == 0

    def solve(flag):
        def run():
            return _orbit_values(model, config, flag)
        if branch is not None:
            if (branch == "autonomous") != flag:
                def none():
                    values, diag, _ = _skipped(run)()
                    return values, diag, Status.where(True, Status.non_finite,
                                                      Status.non_finite)
                return none()
            return run()
        take = autonomous if flag else ~autonomous
        return jax.lax.cond(batch_max(take.astype(jnp.int32)) > 0, run, _skipped(run))

    a_values, a_diag, a_status = solve(True)
    f_values, f_diag, f_status = solve(False)
    pick = lambda a, b: jnp.where(autonomous, a, b)  # noqa: E731
    values = {k: pick(a_values[k], f_values[k]) for k in a_values}
    diag = {k: pick(a_diag[k], f_diag[k]) for k in a_diag}
    status = Status.where(autonomous, a_status, f_status)
    quiet = status == Status.quiescent
    resolved = (status == Status.converged) | quiet
    for name in _MOTION:
        rest = _AT_REST.get(name, jnp.nan)
        values[name] = jnp.where(status == Status.converged, values[name],
                                 jnp.where(quiet, rest, jnp.nan))
    regime = Regime.where(
        autonomous, Regime.where(quiet, Regime.quiescent, Regime.self_excited),
        # a stable orbit at the drive period, solved to the accuracy or not (`inaccurate` is
        # the resolution's failure, not the motion's)
        Regime.where((status == Status.converged) | (status == Status.inaccurate),
                     Regime.entrained, Regime.unlocked))
    multipliers_ = jnp.where(status == Status.converged, diag.pop("multipliers"), jnp.nan)
    return SelfExcitedResult(regime=regime, **values,
                             onset_time_to_peak=onset_time_to_peak(model),
                             converged=resolved, status=status, floquet_multipliers=multipliers_,
                             **diag)


@jit_twin
def solve_self_excited_jit(model, config=SolverConfig(), *, branch=None):
    """`solve_self_excited` compiled by `jit_twin` (the model's Python numbers traced)."""
    return solve_self_excited(model, config, branch=branch)


def solve_self_excited_gathered(model: ParallelSpringWing,
                                config: SolverConfig = SolverConfig(), *,
                                group: int = 8) -> SelfExcitedResult:
    """`jax.vmap(solve_self_excited)` over a batch, with the refinement (docs/model.md §5.10)
    run only on the points that need it, as `solve_gathered` does for `solve_point`: the batch
    is solved at the floor (`refinements=0`), the points flagged `inaccurate` there are gathered
    in groups of `group` (fixed shapes: one compiled program) and re-solved with `config`'s
    refinements, so that the fast filters of a few points (a short time to peak) do not refine
    the whole batch. Each point's result is the one `solve_self_excited(point, config)` gives.

    **Arguments:** `model`, a model whose fields are 1-D arrays of one length; `config`;
    `group` (static). Not for `jax.grad` (a `while_loop`)."""
    if not refines(config):
        return jax.vmap(lambda m: solve_self_excited(m, config))(model)
    if not isinstance(group, int) or group < 1:
        raise ValueError(f"group must be a positive integer, got {group!r}")
    import dataclasses

    floor = dataclasses.replace(config, refinements=0)
    result = jax.vmap(lambda m: solve_self_excited(m, floor))(model)
    need = result.status == Status.inaccurate
    n = need.shape[0]
    padded = -(-n // group) * group
    order = jnp.argsort(jnp.where(need, 0, 1), stable=True)
    order = jnp.concatenate([order, jnp.full(padded - n, order[0])]).astype(jnp.int32)
    groups = ((jnp.sum(need.astype(jnp.int32)) + group - 1) // group).astype(jnp.int32)

    def body(carry):
        k, out = carry
        idx = jax.lax.dynamic_slice(order, (k * group,), (group,))
        take = lambda a: a[idx]  # noqa: E731
        fine = jax.vmap(lambda m: solve_self_excited(m, config))(jax.tree.map(take, model))
        keep = need[idx]
        merged = jax.tree.map(
            lambda a, b: jnp.where(keep.reshape(keep.shape + (1,) * (a.ndim - 1)), a, b),
            fine, jax.tree.map(take, out))
        return k + 1, jax.tree.map(lambda o, v: o.at[idx].set(v), out, merged)

    _, out = jax.lax.while_loop(lambda c: c[0] < groups, body, (jnp.zeros((), jnp.int32),
                                                                 result))
    return out
