"""Frequency-response continuation: whole branches of periodic orbits, with their folds.

With a cubic spring (docs/model.md §2.6) the steady response of a drive frequency need not be
unique: past a critical drive the response curve folds over, with two stable orbits and an
unstable one between them. `response_curve` follows the curve through its folds by
pseudo-arclength continuation of the half-period shooting residual (M14) with the parameter as
one more unknown (docs/model.md §5.12):

- unknowns `y = (tau0, p0, u)`, `u = (lambda - lambda_0) / |lambda_1 - lambda_0|` the scaled
  parameter; the residual `r(tau0, p0; lambda)` of `_residual.residual` on the model at
  `lambda`;
- tangent: the null vector of `[dr/dx | dr/du]` (two rows, three columns: their cross
  product), oriented along the previous one; the Jacobians are the engine's exact ones
  (`_residual.residual_jacobians`: by the unknowns and by the oscillator's fields, chained to
  the model parameter by forward mode through `model.canonical()`);
- predictor `y + ds t`, corrector Newton on `(r, t . (y - y_pred))` (the bordered system);
- step length adapted to the corrector's iterations and to the turn of the tangent.

Events along the branch are located on the same corrector: folds (turning points of the
parameter, where the tangent's parameter component changes sign and an eigenvalue of the
symmetric half map `H(y) = -Phi(y)` passes +1) by regula falsi on that component, to 1e-8 or
better in the parameter; symmetry-breaking points (an eigenvalue of `H` passing -1) by regula
falsi on `det(I + DH)`. A damped orbit has `det DH^2 < 1` (Liouville, (M27)), so a complex
pair cannot leave the unit circle: stability changes only at those two kinds of events.

Resolution. The branch is integrated at one fixed resolution (steps per half period), so that
the points are samples of one smooth curve and its events are located on it. By default it is
the floor `SolverConfig.steps`, unless a point of the branch fails the engine's per-point rule
there (its rate or its error estimate, docs/model.md §5.10): then the whole branch is
continued again at the finest resolution that rule asks for over the span (a power of two
times the floor, at most `steps * max_substeps`). `ContinuationConfig(steps=...)` fixes it
instead. Every point reports its own `error_estimate` and whether the rule accepts it
(`accurate`).
"""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float

from ._floquet import half_period_jacobian
from ._observables import period_observables
from ._point import _STEP_RATE, _fastest_rate
from ._residual import present_fields, residual, residual_jacobians
from ._resonance import BranchResonance
from ._steady import SolverConfig, Status, SteadyState, harmonic_balance_start
from .models import ParallelSpringWing, SeriesSpringWing
from .models._base import require_point


class ContinuationConfig(eqx.Module):
    """Settings of `response_curve`.

    **Fields** (all static):

    - `steps`: Runge-Kutta steps per half period for the whole branch, or `None` (default):
      the floor `solver.steps`, refined for the branch where its points ask for it (module
      docstring).
    - `initial_step`, `min_step`, `max_step`: arclength steps, in the scaled unknowns
      `(tau0, p0, u)` (`u` the parameter over the span's length).
    - `max_points`: the most points of a branch (a longer one is reported incomplete).
    - `newton_tol`: the corrector stops when every component of its step is below this.
    - `newton_iterations`: the corrector's iteration cap.
    - `max_turn`: the largest angle (rad) between successive tangents; a step that turns more
      is retried shorter.
    - `event_tol`: the events' tolerance in arclength (their parameter is then far inside
      1e-8: a fold's parameter is quadratic in its arclength).
    """

    steps: int | None = eqx.field(static=True, default=None)
    initial_step: float = eqx.field(static=True, default=0.01)
    min_step: float = eqx.field(static=True, default=1e-7)
    max_step: float = eqx.field(static=True, default=0.05)
    max_points: int = eqx.field(static=True, default=4000)
    newton_tol: float = eqx.field(static=True, default=1e-11)
    newton_iterations: int = eqx.field(static=True, default=12)
    max_turn: float = eqx.field(static=True, default=0.2)
    event_tol: float = eqx.field(static=True, default=1e-12)

    def __check_init__(self):
        if self.steps is not None and not (isinstance(self.steps, int) and self.steps >= 4):
            raise ValueError(f"config.steps must be None or an integer >= 4, got {self.steps!r}")
        if not 0 < self.min_step <= self.initial_step <= self.max_step:
            raise ValueError("config: need 0 < min_step <= initial_step <= max_step, got "
                             f"{self.min_step!r}, {self.initial_step!r}, {self.max_step!r}")
        if not (isinstance(self.max_points, int) and self.max_points >= 2):
            raise ValueError(f"config.max_points must be an integer >= 2, got "
                             f"{self.max_points!r}")


class Event(eqx.Module):
    """One located event of a branch.

    **Fields:** `kind` (static: `"fold"` or `"symmetry_breaking"`; `"peak"` for the peak of
    `branch_resonance`); `turning` (static, folds:
    `"max"` where the parameter is largest, so a quasi-static sweep up jumps there, `"min"`
    where a sweep down does; `""` otherwise); `jump` (static, folds: `"up"` or `"down"`, the
    amplitude's jump of the sweep that leaves the branch there; `""` where no stable orbit of
    the branch is there to land on); `parameter`, `amplitude` (wing amplitude, rad), `gain`
    (series; NaN for parallel), `arclength`; `eigenvalue`: the half map's eigenvalue nearest
    +1 (fold) or -1 (symmetry breaking) there; `phase_start`, `angle_start`: the orbit's
    shooting unknowns there (canonical, as `Branch`'s).
    """

    parameter: jnp.ndarray
    amplitude: jnp.ndarray
    gain: jnp.ndarray
    arclength: jnp.ndarray
    eigenvalue: jnp.ndarray
    phase_start: jnp.ndarray
    angle_start: jnp.ndarray
    kind: str = eqx.field(static=True)
    turning: str = eqx.field(static=True, default="")
    jump: str = eqx.field(static=True, default="")


