"""Shooting for the oscillator with the stretch-activation feedback (docs/model.md §5.13):
the orbit locked to a drive, and the autonomous (self-excited) orbit whose frequency is unknown.

The sibling of `_steady.py`'s forced shooting, sharing its pieces: the half-period flow
(`_flow.half_period`, the filter's two states carried last), the half-wave residual
(`_residual.filtered_residual`), the harmonic-balance idea for the start, Broyden's loop
(`_steady._broyden`) and the implicit-function derivative at the root. The system is odd in
its state and its drive odd-harmonic, so the orbit is half-wave symmetric with the filter too,
`y(tau + pi) = -y(tau)`, and one half period is shot:

- **forced** (a drive at the clock's frequency, `0 < K_r <= 1`): unknowns
  `x = (tau0, p0, q0, r0)`, the drive phase of a velocity reversal, the angle there and the
  filter states there;
- **autonomous** (`K_r = 0`, no drive): the phase is free, so the velocity reversal is put at
  `tau = 0` (the phase condition), and the frequency takes the phase's place:
  `x = (p0, q0, r0, nu)`, `nu` the orbit's frequency in units of the oscillator's clock
  (`CanonicalOscillator.at_frequency`).

Both residuals are `(p + p0, p', q + q0, r + r0) / p0` at the half period's end, so that the
rest state (`p0 = 0`, which solves the undivided residual of an autonomous system at any
frequency) is no root.
"""

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
from jax.flatten_util import ravel_pytree

from ._canonical import CanonicalOscillator
from ._integrate import Refined
from ._residual import filtered_residual
from ._steady import SolverConfig, Status, _broyden, _small_inverse, _zero_tangent


class FilteredOrbit(eqx.Module):
    """The periodic orbit of an oscillator with the stretch-activation feedback.

    **Fields:**

    - `oscillator`: the canonical oscillator on the orbit's own clock and angle scale (for an
      autonomous orbit: `at_frequency(frequency)` of the one solved, its angle scaled by
      `scale`; for a forced one: the one solved).
    - `phase_start`, `angle_start`: drive phase `tau0` and angle `p0` of the velocity reversal
      that starts the period (`tau0 = 0` for an autonomous orbit).
    - `filter_start`: the filter states `(q0, r0)` there (a pair of scalars).
    - `frequency`: the orbit's frequency in units of the solved oscillator's clock (1 for a
      forced orbit).
    - `scale`: the angle unit of `oscillator` in units of the solved oscillator's (1 forced).
    - `status`: a `Status` item (`quiescent`: an autonomous system whose rest state is stable).
    - `residual`, `iterations`: as for `SteadyState`.
    - `unknowns`: the shooting unknowns at the root (`x0` of a restart of the same solve).
    """

    oscillator: CanonicalOscillator
    phase_start: jnp.ndarray
    angle_start: jnp.ndarray
    filter_start: tuple
    frequency: jnp.ndarray
    scale: jnp.ndarray
    status: Status
    residual: jnp.ndarray
    iterations: jnp.ndarray
    unknowns: jnp.ndarray

    @property
    def converged(self):
        return self.status == Status.converged


def _complex(re, im=None):
    """A complex array from real parts (explicit: no implicit real-complex promotion)."""
    return jax.lax.complex(re, jnp.zeros_like(re) if im is None else im)


def _filter_transfer(fb):
    """`H(i) = a3 a4 / ((i + a3)(i + a4))` of the filter at unit frequency (canonical)."""
    one = jnp.ones_like(fb.rise)
    return _complex(fb.rise * fb.decay) / (_complex(fb.rise, one) * _complex(fb.decay, one))


def _filter_phasors(fb, angle_phasor):
    """`(Q, R)` of the filter states on `p = Im(P e^{i tau})` at unit frequency:
    `q = H(i) p'`, `r = q'`."""
    i = _complex(jnp.zeros_like(fb.rise), jnp.ones_like(fb.rise))
    q = _filter_transfer(fb) * i * angle_phasor
    return q, i * q


