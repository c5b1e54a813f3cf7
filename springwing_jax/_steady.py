"""Exact periodic steady state by shooting on the half-period map (docs/model.md §5).

The forcing of both models is odd-harmonic and the equation is odd in the state, so the periodic
orbit is half-wave symmetric, `y(tau + pi) = -y(tau)`; and the damping is monotone, so this orbit
is the unique attractor. The solver therefore shoots over HALF a period:

- The Poincare section is a velocity reversal of the wing: unknowns are the drive phase `tau0`
  at which `p' = 0` and the angle `p0` there, so the state at the start is `(p0, 0)`.
  Integrating from one reversal to the next (`tau0 -> tau0 + pi`) keeps the only non-smooth points
  of the drag `|p'| p'` on step boundaries, so the Runge-Kutta method keeps its full order.
- Residual `(p(tau0 + pi) + p0, p'(tau0 + pi))`, solved by a quasi-Newton (Broyden) method
  started from the harmonic-balance (describing function) estimate: a forward-difference
  Jacobian at the start, rank-one updates after, so that later iterations cost one
  integration each. It converges superlinearly in about 6 iterations (4-10).
  (`optimistix` has Newton and Broyden solvers. A hand-written loop is kept because it traces
  the integration once per iteration: with `optimistix.Newton` the earlier Newton engine
  compiled 3x slower; not re-measured for Broyden.)
- Non-dimensional points fix the wing amplitude at 1 instead of the drive (docs/model.md §3): the
  drive `D` becomes a third unknown with the residual `amplitude - 1`, where the amplitude is the
  first-harmonic least-squares fit accumulated as two extra states (`Fourier` integrals).

Gradients of anything computed from the result use the implicit function theorem at the
periodic orbit (a `jax.custom_jvp` rule; reverse mode is its transpose) with the exact Jacobian
at the root: the solver's iterations are never differentiated.
"""

import dataclasses
import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.custom_derivatives import SymbolicZero

from ._canonical import CanonicalOscillator
from ._integrate import Refined
from ._residual import present_fields, residual, residual_jacobians
from ._tracing import anchor, carried_like
from .models._base import require_point


class Status(eqx.Enumeration):
    """Outcome of a steady-state solve; each item's text says what happened."""

    converged = "converged"
    not_converged = (
        "the shooting solve did not reach the periodicity tolerance (try more `steps` or a "
        "larger `max_iterations`)"
    )
    non_finite = (
        "non-finite values in the steady-state solve (parameters far outside the tested ranges?)"
    )
    unstable = (
        "the periodic orbit is not stable: a Floquet multiplier has modulus >= 1 (not an "
        "attracting steady state)"
    )
    inaccurate = (
        "the steady state could not be computed to the claimed accuracy: its error estimate "
        "stayed above `accuracy` at the finest resolution (`max_substeps`)"
    )
    sticking = (
        "the bearing friction holds the wing at its velocity reversals (the net torque there is "
        "below the friction), or the wing reverses more than once a half stroke: the steady "
        "motion sticks for a while, and the one-reversal orbit the solver computes is not it"
    )
    quiescent = (
        "the rest state is stable (below the onset of self-excitation, docs/model.md §5.13): "
        "the wing does not oscillate by itself, so there is no limit cycle to solve for"
    )


def status_message(code):
    """The message of a `Status` from its integer code (as stored by sweeps and exports)."""
    return Status._index_to_message[int(code)]