class Branch(eqx.Module):
    """A branch of periodic orbits, as returned by `response_curve` (arrays along the
    arclength, model units; see `Branch.to_dataset` for units and descriptions).

    **Fields:** `parameter` (the continuation parameter's name, static), `arclength`,
    `value` (the parameter), `wing_amplitude`, `phase`, `gain` (NaN for parallel),
    `efficiency`, `work_aero`, `work_structural`, `work_motor_net`, `work_motor_positive`,
    `half_map_eigenvalues` (complex, `(n, 2)`: eigenvalues of `DH`, `H = -Phi` the symmetric
    half map, with their signs), `floquet_multipliers` (complex, `(n, 2)`: their squares),
    `stable` (both inside the unit circle), `error_estimate`, `accurate` (the engine's rule of
    docs/model.md §5.10 accepts the point), `residual` (shooting residual), `phase_start`,
    `angle_start` (the orbit's reversal, canonical); `steps` (the resolution, static);
    `span` (static: the parameter's span); `complete` (the branch reached the span's end);
    `events` (a tuple of `Event`s, in arclength order).
    """

    parameter: str = eqx.field(static=True)
    arclength: Float[Array, " n"]
    value: Float[Array, " n"]
    wing_amplitude: Float[Array, " n"]
    phase: Float[Array, " n"]
    gain: Float[Array, " n"]
    efficiency: Float[Array, " n"]
    work_aero: Float[Array, " n"]
    work_structural: Float[Array, " n"]
    work_motor_net: Float[Array, " n"]
    work_motor_positive: Float[Array, " n"]
    half_map_eigenvalues: Array
    floquet_multipliers: Array
    stable: Bool[Array, " n"]
    error_estimate: Float[Array, " n"]
    accurate: Bool[Array, " n"]
    residual: Float[Array, " n"]
    phase_start: Float[Array, " n"]
    angle_start: Float[Array, " n"]
    steps: int = eqx.field(static=True)
    span: tuple = eqx.field(static=True)
    complete: bool = eqx.field(static=True)
    events: tuple = ()

    @property
    def folds(self):
        """The folds, in arclength order."""
        return tuple(e for e in self.events if e.kind == "fold")

    @property
    def jump_up(self):
        """The parameter of the fold a quasi-static sweep jumps UP in amplitude at (NaN if
        none)."""
        return _jump(self, "up")

    @property
    def jump_down(self):
        """The parameter of the fold a quasi-static sweep jumps DOWN in amplitude at (NaN if
        none)."""
        return _jump(self, "down")

    @property
    def hysteresis_width(self):
        """`|jump_down - jump_up|`: the parameter range with two stable orbits (NaN if the
        branch does not fold)."""
        return float(abs(self.jump_down - self.jump_up))

    def to_dataset(self, attrs=None):
        """The branch as an `xarray.Dataset` along an `arclength` dimension (complex
        eigenvalues as real and imaginary parts along an `eigenvalue` dimension), with the
        events as attributes."""
        import xarray as xr

        units = _UNITS | {"value": _PARAMETER_UNITS.get(self.parameter, "")}
        data = {}
        for name in _ARRAYS:
            arr = np.asarray(getattr(self, name))
            data[name] = (("arclength",), arr, {"units": units[name],
                                                 "description": _DESCRIPTIONS[name]})
        for name in ("half_map_eigenvalues", "floquet_multipliers"):
            arr = np.asarray(getattr(self, name))
            for part, fn in (("real", np.real), ("imag", np.imag)):
                data[f"{name}_{part}"] = (("arclength", "eigenvalue"), fn(arr),
                                          {"units": "1", "description":
                                           f"{_DESCRIPTIONS[name]} ({part} part)"})
        ds = xr.Dataset(data, coords={"arclength": np.asarray(self.arclength)})
        ds = ds.rename({"value": self.parameter})
        ds.attrs.update(dict(parameter=self.parameter, steps=int(self.steps),
                             complete=int(self.complete)))
        for key, e in (("fold", self.folds), ("symmetry_breaking", [
                e for e in self.events if e.kind == "symmetry_breaking"])):
            ds.attrs[f"{key}_{self.parameter}"] = np.asarray([float(x.parameter) for x in e])
            ds.attrs[f"{key}_gain"] = np.asarray([float(x.gain) for x in e])
            if key == "fold":
                ds.attrs["fold_jump"] = ",".join(x.jump for x in e)
                ds.attrs["fold_turning"] = ",".join(x.turning for x in e)
        ds.attrs.update(jump_up=self.jump_up, jump_down=self.jump_down,
                        hysteresis_width=self.hysteresis_width)
        ds.attrs.update(attrs or {})
        return ds


_ARRAYS = ("value", "wing_amplitude", "phase", "gain", "efficiency", "work_aero",
           "work_structural", "work_motor_net", "work_motor_positive", "stable",
           "error_estimate", "accurate", "residual", "phase_start", "angle_start")
_UNITS = dict(wing_amplitude="rad", phase="rad", gain="1", efficiency="1", work_aero="J",
              work_structural="J", work_motor_net="J", work_motor_positive="J", stable="1",
              error_estimate="1", accurate="1", residual="1", phase_start="rad",
              angle_start="1")
_DESCRIPTIONS = dict(
    value="continuation parameter", wing_amplitude="first-harmonic wing amplitude th0",
    phase="phase of the wing relative to the drive", gain="kinematic gain th0 / ph0",
    efficiency="dynamic efficiency W_aero / W_motor+", work_aero="aerodynamic work per period",
    work_structural="structural work per period", work_motor_net="net motor work per period",
    work_motor_positive="rectified positive motor work per period",
    stable="both half-map eigenvalues inside the unit circle",
    error_estimate="estimated relative error of the observables (docs/model.md §5.10)",
    accurate="the per-point resolution rule accepts the point at the branch's resolution",
    residual="shooting residual (canonical units)",
    phase_start="drive phase of the velocity reversal starting the half period",
    angle_start="wing angle at that reversal (canonical units)",
    half_map_eigenvalues="eigenvalues of the symmetric half map's Jacobian, with their signs",
    floquet_multipliers="Floquet multipliers (squares of the half-map eigenvalues)")