def forced_start(osc):
    """Harmonic-balance estimate of the forced orbit's unknowns `(tau0, p0, q0, r0)`.

    With `p = G sin(tau + psi)` the drag's first harmonic is `(8 c G / 3 pi) p'` and the
    feedback's `G_f H(i) p'`, so `Z(G) = (K - 1 + G_f Re iH) + i (gamma K + beta G + G_f Im iH)`,
    `beta = 8 c / 3 pi`, and `G |Z(G)| = D`: Newton from above, where the function increases
    (`G (d0 + beta G) >= D`, `d0 = gamma K + G_f Im iH`, bounds the largest root).
    """
    fb = osc.feedback
    h = _filter_transfer(fb)
    ih = _complex(-jnp.imag(h), jnp.real(h))  # i H(i)
    beta = 8 * osc.drag / (3 * jnp.pi)
    real = osc.stiffness - 1 + fb.gain * jnp.real(ih)
    d0 = osc.loss * osc.stiffness + fb.gain * jnp.imag(ih)
    force = jnp.abs(osc.drive)
    safe_beta = jnp.maximum(beta, 1e-300)
    upper = (-d0 + jnp.sqrt(d0**2 + 4 * safe_beta * force)) / (2 * safe_beta)
    linear = force / jnp.sqrt(real**2 + d0**2 + 1e-300)
    gain = jnp.where(d0 >= 0, jnp.minimum(upper, linear), upper)
    def newton(_, gain):
        damping = d0 + beta * gain
        g = gain**2 * (real**2 + damping**2) - force**2
        dg = 2 * gain * (real**2 + damping**2) + 2 * gain**2 * damping * beta
        step = g / jnp.where(dg > 0, dg, 1.0)
        return jnp.where(gain - step > 0, gain - step, 0.5 * gain)

    gain = jax.lax.fori_loop(0, 40, newton, gain)
    psi = -jnp.angle(jax.lax.complex(real, d0 + beta * gain))  # the phase of D / Z
    tau0 = jnp.pi / 2 - psi
    q, r = _filter_phasors(fb, _complex(gain * jnp.cos(psi), gain * jnp.sin(psi)))
    turn = _complex(jnp.cos(tau0), jnp.sin(tau0))
    return jnp.stack([tau0, gain, jnp.imag(q * turn), jnp.imag(r * turn)])


def _autonomous_real_part(osc, nu):
    """`K - nu^2 + G_f a3 a4 (a3 + a4) nu^2 / ((a3^2 + nu^2)(a4^2 + nu^2))`: the real part of
    the linear impedance at frequency `nu` (clock units), whose root is the oscillation's
    frequency in the describing-function approximation."""
    fb = osc.feedback
    a3, a4 = fb.rise, fb.decay
    den = (a3**2 + nu**2) * (a4**2 + nu**2)
    return osc.stiffness - nu**2 + fb.gain * a3 * a4 * (a3 + a4) * nu**2 / den


def rest_damping(osc, iterations=60):
    """`(nu, d)`: the describing-function frequency of the autonomous oscillator (clock units)
    and the net linear damping there, `d = gamma K + G_f a3 a4 nu (a3 a4 - nu^2) / D`,
    `D = (a3^2 + nu^2)(a4^2 + nu^2)` (canonical torque per unit velocity): the rest state is
    stable where `d > 0` and self-excites where `d < 0` (docs/model.md eq. (M37)).

    `nu` solves the real part of the impedance (`_autonomous_real_part`), bracketed in
    `[0, sqrt(K + G_f a3 a4 / (a3 + a4))]` (the feedback's stiffness is at most
    `G_f a3 a4 / (a3 + a4)`) and bisected (`iterations` halvings).
    """
    fb = osc.feedback
    a3, a4 = fb.rise, fb.decay
    top = jnp.sqrt(osc.stiffness + fb.gain * a3 * a4 / (a3 + a4)) * (1 + 1e-12)
    def halve(_, bracket):
        lo, hi = bracket
        mid = 0.5 * (lo + hi)
        positive = _autonomous_real_part(osc, mid) > 0
        return jnp.where(positive, mid, lo), jnp.where(positive, hi, mid)

    # The bracket carries no derivative: `nu` is then one implicit-function step from the
    # bisection's point (the root's derivative, without differentiating the iterations).
    top = jax.lax.stop_gradient(top)
    lo, hi = jax.lax.fori_loop(0, iterations, halve, (jnp.zeros_like(top), top))
    nu = 0.5 * (lo + hi)
    value, slope = jax.jvp(lambda n: _autonomous_real_part(osc, n), (nu,), (jnp.ones_like(nu),))
    slope = jax.lax.stop_gradient(slope)
    nu = nu - jnp.where(slope != 0, value / jnp.where(slope != 0, slope, 1.0), 0.0)
    den = (a3**2 + nu**2) * (a4**2 + nu**2)
    return nu, osc.loss * osc.stiffness + fb.gain * a3 * a4 * nu * (a3 * a4 - nu**2) / den