class SolverConfig(eqx.Module):
    """Numerical settings of the steady-state solve.

    **Fields:**

    - `steps`: Dormand-Prince 8 steps per half period (static), the floor of each point's
      resolution. 16 alone gives relative errors of about 1e-8 in efficiency and 1e-10 in
      phase over `N` in [0.3, 30], `K_hat` in [0.2, 5], `gamma` in [0, 0.5]
      (`tests/test_convergence.py` shows the order study); elsewhere points are refined.
    - `rtol`, `atol`: step tolerances of the (quasi-)Newton solve on the shooting unknowns.
    - `max_iterations`: iteration cap of that (Broyden) solve (static).
    - `residual_tol`: a point is flagged as not converged when the periodicity residual
      (max-norm, canonical units) exceeds this.
    - `accuracy`: the largest `error_estimate` a point may have and be `converged`
      (default 5e-8, the efficiency accuracy claimed over the tested domain; docs/model.md
      §5.10).
    - `max_substeps`: the finest resolution, as substeps of each of the `steps` (static).
    - `refinements`: re-solves at a finer resolution a point may get (static).

    `steps` is the floor: a point is solved at `steps` first, and at `steps * substeps` where
    its own time scales or its error estimate ask for more; a point that cannot meet
    `accuracy` at `max_substeps` is flagged `inaccurate` (docs/model.md §5.10).
    `max_substeps=1` or `refinements=0` turns both off: every point at exactly `steps` (its
    `error_estimate` still reported), for convergence studies.
    """

    steps: int = eqx.field(static=True, default=16)
    rtol: float = eqx.field(static=True, default=1e-11)
    atol: float = eqx.field(static=True, default=1e-11)
    max_iterations: int = eqx.field(static=True, default=30)
    residual_tol: float = eqx.field(static=True, default=1e-8)
    accuracy: float = eqx.field(static=True, default=5e-8)
    max_substeps: int = eqx.field(static=True, default=2048)
    refinements: int = eqx.field(static=True, default=1)

    def to_dict(self):
        """The settings as a plain `{field: value}` dict, in field order."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def __check_init__(self):
        if not (isinstance(self.steps, int) and self.steps >= 4):
            raise ValueError(f"solver.steps must be an integer >= 4, got {self.steps!r}")
        for name in ("rtol", "atol", "residual_tol", "accuracy"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0 < value < float("inf")):
                raise ValueError(f"solver.{name} must be positive, got {value!r}")
        for name in ("max_iterations", "max_substeps"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise ValueError(f"solver.{name} must be an integer >= 1, got {value!r}")
        if not (isinstance(self.refinements, int) and self.refinements >= 0):
            raise ValueError(
                f"solver.refinements must be an integer >= 0, got {self.refinements!r}")


class SteadyState(eqx.Module):
    """The periodic orbit of one operating point, as returned by `steady_state`.

    **Fields:**

    - `oscillator`: the canonical oscillator, with the drive solved for if it was unknown.
    - `phase_start`: drive phase `tau0` of the wing's velocity reversal that starts the period.
    - `angle_start`: wing angle `p0` there (canonical units; positive or negative).
    - `status`: a `Status` item.
    - `residual`: max-norm of the half-period periodicity residual.
    - `iterations`: Broyden iterations used (after the initial Jacobian).
    """

    oscillator: CanonicalOscillator
    phase_start: jnp.ndarray
    angle_start: jnp.ndarray
    status: Status
    residual: jnp.ndarray
    iterations: jnp.ndarray

    @property
    def converged(self):
        return self.status == Status.converged


def _harmonic_balance(osc, solve_drive):
    """Describing-function estimate `(tau0, p0, drive)` of the orbit.

    With `p = G sin(tau + psi)` the drag's first harmonic is `(8 c G / 3 pi) p'`, so the
    linearised impedance is `Z(G) = (K - 1) + i (gamma K + 8 c G / 3 pi)`. A Coulomb friction
    `mu` adds its first harmonic `(4 mu / (pi G)) p'`: `Z(G)` gains `i 4 mu / (pi G)`, and for a
    given drive `|G Z(G)| = |F|` becomes `g(G) = G^2 ((K - 1)^2 + d^2) + phi (2 G d + phi) - F^2`,
    `d = gamma K + beta G`, `phi = 4 mu / pi`, still convex and increasing for `G > 0`. The
    friction's terms are added only where it is present (a static branch), so a model without
    it traces the start it had before. (A drive too weak to move the wing, `F <= phi`, has no
    solution; such a point sticks and is flagged.)
    """
    if osc.cubic is not None:
        return _harmonic_balance_cubic(osc, solve_drive)
    unit_force = osc.drive_unit_forcing()
    beta = 8 * osc.drag / (3 * jnp.pi)
    phi = None if osc.friction is None else 4 * osc.friction / jnp.pi
    detuning = osc.stiffness - 1
    if solve_drive:
        damping = osc.loss * osc.stiffness + beta
        z = jax.lax.complex(detuning, damping if phi is None else damping + phi)
        gain, drive = jnp.ones_like(osc.drag), jnp.abs(z) / jnp.abs(unit_force)
    else:
        drive = osc.drive
        force = drive * jnp.abs(unit_force)
        # Solve G |Z(G)| = |F| by Newton from an upper bound; the function is convex increasing.
        upper_linear = force / jnp.sqrt(detuning**2 + (osc.loss * osc.stiffness) ** 2 + 1e-300)
        upper_drag = jnp.sqrt(force / jnp.maximum(beta, 1e-300))
        gain = jnp.minimum(upper_linear, upper_drag)
        damping0 = osc.loss * osc.stiffness
        for _ in range(30):
            damping = damping0 + beta * gain
            g = gain**2 * (detuning**2 + damping**2) - force**2
            dg = 2 * gain * (detuning**2 + damping**2) + 2 * gain**2 * damping * beta
            if phi is not None:
                g = g + phi * (2 * gain * damping + phi)
                dg = dg + 2 * phi * (damping + beta * gain)
            gain = gain - g / jnp.where(dg > 0, dg, 1.0)
        imag = osc.loss * osc.stiffness + beta * gain
        z = jax.lax.complex(detuning, imag if phi is None else imag + phi / gain)
    psi = jnp.angle(unit_force / z)
    return jnp.pi / 2 - psi, gain, drive


# Fixed-point rounds of the cubic spring's describing function (`_harmonic_balance_cubic`).
_CUBIC_ROUNDS = 16


def _harmonic_balance_cubic(osc, solve_drive):
    """`_harmonic_balance` with a cubic spring: its describing function, the effective
    stiffness `K + (3/4) K3 A_d^2` on a deflection of amplitude `A_d` (the first harmonic of
    `d^3` on `d = A_d sin(.)` is `(3/4) A_d^2 d`; docs/model.md §2.6).

    `A_d` is found by a damped fixed-point iteration: the linear start of an oscillator whose
    stiffness is the effective one (its loss factor rescaled so that the structural damping
    `gamma K` stays), then `A_d` from that orbit (`G` parallel; `|D - G e^{i psi}|` series).
    Where the response folds, the describing function has several solutions and this finds
    one: it is a start for the shooting, not a branch (`springwing_jax.continuation`).
    """
    base = dataclasses.replace(osc, cubic=None)
    floor = 0.05 * osc.stiffness  # keep a softening spring's effective stiffness positive

    def linear_at(amplitude):
        k_eff = jnp.maximum(osc.stiffness + 0.75 * osc.cubic * amplitude**2, floor)
        lin = dataclasses.replace(base, stiffness=k_eff, loss=osc.loss * osc.stiffness / k_eff)
        return _harmonic_balance(lin, solve_drive)

    def deflection(start):
        tau0, gain, drive = start
        if not osc.series:
            return gain
        cos_psi = jnp.sin(tau0)  # psi = pi / 2 - tau0
        return jnp.sqrt(jnp.maximum(drive**2 + gain**2 - 2 * drive * gain * cos_psi, 0.0))

    amplitude = deflection(_harmonic_balance(base, solve_drive))
    for _ in range(_CUBIC_ROUNDS):
        amplitude = 0.5 * amplitude + 0.5 * deflection(linear_at(amplitude))
    return linear_at(amplitude)


class _BroydenState(eqx.Module):
    """The carry of `_broyden`'s loop."""

    x: jnp.ndarray
    residual: jnp.ndarray
    iteration: jnp.ndarray
    inverse: jnp.ndarray
    done: jnp.ndarray