_PARAMETER_UNITS = dict(frequency="Hz", motor_amplitude="rad", torque_amplitude="N m",
                        cubic_stiffness="N m/rad^3", stiffness="N m/rad", inertia="kg m^2",
                        drag="N m s^2", loss="1", friction="N m")


def _jump(branch, direction):
    found = [float(e.parameter) for e in branch.folds if e.jump == direction]
    return found[0] if len(found) == 1 else float("nan")


# ---------------------------------------------------------------------------------------------
# The continuation proper: one jitted loop over the points of a branch.


def _scalar(x):
    """A float64 array that is not weakly typed: every model and span of a branch then has the
    same avals, and the compiled corrector is reused (a weak-typed field compiles anew)."""
    return jnp.asarray(np.asarray(x, np.float64))


def _concrete(model):
    return jax.tree.map(_scalar, model)


class _Problem(eqx.Module):
    """The model with its parameter as an unknown: `lambda = origin + scale u`."""

    model: object
    origin: jnp.ndarray
    scale: jnp.ndarray
    name: str = eqx.field(static=True)
    steps: int = eqx.field(static=True)

    def at(self, u):
        value = self.origin + self.scale * u
        return eqx.tree_at(lambda m: getattr(m, self.name), self.model, value)

    def oscillator(self, u):
        return self.at(u).canonical()

    def residual(self, y):
        return residual(self.oscillator(y[2]), y[:2], self.steps, False)

    def jacobian(self, y):
        """`(r, [dr/dx | dr/du])` at `y`, from the engine's exact Jacobians."""
        osc, dosc = jax.jvp(self.oscillator, (y[2],), (jnp.ones_like(y[2]),))
        jac, columns = residual_jacobians(osc, y[:2], self.steps, False, present_fields(osc))
        du = sum((c * getattr(dosc, f) for f, c in columns.items()), jnp.zeros(2))
        return self.residual(y), jnp.concatenate([jac, du[:, None]], axis=1)


def _tangent(a, previous):
    """The unit null vector of the 2 x 3 matrix `a` (the cross product of its rows), oriented
    along `previous`."""
    t = jnp.cross(a[0], a[1])
    t = t / jnp.linalg.norm(t)
    return jnp.where(jnp.dot(t, previous) < 0, -t, t)


class _Corrected(eqx.Module):
    y: jnp.ndarray
    tangent: jnp.ndarray
    residual: jnp.ndarray
    iterations: jnp.ndarray
    ok: jnp.ndarray


def _correct(problem, config, y_pred, row, target, t_prev):
    """Newton on `(r(y), row . y - target)` from `y_pred`; the tangent at the root."""

    def cond(c):
        return (c[2] < config.newton_iterations) & ~c[3] & jnp.all(jnp.isfinite(c[0]))

    def body(c):
        y, _, k, _ = c
        r, a = problem.jacobian(y)
        f = jnp.concatenate([r, (jnp.dot(row, y) - target)[None]])
        m = jnp.concatenate([a, row[None]], axis=0)
        dy = -jnp.linalg.solve(m, f)
        done = jnp.all(jnp.abs(dy) <= config.newton_tol * (1 + jnp.abs(y)))
        return y + dy, r, k + 1, done

    y, _, k, done = jax.lax.while_loop(
        cond, body, (y_pred, jnp.full(2, jnp.inf), jnp.zeros((), jnp.int32),
                     jnp.zeros((), bool)))
    r, a = problem.jacobian(y)
    t = _tangent(a, t_prev)
    res = jnp.max(jnp.abs(r))
    ok = done & jnp.all(jnp.isfinite(y)) & (res <= 1e-9)
    return _Corrected(y=y, tangent=t, residual=res, iterations=k, ok=ok)


_corrected = eqx.filter_jit(_correct)
"""`_correct`, compiled once per problem structure and resolution: every point of a branch,
its start, its end and its events are solved by this one program."""


class _Raw(eqx.Module):
    """The points of a branch as continued: unknowns, tangents, arclength, residuals, the
    steps taken to each (along the previous tangent), and whether it reached the span's end."""

    ys: np.ndarray
    ts: np.ndarray
    ss: np.ndarray
    res: np.ndarray
    hs: np.ndarray
    done: bool


@eqx.filter_jit
def _harmonic_start(problem):
    return harmonic_balance_start(problem.oscillator(jnp.zeros(())), False)


def _start(problem, config):
    """The first point: Newton at `u = 0` from the harmonic-balance start (`_steady.py`), and
    its tangent towards `u > 0`."""
    x0 = _harmonic_start(problem)
    unit = jnp.eye(3)[2]
    c = _corrected(problem, config, jnp.concatenate([x0, jnp.zeros(1)]), unit,
                   jnp.zeros(()), unit)
    return c