def autonomous_estimate(osc):
    """Describing-function estimate `(nu, A)` of the autonomous orbit: frequency (clock units)
    and first-harmonic amplitude (units of the oscillator's angle scale), the drag balancing
    the net linear damping `d` (`rest_damping`): `A = -d / (beta nu^2)`, `beta = 8 c / 3 pi`.
    `A <= 0` where the rest state is stable (the onset is `A = 0`)."""
    nu, damping = rest_damping(osc)
    beta = 8 * osc.drag / (3 * jnp.pi)
    return nu, -damping / (beta * nu**2)


def _rescaled(osc, nu, amplitude):
    """The autonomous `osc` on a clock `nu` times faster, its angle in units of `amplitude`
    (the drag `c = Gamma s / I` scales with the angle unit; the filter is linear)."""
    faster = osc.at_frequency(nu)
    return eqx.tree_at(lambda o: o.drag, faster, faster.drag * amplitude)


def autonomous_start(osc):
    """`(reference, x0, oscillating)`: the oscillator rescaled to the describing-function
    estimate's frequency and amplitude (so that its unknowns are O(1): `nu ~ 1`, `p0 ~ 1`), the
    start `x0 = (p0, q0, r0, nu)` there, and whether the estimate oscillates (`A > 0`, the rest
    state unstable). The rescaling is held constant for derivatives (the orbit does not depend
    on it)."""
    nu, amplitude = jax.lax.stop_gradient(autonomous_estimate(osc))
    oscillating = jnp.isfinite(nu) & jnp.isfinite(amplitude) & (amplitude > 0) & (nu > 0)
    nu = jnp.where(oscillating, nu, 1.0)
    amplitude = jnp.where(oscillating, amplitude, 1.0)
    ref = _rescaled(osc, nu, amplitude)
    # p = cos(tau): the reversal at tau = 0, p = Im(i e^{i tau}).
    q, r = _filter_phasors(ref.feedback, _complex(jnp.zeros_like(nu), jnp.ones_like(nu)))
    one = jnp.ones_like(nu)
    x0 = jnp.stack([one, jnp.imag(q) * one, jnp.imag(r) * one, one])
    return (ref, nu, amplitude), x0, oscillating


def _residual(osc, x, steps, autonomous):
    if autonomous:
        return filtered_residual(osc.at_frequency(x[3]), jnp.zeros_like(x[0]), x[0],
                                 (x[1], x[2]), steps)
    return filtered_residual(osc, x[0], x[1], (x[2], x[3]), steps)


def _resolution(config, substeps):
    if substeps is None:
        return config.steps
    return Refined(substeps=substeps, steps=config.steps, max_substeps=config.max_substeps)


@functools.partial(jax.custom_jvp, nondiff_argnums=(3, 4))
def _shoot(osc, substeps, x0, config, autonomous):
    """Broyden on the filtered residual from `x0`; `(x, (residual, iterations, step_ok))`."""
    steps = _resolution(config, substeps)
    return _broyden(lambda x: _residual(osc, x, steps, autonomous), x0, config)