_DIFFERENCE_STEP = float(np.sqrt(np.finfo(np.float64).eps))


def _start_jacobian(fn, x0):
    """Broyden's start Jacobian by forward differences, and the residual there: `(J, fn(x0))`.

    `fn` at `x0` and at the `n` perturbed points `x0 + h_k e_k`, `h_k = sqrt(eps) max(|x0_k|,
    1)`, as ONE `lax.map`: the integration is traced and compiled once for all of them (and once
    more in Broyden's loop), not `n + 1` times. A `vmap` over the `n + 1` points, as before,
    gives bitwise the same numbers, but under the batch's `vmap` it puts the small axis
    innermost: the whole W2 solve was 1.19-1.36x slower with it (`python -m benchmarks --only
    W2R`, benchmarks/README.md, round 9). Forward mode through the scan (the exact
    Jacobian) cost about ten residuals, because XLA computes each carried tangent in its own
    fusion, every one repeating the primal stage chain; the solve is 1.3x faster with
    differences, with the same iteration counts and roots equal to 1e-14 (`benchmarks/README.md`,
    W2R). Only the start of the iteration depends on it: derivatives use the exact Jacobian at
    the root (`_shoot_jvp`).
    """
    steps = _DIFFERENCE_STEP * jnp.maximum(jnp.abs(x0), 1.0)
    points = jnp.concatenate([x0[None], x0[None] + jnp.diag(steps)])
    r = jax.lax.map(fn, points)
    shifts = jnp.diagonal(points[1:]) - x0
    return ((r[1:] - r[0][None]) / shifts[:, None]).T, r[0]