def _continue(problem, config, c0):
    """The branch from the corrected start `c0` until `u` leaves `[0, 1]` (the last point put
    on the end), `max_points`, or a step below `min_step`."""
    unit = jnp.eye(3)[2]
    ys, ts = [np.asarray(c0.y)], [np.asarray(c0.tangent)]
    ss, res, hs = [0.0], [float(c0.residual)], [0.0]
    ds = config.initial_step
    cos_turn = float(np.cos(config.max_turn))
    done = False
    while len(ys) < config.max_points:
        y, t = ys[-1], ts[-1]
        pred = y + ds * t
        c = _corrected(problem, config, jnp.asarray(pred), jnp.asarray(t),
                       jnp.asarray(np.dot(t, pred)), jnp.asarray(t))
        ok = bool(c.ok) and float(np.dot(np.asarray(c.tangent), t)) >= cos_turn
        u = float(c.y[2])
        if ok and not 0 <= u <= 1:
            # Past an end of the span: the point is put on the end instead (`u` fixed).
            end = 1.0 if u > 1 else 0.0
            frac = (end - y[2]) / (u - y[2])
            c = _corrected(problem, config, jnp.asarray(y + frac * (np.asarray(c.y) - y)),
                           unit, jnp.asarray(end), jnp.asarray(t))
            ok = bool(c.ok)
            done = ok
        if not ok:
            ds *= 0.5
            if ds < config.min_step:
                break
            continue
        new = np.asarray(c.y)
        hs.append(float(np.dot(new - y, t)))
        ss.append(ss[-1] + float(np.linalg.norm(new - y)))
        ys.append(new)
        ts.append(np.asarray(c.tangent))
        res.append(float(c.residual))
        k = int(c.iterations)
        ds = min(ds * (1.5 if k <= 3 else 1.0 if k <= 5 else 0.7), config.max_step)
        if done:
            break
    return _Raw(ys=np.stack(ys), ts=np.stack(ts), ss=np.asarray(ss), res=np.asarray(res),
                hs=np.asarray(hs), done=done)


@eqx.filter_jit
def _observe(problem, ys):
    """Observables, half-map eigenvalues and error estimates of the points `ys`."""

    def one(y):
        model = problem.at(y[2])
        osc = model.canonical()
        ss = SteadyState(oscillator=osc, phase_start=y[0], angle_start=y[1],
                         status=Status.converged, residual=jnp.zeros(()),
                         iterations=jnp.zeros((), jnp.int32))
        obs = period_observables(ss, problem.steps)
        scale, work = model.angle_scale(), model.work_scale()
        eig = _half_map_eigenvalues(obs.half_jacobian)
        amplitude = obs.amplitude
        step = np.pi / problem.steps
        rate = _fastest_rate(osc, amplitude)
        rate_ok = step * rate <= _STEP_RATE
        est = obs.error_estimate
        return dict(
            wing_amplitude=scale * amplitude, phase=obs.phase,
            gain=amplitude / osc.drive if model.series else jnp.full_like(amplitude, jnp.nan),
            efficiency=obs.efficiency, work_aero=work * obs.work_aero,
            work_structural=work * obs.work_structural,
            work_motor_net=work * obs.work_motor_net,
            work_motor_positive=work * obs.work_motor_positive,
            half_map_eigenvalues=eig, error_estimate=est, rate_ok=rate_ok, rate=rate,
            value=problem.origin + problem.scale * y[2])

    return jax.vmap(one)(ys)


def _observe_padded(problem, ys):
    """`_observe` on `ys` padded to a power of two (at least 8) rows: few compiled shapes."""
    n = ys.shape[0]
    size = max(8, 1 << (n - 1).bit_length())
    padded = jnp.concatenate([ys, jnp.broadcast_to(ys[:1], (size - n, 3))])
    return jax.tree.map(lambda a: a[:n], _observe(problem, padded))


def _half_map_eigenvalues(jac):
    """The eigenvalues of `DH = -J` (complex pair), `J` the half-period Jacobian."""
    m = -jac
    tr = m[0, 0] + m[1, 1]
    det = m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0]
    root = jnp.sqrt(jax.lax.complex(tr**2 - 4 * det, jnp.zeros_like(tr)))
    trc = jax.lax.complex(tr, jnp.zeros_like(tr))
    return jnp.stack([0.5 * (trc + root), 0.5 * (trc - root)])


# ---------------------------------------------------------------------------------------------
# Events: regula falsi (Illinois) along the arclength from the point before the event.


@eqx.filter_jit
def _symmetry_value(problem, y):
    """`det(I + DH) = det(I - J)` at the orbit `y`: zero where an eigenvalue of the half map
    `DH` is -1 (a symmetry-breaking point)."""
    osc = problem.oscillator(y[2])
    jac = half_period_jacobian(osc, y[0], y[1], problem.steps)
    return (1 - jac[0, 0]) * (1 - jac[1, 1]) - jac[0, 1] * jac[1, 0]


def _locate(problem, config, kind, y, t, h, g0, g1):
    """The arclength `s` in `(0, h)` from `(y, t)` where the event's function is zero (it is
    `g0` at 0 and `g1` at `h`), by the Illinois variant of regula falsi on the corrector; the
    corrected point there."""

    def at(s):
        pred = y + s * t
        c = _corrected(problem, config, jnp.asarray(pred), jnp.asarray(t),
                       jnp.asarray(np.dot(t, pred)), jnp.asarray(t))
        g = float(c.tangent[2]) if kind == "fold" else float(_symmetry_value(problem, c.y))
        return c, g

    a, b, ga, gb, side = 0.0, float(h), float(g0), float(g1), 0
    c = None
    for _ in range(200):
        if abs(b - a) <= config.event_tol:
            break
        s = min(max((a * gb - b * ga) / (gb - ga), a), b)
        c, gs = at(s)
        if gs == 0:
            a = b = s
            break
        if np.sign(gs) == np.sign(ga):
            a, ga = s, gs
            gb = 0.5 * gb if side == -1 else gb  # Illinois: the end kept twice is halved
            side = -1
        else:
            b, gb = s, gs
            ga = 0.5 * ga if side == 1 else ga
            side = 1
    s = 0.5 * (a + b)
    return s, at(s)[0]


# ---------------------------------------------------------------------------------------------