@_shoot.defjvp
def _shoot_jvp(config, autonomous, primals, tangents):
    """Implicit function theorem at the root: `dx = -J^-1 (dr/dosc) dosc`, `J = dr/dx` by forward
    mode through the half period at the root (the map's exact derivative); the start `x0` and
    the resolution move nothing. A non-finite Jacobian (a coarse root discarded by a
    refinement) gives a zero tangent, not NaN."""
    osc, substeps, x0 = primals
    dosc = tangents[0]
    x, aux = _shoot(osc, substeps, x0, config, autonomous)
    steps = _resolution(config, substeps)
    # Both Jacobians from the primal alone (the oscillator's fields flattened to one vector),
    # so that the tangent is a matrix-vector product: reverse mode transposes that, not an
    # integration.
    fields, static = eqx.partition(osc, eqx.is_inexact_array)
    theta, unravel = ravel_pytree(fields)
    dtheta, _ = ravel_pytree(eqx.filter(dosc, eqx.is_inexact_array))
    jac = jax.jacfwd(lambda xx: _residual(osc, xx, steps, autonomous))(x)
    columns = jax.jacfwd(lambda th: _residual(eqx.combine(unravel(th), static), x, steps,
                                              autonomous))(theta)
    finite = jnp.all(jnp.isfinite(jac)) & jnp.all(jnp.isfinite(columns))
    jac = jnp.where(finite, jac, jnp.eye(jac.shape[0], dtype=jac.dtype))
    columns = jnp.where(finite, columns, 0.0)
    dx = -_small_inverse(jac) @ (columns @ dtheta)
    return (x, aux), (dx, jax.tree.map(_zero_tangent, aux))


def _status(config, x, res, step_ok):
    finite = jnp.all(jnp.isfinite(x)) & jnp.isfinite(res)
    ok = step_ok & (res <= config.residual_tol)
    return Status.where(finite, Status.where(ok, Status.converged, Status.not_converged),
                        Status.non_finite)


def solve_forced(osc, config=SolverConfig(), *, substeps=None, x0=None):
    """The orbit of a forced oscillator with the feedback, locked to its drive (the clock's
    frequency): a `FilteredOrbit`. From the harmonic-balance start, or from `x0`; at the floor
    resolution, or at `Refined(substeps)`. Never raises: `status` flags a failure."""
    x0 = forced_start(osc) if x0 is None else jax.lax.stop_gradient(x0)
    x, (res, iters, step_ok) = _shoot(osc, substeps, x0, config, False)
    one = jnp.ones_like(x[0])
    return FilteredOrbit(oscillator=osc, phase_start=x[0], angle_start=x[1],
                         filter_start=(x[2], x[3]), frequency=one, scale=one,
                         status=_status(config, x, res, step_ok), residual=res,
                         iterations=iters, unknowns=x)


def solve_autonomous(osc, config=SolverConfig(), *, substeps=None, x0=None):
    """The self-excited orbit of an autonomous oscillator with the feedback (no drive): a
    `FilteredOrbit` whose `frequency` is the emergent frequency in units of the oscillator's
    clock. Where the describing-function estimate says the rest state is stable the status is
    `quiescent` (the supercritical onset: the drag only grows with amplitude, so no cycle
    coexists with a stable rest state; docs/model.md §5.13). `x0` (optional) restarts from
    the unknowns of an earlier solve of the same oscillator (`FilteredOrbit.unknowns`)."""
    (ref, nu_ref, amp_ref), start, oscillating = autonomous_start(osc)
    if x0 is not None:
        start = jax.lax.stop_gradient(x0)
    x, (res, iters, step_ok) = _shoot(ref, substeps, start, config, True)
    status = _status(config, x, res, step_ok)
    status = Status.where(oscillating, status, Status.quiescent)
    # a limit cycle of positive amplitude at a positive frequency; the sign of p0 is free
    status = Status.where((status == Status.converged) & ~((x[0] > 0) & (x[3] > 0)),
                          Status.not_converged, status)
    return FilteredOrbit(oscillator=ref.at_frequency(x[3]), phase_start=jnp.zeros_like(x[0]),
                         angle_start=x[0], filter_start=(x[1], x[2]),
                         frequency=nu_ref * x[3], scale=amp_ref, status=status, residual=res,
                         iterations=iters, unknowns=x)