def _small_inverse(m):
    """The inverse of a small matrix: for 1 x 1 to 3 x 3 by its adjugate and determinant.

    Elementwise arithmetic, so that under `vmap` it fuses with the rest of the solve:
    `jnp.linalg.inv` calls LAPACK once per matrix, and the whole W2 solve was 1.14-1.16x
    slower with it (`python -m benchmarks --only W2R`, benchmarks/README.md, round 9). A
    singular matrix gives non-finite entries, as LAPACK's would, and the point is flagged
    `non_finite`. Broyden only needs the start inverse approximately: the root is set by the
    residual and the tolerances. The implicit-function derivative (`_shoot_jvp`) applies it to
    the exact Jacobian at the root, well conditioned on a stable orbit; gradients agree with
    finite differences as before (1.6e-8 and 4.4e-9, W4).
    """
    n = m.shape[-1]
    if n == 1:
        return 1 / m
    if n == 2:
        a, b, c, d = m[0, 0], m[0, 1], m[1, 0], m[1, 1]
        return jnp.stack([jnp.stack([d, -b]), jnp.stack([-c, a])]) / (a * d - b * c)
    if n == 4:
        return _inverse4(m)
    if n != 3:
        return jnp.linalg.inv(m)
    cof = [[m[(i + 1) % 3, (j + 1) % 3] * m[(i + 2) % 3, (j + 2) % 3]
            - m[(i + 1) % 3, (j + 2) % 3] * m[(i + 2) % 3, (j + 1) % 3] for j in range(3)]
           for i in range(3)]
    det = m[0, 0] * cof[0][0] + m[0, 1] * cof[0][1] + m[0, 2] * cof[0][2]
    # The inverse is the transposed cofactor matrix over the determinant.
    return jnp.stack([jnp.stack([cof[j][i] for j in range(3)]) for i in range(3)]) / det


def _inverse4(m):
    """The inverse of a 4 x 4 matrix by its 2 x 2 blocks (Schur complement) in elementwise
    arithmetic: LAPACK, which `jnp.linalg.inv` calls, is not safe to call from the two solver
    threads of a sweep at once (the stretch activation's shooting has four unknowns)."""
    a, b, c, d = m[:2, :2], m[:2, 2:], m[2:, :2], m[2:, 2:]
    ai = _small_inverse(a)
    schur = d - c @ ai @ b
    si = _small_inverse(schur)
    top_right = -ai @ b @ si
    bottom_left = -si @ c @ ai
    top_left = ai - top_right @ c @ ai
    return jnp.concatenate([jnp.concatenate([top_left, top_right], axis=1),
                            jnp.concatenate([bottom_left, si], axis=1)], axis=0)


def _dot(a, b):
    """`a @ b` of two small vectors as explicit products and sums."""
    return sum(a[i] * b[i] for i in range(a.shape[0]))


def _matvec(m, v):
    """`m @ v` of a small matrix as explicit products and sums: under `vmap` a batched `dot`
    of 3 x 3 matrices does not fuse with the elementwise work around it."""
    return jnp.stack([_dot(m[i], v) for i in range(m.shape[0])])