def response_curve(model, parameter="frequency", span=None, *, solver=SolverConfig(),
                   config=ContinuationConfig()):
    """The branch of periodic orbits of `model` as `parameter` runs over `span`, through its
    folds, the unstable orbits included (pseudo-arclength continuation, module docstring;
    docs/model.md §5.12).

    **Arguments:**

    - `model`: a `SeriesSpringWing` or `ParallelSpringWing` of scalars (its own value of
      `parameter` is ignored), without a friction (whose sticking a branch does not check).
    - `parameter`: the name of one of its fields (`"frequency"`, `"motor_amplitude"` in rad,
      `"torque_amplitude"`, `"cubic_stiffness"`, ...).
    - `span`: `(start, end)` in the model's units; the branch starts at the engine's steady
      state at `start` (where the response must be single-valued or the start's orbit is the
      one followed) and ends where it leaves the span.
    - `solver`: the engine's settings (the floor resolution, the accuracy of the per-point
      rule).
    - `config`: a `ContinuationConfig`.

    **Returns:** a `Branch`, with its events located. Raises `ValueError` for a bad
    parameter or span, or when the start does not converge.
    """
    if not isinstance(model, (SeriesSpringWing, ParallelSpringWing)):
        raise TypeError(f"response_curve: model must be a SeriesSpringWing or "
                        f"ParallelSpringWing, got {type(model).__name__}")
    require_point(model)
    names = [f.name for f in dataclasses.fields(model)]
    if parameter not in names:
        raise ValueError(f"parameter: {parameter!r} is not a field of {type(model).__name__} "
                         f"(one of {', '.join(names)})")
    if getattr(model, parameter) is None:
        raise ValueError(f"parameter: {parameter} is absent from the model (give it a value)")
    if model.friction is not None:
        # Along a branch the sticking conditions of docs/model.md §5.11 are not checked.
        raise ValueError("friction: the continuation has no friction term (a branch does not "
                         "check where the wing sticks); give the model no friction")
    if span is None or len(span) != 2 or not all(np.isfinite(span)) or span[0] == span[1]:
        raise ValueError(f"span: expected two different finite numbers, got {span!r}")
    model = _concrete(model)
    origin, end = float(span[0]), float(span[1])
    scale = end - origin

    def run(steps):
        problem = _Problem(model, _scalar(origin), _scalar(scale), parameter, steps)
        c0 = _start(problem, config)
        if not bool(c0.ok):
            raise ValueError(f"span: the steady state at {parameter} = {origin:g} did not "
                             f"converge; start the branch elsewhere")
        raw = _continue(problem, config, c0)
        return problem, raw, _observe_padded(problem, jnp.asarray(raw.ys))

    steps = config.steps if config.steps is not None else solver.steps
    problem, raw, obs = run(steps)
    if config.steps is None:
        substeps = _substeps(problem, solver, raw, obs)
        if substeps > 1:
            problem, raw, obs = run(steps * substeps)
    branch = _assemble(problem, obs, jnp.asarray(raw.ys), jnp.asarray(raw.ss),
                       jnp.asarray(raw.res), solver, (origin, end), raw.done)
    return dataclasses.replace(branch, events=_events(problem, config, raw, branch))


def _substeps(problem, solver, raw, obs):
    """The substeps (a power of two) the finest point of a branch at the floor asks for by the
    engine's rule (`_point._substeps_needed`: its rate, and an error of order `h^6`, twice over);
    1 where every point is accepted at the floor."""
    est = np.asarray(obs["error_estimate"])
    if np.all(np.asarray(obs["rate_ok"]) & (est <= solver.accuracy)):
        return 1
    ratio = np.where(np.isfinite(est), est / solver.accuracy, 1.0)
    need = max(2.0, float(np.max(2 * np.maximum(ratio, 1.0) ** (1 / 6))))
    need = max(need, float(np.max(np.asarray(obs["rate"]))) * 1.25 * (np.pi / problem.steps)
               / _STEP_RATE)
    return min(2 ** int(np.ceil(np.log2(need))), solver.max_substeps)


def _assemble(problem, obs, ys, arclength, res, solver, span, complete):
    eig = obs["half_map_eigenvalues"]
    stable = np.max(np.abs(np.asarray(eig)), axis=1) < 1
    est = np.asarray(obs["error_estimate"])
    return Branch(
        parameter=problem.name, arclength=arclength, value=obs["value"],
        wing_amplitude=obs["wing_amplitude"], phase=obs["phase"], gain=obs["gain"],
        efficiency=obs["efficiency"], work_aero=obs["work_aero"],
        work_structural=obs["work_structural"], work_motor_net=obs["work_motor_net"],
        work_motor_positive=obs["work_motor_positive"], half_map_eigenvalues=eig,
        floquet_multipliers=eig**2, stable=jnp.asarray(stable),
        error_estimate=obs["error_estimate"],
        accurate=jnp.asarray(np.asarray(obs["rate_ok"]) & (est <= solver.accuracy)),
        residual=res, phase_start=ys[:, 0], angle_start=ys[:, 1], steps=problem.steps,
        span=span, complete=complete)


def _fixed(problem, config, y, target):
    """The orbit at `u = target` by Newton from `y` (the parameter fixed)."""
    unit = jnp.eye(3)[2]
    return _corrected(problem, config, jnp.asarray(y, float), unit,
                      jnp.asarray(target, float), unit)


def orbits_at(model, branch, value, *, solver=SolverConfig(), config=ContinuationConfig()):
    """Every orbit of `branch` (of `model`, from `response_curve`) at the parameter `value`:
    one per crossing of `value` by the branch, each solved there by Newton from the branch
    (at the branch's resolution), in arclength order.

    **Returns:** a `Branch` of those orbits (its `arclength` is the branch's at each, linearly
    interpolated; no events). Empty where the branch does not reach `value`.
    """
    origin, end = branch.span
    model = _concrete(model)
    problem = _Problem(model, _scalar(origin), _scalar(end - origin), branch.parameter,
                       branch.steps)
    u = (float(value) - origin) / (end - origin)
    v = np.asarray(branch.value)
    ys = np.stack([np.asarray(branch.phase_start), np.asarray(branch.angle_start),
                   (v - origin) / (end - origin)], axis=1)
    found, arcs, res = [], [], []
    for k in range(len(v) - 1):
        lo, hi = sorted((v[k], v[k + 1]))
        if not (lo <= value <= hi) or hi == lo or (k > 0 and v[k] == value):
            continue
        w = (value - v[k]) / (v[k + 1] - v[k])
        c = _fixed(problem, config, jnp.asarray(ys[k] + w * (ys[k + 1] - ys[k])), u)
        if bool(c.ok):
            found.append(c.y)
            res.append(c.residual)
            s = np.asarray(branch.arclength)
            arcs.append(s[k] + w * (s[k + 1] - s[k]))
    if not found:
        ys = jnp.zeros((0, 3))
        return _assemble(problem, jax.tree.map(lambda a: a[:0], _observe_padded(
            problem, jnp.zeros((1, 3)))), ys, jnp.zeros(0), jnp.zeros(0), solver, branch.span,
                         True)
    ys = jnp.stack(found)
    obs = _observe_padded(problem, ys)
    return _assemble(problem, obs, ys, jnp.asarray(arcs), jnp.stack(res), solver, branch.span,
                     True)


def _events(problem, config, raw, branch):
    ys, ts, ss = raw.ys, raw.ts, raw.ss
    eig = np.asarray(branch.half_map_eigenvalues)
    found = []
    g_fold = ts[:, 2]
    jac_sym = np.prod(1 + eig, axis=1).real  # det(I + DH)
    for kind, g in (("fold", g_fold), ("symmetry_breaking", jac_sym)):
        for i in np.nonzero(np.sign(g[:-1]) * np.sign(g[1:]) < 0)[0]:
            # The step from point i to i + 1 along its tangent: its length on the tangent.
            h = float(raw.hs[i + 1])
            s, c = _locate(problem, config, kind, jnp.asarray(ys[i]), jnp.asarray(ts[i]),
                           h, jnp.asarray(g[i]), jnp.asarray(g[i + 1]))
            found.append(_event(problem, kind, branch, i, float(ss[i]) + float(s), c))
    found.sort(key=lambda e: float(e.arclength))
    return tuple(found)


def _event(problem, kind, branch, i, arclength, c):
    obs = _observe_padded(problem, c.y[None])
    eig = np.asarray(obs["half_map_eigenvalues"][0])
    target = 1.0 if kind == "fold" else -1.0
    nearest = eig[np.argmin(np.abs(eig - target))]
    value = float(obs["value"][0])
    turning = jump = ""
    if kind == "fold":
        # The parameter is a maximum along the branch where it grew before the fold.
        grew = float(branch.value[i]) < value
        turning = "max" if grew else "min"
        jump = _landing(branch, i, value, float(obs["wing_amplitude"][0]))
    return Event(parameter=jnp.asarray(value), amplitude=obs["wing_amplitude"][0],
                 gain=obs["gain"][0], arclength=jnp.asarray(arclength),
                 eigenvalue=jnp.asarray(nearest), phase_start=c.y[0], angle_start=c.y[1],
                 kind=kind, turning=turning, jump=jump)


def _landing(branch, i, value, amplitude):
    """`"up"` or `"down"`: where a quasi-static sweep that reaches the fold (at parameter
    `value`, between points `i` and `i + 1`) lands, the stable orbit of another segment of the
    branch at that parameter; `""` if there is none."""
    v = np.asarray(branch.value)
    a = np.asarray(branch.wing_amplitude)
    stable = np.asarray(branch.stable)
    candidates = []
    for k in range(len(v) - 1):
        if k in (i - 1, i, i + 1) or not (stable[k] and stable[k + 1]):
            continue
        lo, hi = sorted((v[k], v[k + 1]))
        if lo <= value <= hi and hi > lo:
            w = (value - v[k]) / (v[k + 1] - v[k])
            candidates.append(a[k] + w * (a[k + 1] - a[k]))
    if not candidates:
        return ""
    landing = min(candidates, key=lambda x: abs(x - amplitude))
    return "up" if landing > amplitude else "down"


# ---------------------------------------------------------------------------------------------
# Resonance of a system whose response folds (docs/model.md §4.4, §5.12).