def _broyden(fn, x0, config):
    """Quasi-Newton root of `fn`: a forward-difference Jacobian at the start
    (`_start_jacobian`), then Broyden's rank-one updates of its inverse.

    Every iteration after the first costs one residual evaluation, where Newton's costs a
    residual and a Jacobian (8x as much for three unknowns). From the harmonic-balance start
    it takes about 6 iterations where Newton takes 4, and the solve is about 2.5x faster
    (`benchmarks/README.md`, "What changed in the engine"). Stops when the step is below
    `atol + rtol |x|` (componentwise), or after `max_iterations` iterations.

    **Returns:** the root and `(residual, iterations, step_converged)`, `residual` the
    max-norm residual at the returned root. (Derivatives need the Jacobian at the root, which
    `_shoot_jvp` computes; Broyden's approximation is not it.)
    """

    jac0, r0 = _start_jacobian(fn, x0)
    ref = anchor(x0, r0)  # the counter and flag start batched like x (`_tracing.py`)
    init = _BroydenState(x=x0, residual=r0, iteration=carried_like(0, ref),
                         inverse=_small_inverse(jac0), done=carried_like(False, ref))

    def cond(c):
        return (c.iteration < config.max_iterations) & ~c.done

    def body(c):
        dx = -_matvec(c.inverse, c.residual)
        x1 = c.x + dx
        r1 = fn(x1)
        # "Good" Broyden update of the inverse (Sherman-Morrison form).
        u = _matvec(c.inverse, r1 - c.residual)
        denom = _dot(dx, u)
        inverse = c.inverse + jnp.outer(dx - u, _matvec(c.inverse.T, dx)) / jnp.where(
            denom == 0, 1.0, denom)
        done = jnp.all(jnp.abs(dx) <= config.atol + config.rtol * jnp.abs(c.x))
        return _BroydenState(x=x1, residual=r1, iteration=c.iteration + 1, inverse=inverse,
                             done=done)

    c = jax.lax.while_loop(cond, body, init)
    return c.x, (jnp.max(jnp.abs(c.residual)), c.iteration, c.done)


def harmonic_balance_start(osc, solve_drive):
    """The shooting unknowns' harmonic-balance estimate `x0 = (tau0, p0[, drive])`."""
    tau0, p0, drive = _harmonic_balance(osc, solve_drive)
    return jnp.stack([tau0, p0, drive] if solve_drive else [tau0, p0])


@functools.partial(jax.custom_jvp, nondiff_argnums=(1, 2))
def _shoot(osc, config, solve_drive):
    """Shooting unknowns of the orbit, from the harmonic-balance start; `(x, aux)`."""
    x0 = harmonic_balance_start(osc, solve_drive)
    return _broyden(lambda x: residual(osc, x, config.steps, solve_drive), x0, config)


def refines(config):
    """Whether `config` lets a point be re-solved at a finer resolution."""
    return config.max_substeps > 1 and config.refinements > 0


def _refined(config, substeps):
    return Refined(substeps=substeps, steps=config.steps, max_substeps=config.max_substeps)


@functools.partial(jax.custom_jvp, nondiff_argnums=(3, 4))
def _shoot_refined(osc, substeps, x0, config, solve_drive):
    """`_shoot` at the resolution `Refined(substeps)`, from the start `x0`; `(x, aux)`."""
    res = _refined(config, substeps)
    return _broyden(lambda x: residual(osc, x, res, solve_drive), x0, config)


def _shoot_jvp(config, solve_drive, primals, tangents):
    """Implicit function theorem at the orbit: `dx = -J^-1 (dr/dosc) dosc`.

    `J = dr/dx` and `dr/dosc` are the residual's exact Jacobians at the root
    (`residual_jacobians`: one integration of the orbit with a tangent per column; Broyden's
    approximation is not used for derivatives), taken by the fields whose tangent is not
    symbolically zero only. Both depend on the primal alone, so the tangent is a small
    matrix-vector product: reverse mode transposes that, not an integration, and the solver's
    iterations are never differentiated.
    """
    (osc,), (dosc,) = primals, tangents
    # `_shoot` itself: differentiating this rule again (Hessians) applies the same rule to `x`
    # instead of differentiating the solver's iterations.
    x, aux = _shoot(osc, config, solve_drive)
    return (x, aux), (_root_tangent(osc, dosc, x, config.steps, solve_drive, refines(config)),
                      jax.tree.map(_zero_tangent, aux))