def branch_resonance(system, solver=SolverConfig(), config=ContinuationConfig(), *,
                     span=(0.1, 4.0)):
    """The resonance of a `SeriesSpringWing` from its frequency-response branch over `span`
    times its natural frequency (its own `frequency` is ignored): `BranchResonance`.

    **Returns:** `(BranchResonance, Branch, peak)`, `peak` an `Event` of kind `"peak"` (or the
    fold it is at) with the orbit at the peak (`orbit_gain` differentiates the peak gain).
    """
    if not isinstance(system, SeriesSpringWing):
        raise TypeError(f"resonance: system must be a SeriesSpringWing, got "
                        f"{type(system).__name__}")
    f_n = float(np.sqrt(float(system.stiffness) / float(system.inertia)) / (2 * np.pi))
    branch = response_curve(system, "frequency", (span[0] * f_n, span[1] * f_n), solver=solver,
                            config=config)
    origin, end = branch.span
    model = _concrete(system)
    problem = _Problem(model, _scalar(origin), _scalar(end - origin), "frequency",
                       branch.steps)
    v, g = np.asarray(branch.value), np.asarray(branch.gain)
    stable = np.asarray(branch.stable)
    ys = np.stack([np.asarray(branch.phase_start), np.asarray(branch.angle_start),
                   (v - origin) / (end - origin)], axis=1)

    def orbit(y_guess, value):
        c = _fixed(problem, config, jnp.asarray(y_guess), (value - origin) / (end - origin))
        obs = _observe_padded(problem, c.y[None])
        return c, jax.tree.map(lambda a: a[0], obs)

    g_stable = np.where(stable, g, -np.inf)
    i = int(np.argmax(g_stable))
    fold_peak = None
    for e in branch.folds:
        # The stable segment ends at this fold next to the sampled maximum.
        if abs(float(e.arclength) - float(branch.arclength[i])) <= 1.5 * np.max(
                np.diff(np.asarray(branch.arclength))) and float(e.gain) >= g[i]:
            fold_peak = e
    if fold_peak is not None:
        f_r, peak = float(fold_peak.parameter), float(fold_peak.gain)
        c, obs = orbit(ys[i], f_r)
        point = fold_peak
    else:
        # Golden section on the gain between the neighbours of the sampled maximum.
        lo, hi = v[max(i - 1, 0)], v[min(i + 1, len(v) - 1)]
        k_of = max(i - 1, 0)
        invphi = (np.sqrt(5) - 1) / 2

        def gain_at(f):
            w = (f - v[k_of]) / (v[k_of + 2 if k_of + 2 < len(v) else k_of + 1] - v[k_of])
            guess = ys[k_of] + w * (ys[min(k_of + 2, len(v) - 1)] - ys[k_of])
            return float(orbit(guess, f)[1]["gain"])

        a, b = min(lo, hi), max(lo, hi)
        c1, c2 = b - invphi * (b - a), a + invphi * (b - a)
        g1, g2 = gain_at(c1), gain_at(c2)
        while b - a > 1e-10 * max(1.0, abs(b)):
            if g1 > g2:
                b, c2, g2 = c2, c1, g1
                c1 = b - invphi * (b - a)
                g1 = gain_at(c1)
            else:
                a, c1, g1 = c1, c2, g2
                c2 = a + invphi * (b - a)
                g2 = gain_at(c2)
        f_r = 0.5 * (a + b)
        c, obs = orbit(ys[i], f_r)
        peak = float(obs["gain"])
        point = Event(parameter=jnp.asarray(f_r), amplitude=obs["wing_amplitude"],
                      gain=obs["gain"], arclength=jnp.asarray(float(branch.arclength[i])),
                      eigenvalue=obs["half_map_eigenvalues"][0], phase_start=c.y[0],
                      angle_start=c.y[1], kind="peak")
    half = 0.5 * peak
    lower, upper = [], []
    for k in range(len(v) - 1):
        if not (stable[k] and stable[k + 1]) or (g[k] - half) * (g[k + 1] - half) > 0:
            continue
        # Secant on the gain along the segment, each trial solved at its frequency.
        fa, fb, ga, gb = v[k], v[k + 1], g[k] - half, g[k + 1] - half
        for _ in range(60):
            f = fb - gb * (fb - fa) / (gb - ga) if gb != ga else fb
            w = (f - v[k]) / (v[k + 1] - v[k])
            gf = float(orbit(ys[k] + w * (ys[k + 1] - ys[k]), f)[1]["gain"]) - half
            fa, ga, fb, gb = fb, gb, f, gf
            if abs(fb - fa) <= 1e-12 * abs(fb):
                break
        (lower if fb < f_r else upper).append(fb)
    defined = len(lower) == 1 and len(upper) == 1
    nan = float("nan")
    f_lo, f_hi = (lower[0], upper[0]) if defined else (nan, nan)
    inside = bool(branch.complete) and v.min() < f_r < v.max()
    res = BranchResonance(
        resonant_frequency=jnp.asarray(f_r), peak_gain=jnp.asarray(peak),
        jump_up_frequency=jnp.asarray(branch.jump_up),
        jump_down_frequency=jnp.asarray(branch.jump_down),
        hysteresis_width=jnp.asarray(branch.hysteresis_width),
        quality_factor=jnp.asarray(f_r / (f_hi - f_lo) if defined else nan),
        lower_frequency=jnp.asarray(f_lo), upper_frequency=jnp.asarray(f_hi),
        natural_frequency=jnp.asarray(f_n), efficiency=obs["efficiency"],
        error_estimate=obs["error_estimate"], converged=jnp.asarray(inside),
        quality_factor_defined=jnp.asarray(defined))
    return res, branch, point


def summary(branch):
    """A flat summary of a branch (what `springwing continue --json` prints): `points`,
    `steps`, `complete`, `folds` (a list of `{<parameter>, gain, amplitude, kind}`, `kind` one
    of `"jump_down"`, `"jump_up"` (what a quasi-static sweep does there) or `"fold"`),
    `jump_up_<parameter>`, `jump_down_<parameter>`, `hysteresis_width`, `peak_gain` and
    `peak_<parameter>` (the largest gain of the stable orbits: its samples and the folds that
    end them), `symmetry_breaking` (their parameters) and the largest `error_estimate`."""
    name = "frequency" if branch.parameter == "frequency" else branch.parameter
    stable = np.asarray(branch.stable)
    gains = np.asarray(branch.gain)
    candidates = [(float(g), float(v)) for g, v, s in zip(gains, np.asarray(branch.value),
                                                          stable) if s and np.isfinite(g)]
    candidates += [(float(e.gain), float(e.parameter)) for e in branch.folds
                   if np.isfinite(float(e.gain))]
    peak = max(candidates) if candidates else (float("nan"), float("nan"))
    return {
        "parameter": branch.parameter,
        "points": int(len(gains)),
        "steps": int(branch.steps),
        "complete": bool(branch.complete),
        "folds": [{name: float(e.parameter), "gain": float(e.gain),
                   "amplitude": float(e.amplitude),
                   "kind": f"jump_{e.jump}" if e.jump else "fold"} for e in branch.folds],
        f"jump_up_{name}": branch.jump_up,
        f"jump_down_{name}": branch.jump_down,
        "hysteresis_width": branch.hysteresis_width,
        "peak_gain": peak[0],
        f"peak_{name}": peak[1],
        "symmetry_breaking": [float(e.parameter) for e in branch.events
                              if e.kind == "symmetry_breaking"],
        "max_error_estimate": float(np.nanmax(np.asarray(branch.error_estimate))),
    }


# ---------------------------------------------------------------------------------------------
# Derivatives of a fold by the implicit function theorem (docs/model.md §5.12).

_FIELDS = ("inertia", "stiffness", "drag", "loss", "cubic_stiffness", "friction")


def _fold_system(model, name, steps, z):
    """The fold's extended system at `z = (tau0, p0, lambda)`: the shooting residual and
    `det dr/dx` (zero where an eigenvalue of the half map is +1)."""
    osc = eqx.tree_at(lambda m: getattr(m, name), model, z[2]).canonical()
    jac, _ = residual_jacobians(osc, z[:2], steps, False, ())
    r = residual(osc, z[:2], steps, False)
    return jnp.concatenate([r, (jac[0, 0] * jac[1, 1] - jac[0, 1] * jac[1, 0])[None]])