def _root_tangent(osc, dosc, x, steps, solve_drive, refining):
    """`dx = -J^-1 (dr/dosc) dosc` at the root `x` at the resolution `steps`."""
    live = tuple(f for f in present_fields(osc)
                 if not isinstance(getattr(dosc, f), SymbolicZero))
    jac, columns = residual_jacobians(osc, x, steps, solve_drive, live)
    if refining:
        # A point that fails at the floor resolution and is re-solved finer: its discarded
        # coarse root must give a zero tangent, not NaN (a NaN there would leak through the
        # `where` that discards it, as NaN times a zero cotangent).
        finite = jnp.all(jnp.isfinite(jac))
        for column in columns.values():
            finite = finite & jnp.all(jnp.isfinite(column))
        jac = jnp.where(finite, jac, jnp.eye(jac.shape[0], dtype=jac.dtype))
        columns = {f: jnp.where(finite, c, 0.0) for f, c in columns.items()}
    dr = sum((column * getattr(dosc, f) for f, column in columns.items()), jnp.zeros_like(x))
    return -_small_inverse(jac) @ dr


def _shoot_refined_jvp(config, solve_drive, primals, tangents):
    """`_shoot_jvp` at a refined resolution (the start `x0` moves nothing: no tangent)."""
    osc, substeps, x0 = primals
    x, aux = _shoot_refined(osc, substeps, x0, config, solve_drive)
    dx = _root_tangent(osc, tangents[0], x, _refined(config, substeps), solve_drive, True)
    return (x, aux), (dx, jax.tree.map(_zero_tangent, aux))


_shoot.defjvp(_shoot_jvp, symbolic_zeros=True)
_shoot_refined.defjvp(_shoot_refined_jvp, symbolic_zeros=True)


def _zero_tangent(a):
    if jnp.issubdtype(a.dtype, jnp.inexact):
        return jnp.zeros_like(a)
    return np.zeros(a.shape, dtype=jax.dtypes.float0)


def solve_canonical(osc, config=SolverConfig(), *, solve_drive=False):
    """Periodic steady state of one canonical operating point.

    **Arguments:**

    - `osc`: a `CanonicalOscillator`.
    - `config`: a `SolverConfig`.
    - `solve_drive`: if `True`, the drive is unknown and the first-harmonic wing amplitude is
      fixed at 1 (the non-dimensional points, docs/model.md §3).

    **Returns:** a `SteadyState`. Never raises on a failed point: `status` flags it.
    """
    return _steady_state_of(osc, config, solve_drive, _shoot(osc, config, solve_drive))


def solve_canonical_refined(osc, config, substeps, x0, *, solve_drive=False):
    """`solve_canonical` at the resolution `Refined(substeps)` (`config.steps` steps of
    `substeps` substeps each), started from the unknowns `x0`."""
    x0 = jax.lax.stop_gradient(x0)
    shot = _shoot_refined(osc, substeps, x0, config, solve_drive)
    return _steady_state_of(osc, config, solve_drive, shot)


def _steady_state_of(osc, config, solve_drive, shot):
    x, (res, iters, step_ok) = shot
    finite = jnp.all(jnp.isfinite(x)) & jnp.isfinite(res)
    ok = step_ok & (res <= config.residual_tol)
    status = Status.where(finite, Status.where(ok, Status.converged, Status.not_converged),
                          Status.non_finite)
    solved = osc.with_drive(x[2]) if solve_drive else osc
    if osc.friction is not None:
        # The orbit assumes the wing leaves each reversal in the direction it travels; where
        # the friction holds it there instead, the orbit is not the motion (docs/model.md §5.11).
        margin = solved.sticking_margin((jnp.sin(x[0]), jnp.cos(x[0])), x[1])
        status = Status.where((status == Status.converged) & ~(margin > 0), Status.sticking,
                              status)
    return SteadyState(
        oscillator=solved,
        phase_start=x[0],
        angle_start=x[1],
        status=status,
        residual=res,
        iterations=iters,
    )


def steady_state(model, config=SolverConfig()):
    """The periodic steady state of a model's operating point, as a `SteadyState` (the orbit in
    the canonical form of docs/model.md §5; `solve_point` turns it into observables).

    **Arguments:**

    - `model`: a `SeriesSpringWing`, `ParallelSpringWing`, `NondimensionalSeries` or
      `NondimensionalParallel` of scalars.
    - `config`: a `SolverConfig`.
    """
    require_point(model)
    return solve_canonical(model.canonical(), config, solve_drive=model.solve_drive)