def _ift_step(fn, model, z):
    """`z* - F_z^-1 (F(model, z*) - F(model*, z*))`: equal to `z*`, with the implicit function
    theorem's derivative by `model` (`F_z` taken at the frozen model: no derivative of it is
    traced)."""
    frozen = jax.lax.stop_gradient(model)
    f_z = jax.jacfwd(lambda zz: fn(frozen, zz))(z)
    f = fn(model, z)
    return z - jnp.linalg.solve(f_z, f - fn(frozen, z))


def fold_parameter(model, fold, parameter="frequency", steps=16):
    """The parameter of `fold` (an `Event` of a branch of `model` continued in `parameter` at
    `steps`) as a differentiable function of `model`'s fields: `jax.grad(lambda m:
    fold_parameter(m, fold, ...))(model)` is the derivative of the fold's frequency by every
    model parameter.

    Its value is the located fold's; its derivative is the implicit function theorem's on the
    extended system `(r(x, lambda), det dr/dx) = 0`: one Newton step at the root, whose
    Jacobian is held fixed (`stop_gradient`), `z(theta) = z* - F_z^-1 (F(z*, theta) -
    F(z*, theta*))`, so that `dz/dtheta = -F_z^-1 F_theta` exactly.
    """
    return _fold_point(model, fold, parameter, steps)[2]


def _fold_point(model, fold, parameter, steps):
    z = jnp.stack([jnp.asarray(fold.phase_start, float), jnp.asarray(fold.angle_start, float),
                   jnp.asarray(fold.parameter, float)])
    return _ift_step(lambda m, zz: _fold_system(m, parameter, steps, zz), model, z)


def orbit_gain(model, point, parameter="frequency", steps=16):
    """The kinematic gain of the orbit at `point` (an `Event`: a fold, or the `peak` of
    `branch_resonance`) as a differentiable function of the series `model`'s fields: at a
    fold, of the fold's orbit (the implicit function theorem on its extended system, as
    `fold_parameter`); elsewhere, of the orbit at the point's fixed parameter. At a smooth
    maximum of the gain along the branch the parameter's own shift changes the gain only to
    second order, so this is the derivative of the peak gain too (`jax.jacfwd`).
    """
    if point.kind == "fold":
        z = _fold_point(model, point, parameter, steps)
    else:
        value = jnp.asarray(point.parameter, float)
        x = jnp.stack([jnp.asarray(point.phase_start, float),
                       jnp.asarray(point.angle_start, float)])

        def r(mm, xx):
            mm = eqx.tree_at(lambda q: getattr(q, parameter), mm, value)
            return residual(mm.canonical(), xx, steps, False)

        z = jnp.concatenate([_ift_step(r, model, x), value[None]])
    m = eqx.tree_at(lambda q: getattr(q, parameter), model, z[2])
    osc = m.canonical()
    ss = SteadyState(oscillator=osc, phase_start=z[0], angle_start=z[1],
                     status=Status.converged, residual=jnp.zeros(()),
                     iterations=jnp.zeros((), jnp.int32))
    return period_observables(ss, steps).amplitude / osc.drive


def hysteresis_map(model, grid, parameter="frequency", span=None, *, solver=SolverConfig(),
                   config=ContinuationConfig(), progress=None):
    """The folds of `model`'s branches over a grid of its other parameters: where the
    hysteresis starts and how wide it is (e.g. over `cubic_stiffness` and `motor_amplitude`:
    the cusp where the two folds are born).

    **Arguments:** `model` (as `response_curve`'s); `grid`, `{field: 1-D values}` of two (or
    any number of) other fields, in the model's units; `parameter` and `span`, the branch
    continued at each grid point.

    **Returns:** an `xarray.Dataset` over the grid's dimensions: `jump_up`, `jump_down`,
    `hysteresis_width` (NaN where the branch does not fold), `folds` (their number),
    `peak_gain` (the largest gain of the stable branch, sampled, or a fold's) and `complete`.
    One branch per grid point (a Python loop over warm, compiled continuations); `progress`,
    if given, is called after each.
    """
    import itertools

    import xarray as xr

    names = list(grid)
    axes = [np.asarray(grid[n], float).reshape(-1) for n in names]
    shape = tuple(len(a) for a in axes)
    out = {k: np.full(shape, np.nan) for k in ("jump_up", "jump_down", "hysteresis_width",
                                                "peak_gain")}
    out["folds"] = np.zeros(shape, np.int32)
    out["complete"] = np.zeros(shape, bool)
    for index in itertools.product(*(range(n) for n in shape)):
        m = model
        for name, axis, k in zip(names, axes, index):
            m = eqx.tree_at(lambda q: getattr(q, name), m, _scalar(axis[k]),
                            is_leaf=lambda x: x is None)
        branch = response_curve(m, parameter, span, solver=solver, config=config)
        s = summary(branch)
        key = "frequency" if parameter == "frequency" else parameter
        out["jump_up"][index] = s[f"jump_up_{key}"]
        out["jump_down"][index] = s[f"jump_down_{key}"]
        out["hysteresis_width"][index] = s["hysteresis_width"]
        out["peak_gain"][index] = s["peak_gain"]
        out["folds"][index] = len(branch.folds)
        out["complete"][index] = branch.complete
        if progress is not None:
            progress()
    unit = _PARAMETER_UNITS.get(parameter, "")
    attrs = dict(jump_up=unit, jump_down=unit, hysteresis_width=unit, peak_gain="1", folds="1",
                 complete="1")
    return xr.Dataset({k: (names, v, {"units": attrs[k]}) for k, v in out.items()},
                      coords={n: a for n, a in zip(names, axes)},
                      attrs=dict(parameter=parameter, span=np.asarray(span, float)))
