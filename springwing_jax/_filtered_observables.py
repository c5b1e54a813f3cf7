"""Observables of a periodic orbit with the stretch-activation feedback, in canonical units
(docs/model.md §4, §5.13): the first harmonics of the wing angle and of the muscle torque, the
works (the muscle's rectified work on its own quadrature), the error estimate, and the orbit's
Floquet multipliers from the 4 x 4 half-period Jacobian.

The sibling of `_observables.py` for a `FilteredOrbit` (`_autonomous.py`): the same integrals,
as extra states of one integration over the half period (`CanonicalOscillator.rates` with a
`feedback`), the same rectified-work quadrature (`_rectified._piecewise_works`, here with the
muscle torque `D sin tau - G q` and the wing velocity as the two factors, both on quintic
Hermite interpolants), and the same error estimate (the energy balance's and the quadrature's
residuals relative to the rectified work).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._canonical import (
    ANGLE,
    TORQUE_COS,
    TORQUE_SIN,
    VELOCITY,
    WORK_AERO,
    WORK_MOTOR,
    WORK_STRUCT,
)
from ._flow import first_harmonic, half_period, tableau
from ._integrate import Refined, integrate
from ._rectified import _hermite5, _piecewise_works, _poly, _sincos_small


class FilteredObservables(eqx.Module):
    """First harmonics, works and stability of one period of a `FilteredOrbit`, canonical units
    (works in units of `I w^2 s^2` of the orbit's clock `w` and angle scale `s`).

    `phase` is the wing's first-harmonic phase against the clock (`p ~ A sin(tau + phase)`);
    `torque_amplitude` and `torque_phase` are the muscle torque's first harmonic, its phase
    relative to the wing angle's (positive: the torque leads). `half_jacobian` is the 4 x 4
    `d(p, p', q, r)(tau0 + pi) / d(p, p', q, r)(tau0)`.
    """

    amplitude: jnp.ndarray
    phase: jnp.ndarray
    torque_amplitude: jnp.ndarray
    torque_phase: jnp.ndarray
    work_aero: jnp.ndarray
    work_structural: jnp.ndarray
    work_motor_net: jnp.ndarray
    work_motor_positive: jnp.ndarray
    quadrature_gap: jnp.ndarray
    half_jacobian: jnp.ndarray

    @property
    def efficiency(self):
        return self.work_aero / self.work_motor_positive

    @property
    def energy_residual(self):
        return (self.work_motor_net - self.work_aero - self.work_structural) / self.work_motor_net

    @property
    def error_estimate(self):
        """As `PeriodObservables.error_estimate`: the larger of the energy balance's and the
        quadrature's residuals, relative to the rectified muscle work."""
        balance = (self.work_motor_net - self.work_aero - self.work_structural) / (
            self.work_motor_positive)
        return jnp.maximum(jnp.abs(balance), self.quadrature_gap / self.work_motor_positive)


def _parameters_at(osc, sin_n, cos_n, p, v, q, r, h):
    """Per interval between the nodes: the quintic Hermite interpolants of the wing angle and of
    the filter state `q`, the drive phase at the interval start and the torque's coefficients;
    and the two power factors (muscle torque, wing velocity) at the nodes."""
    steps = p.shape[0] - 1
    sc = (sin_n, cos_n)
    muscle = osc.muscle_torque(sc, q)
    acc = muscle - osc.stiffness * p - osc.loss * osc.stiffness * v - osc.drag * jnp.abs(v) * v
    _, rdot = osc.feedback.filter_rates(v, q, r)
    angle = tuple(c[:, None] for c in _hermite5(h, p[:-1], v[:-1], acc[:-1], p[1:], v[1:],
                                                acc[1:]))
    filt = tuple(c[:, None] for c in _hermite5(h, q[:-1], r[:-1], rdot[:-1], q[1:], r[1:],
                                               rdot[1:]))
    coefficients = tuple(jnp.broadcast_to(x, (steps, 1))
                         for x in (osc.drive, osc.feedback.gain))
    params = (angle, filt, sin_n[:-1, None], cos_n[:-1, None], coefficients)
    return params, (muscle, v)


def _factors(params, s):
    """The muscle torque `D sin tau - G q` and the wing velocity at local times `s`."""
    angle, filt, s_start, c_start, (drive, gain) = params
    _, velocity = _poly(angle, s)
    q, _ = _poly(filt, s)
    ss, cs = _sincos_small(s)
    sin = s_start * cs + c_start * ss
    return drive * sin - gain * q, velocity


def _works_of(osc, sin_n, cos_n, y, h):
    """The rectified muscle work and its check (`_rectified.rectified_and_net_work`) over the
    intervals between the nodes `y` (every state)."""
    params, at_nodes = _parameters_at(osc, sin_n, cos_n, y[ANGLE], y[VELOCITY], y[-2], y[-1], h)
    return _piecewise_works(params, at_nodes, h, jnp.diff(y[WORK_MOTOR]), _factors)


def _substep_works(osc, phase, y_start, y_end, h):
    """The rectified muscle work and its check over one (sub)step, as
    `_rectified.substep_works`."""
    sin0, cos0 = phase
    sh, ch = jnp.sin(h), jnp.cos(h)
    sin_n = jnp.stack([sin0, sin0 * ch + cos0 * sh])
    cos_n = jnp.stack([cos0, cos0 * ch - sin0 * sh])
    y = tuple(jnp.stack([a, b]) for a, b in zip(y_start, y_end))
    return _works_of(osc, sin_n, cos_n, y, h)


def _node_phases(tau0, steps):
    offsets = np.pi / steps * np.arange(steps + 1)
    s0, c0 = jnp.sin(tau0), jnp.cos(tau0)
    return s0 * np.cos(offsets) + c0 * np.sin(offsets), c0 * np.cos(offsets) - s0 * np.sin(offsets)


def half_period_jacobian(osc, tau0, start, steps):
    """The 4 x 4 Jacobian of the half-period flow `(p, p', q, r)(tau0) -> (p, p', q, r)(tau0 +
    pi)` at the start `start = (p0, v0, q0, r0)`, by forward mode through the same fixed-step
    Dormand-Prince 8 half period (the discrete map's exact derivative)."""

    def flow(y4):
        zero = jnp.zeros_like(y4[0])
        y0 = (y4[0], y4[1], zero, zero, y4[2], y4[3])
        y1 = integrate(osc.rates, tau0, y0, float(np.pi), steps, tableau())
        return jnp.stack([y1[ANGLE], y1[VELOCITY], y1[-2], y1[-1]])

    return jax.jacfwd(flow)(jnp.stack(start))


def filtered_observables(orbit, steps):
    """Amplitudes, phases, works and the half-period Jacobian of a `FilteredOrbit` at the
    resolution `steps` (an integer, or a `Refined` resolution): a `FilteredObservables`. Works
    are doubled from the half period (every integrand is even under the half-wave symmetry)."""
    osc = orbit.oscillator
    tau0, p0 = orbit.phase_start, orbit.angle_start
    if isinstance(steps, Refined):
        y1, (positive, gap) = integrate(
            osc.rates, tau0, _start(orbit), float(np.pi), steps, tableau(),
            accumulate=lambda phase, a, b, h: _substep_works(osc, phase, a, b, h))
    else:
        y1, nodes = integrate(osc.rates, tau0, _start(orbit), float(np.pi), steps, tableau(),
                              save_nodes=True)
        sin_n, cos_n = _node_phases(tau0, steps)
        positive, gap = _works_of(osc, sin_n, cos_n, nodes, np.pi / steps)
    alpha, beta = first_harmonic(y1)
    t_alpha, t_beta = 2 / jnp.pi * y1[TORQUE_SIN], 2 / jnp.pi * y1[TORQUE_COS]
    phase = jnp.arctan2(beta, alpha)
    torque_phase = jnp.angle(jax.lax.complex(t_alpha, t_beta) / jax.lax.complex(alpha, beta))
    zero = jnp.zeros_like(p0)
    jac = half_period_jacobian(osc, tau0, (p0, zero) + tuple(orbit.filter_start), steps)
    return FilteredObservables(
        amplitude=jnp.sqrt(alpha**2 + beta**2), phase=phase,
        torque_amplitude=jnp.sqrt(t_alpha**2 + t_beta**2), torque_phase=torque_phase,
        work_aero=2 * y1[WORK_AERO], work_structural=2 * y1[WORK_STRUCT],
        work_motor_net=2 * y1[WORK_MOTOR], work_motor_positive=2 * positive,
        quadrature_gap=2 * gap, half_jacobian=jac)


def _start(orbit):
    """The observables pass's start state at the orbit's reversal."""
    osc, p0 = orbit.oscillator, orbit.angle_start
    zero = jnp.zeros_like(p0)
    return (p0,) + (zero,) * (osc.state_size - 3) + tuple(orbit.filter_start)


def multipliers(jac, autonomous):
    """The Floquet multipliers `eig(J)^2` of the orbit (complex, 4), by decreasing modulus; for
    an autonomous orbit the trivial one (along the flow, 1 on an exact orbit) is moved last.
    **Returns:** `(multipliers, trivial)`, `trivial` the one moved last (NaN for a forced
    orbit)."""
    rho = _eigenvalues4(jac) ** 2
    if autonomous:
        k = jnp.argmin(jnp.abs(rho - jnp.ones_like(rho)))
        trivial = rho[k]
        others = jnp.where(jnp.arange(4) == k, jnp.nan + 0j, rho)
    else:
        trivial = jnp.full((), jnp.nan + 0j)
        others = rho
    order = jnp.argsort(-jnp.where(jnp.isnan(others), -1.0, jnp.abs(others)))
    return others[order], trivial


def _eigenvalues4(jac, iterations=200):
    """The four eigenvalues of a real 4 x 4 matrix, without LAPACK (not safe to call from a
    sweep's two solver threads at once): the characteristic polynomial by Faddeev-LeVerrier
    and its roots by the Durand-Kerner iteration (simultaneous Newton, complex, from points on
    a circle that bounds them)."""
    eye = jnp.eye(4, dtype=jac.dtype)
    coeffs = [jnp.ones((), jac.dtype)]
    mk = jnp.zeros_like(jac)
    for k in range(1, 5):
        mk = jac @ mk + coeffs[-1] * eye
        coeffs.append(-jnp.trace(jac @ mk) / k)
    c = [jax.lax.complex(x, jnp.zeros_like(x)) for x in coeffs]  # z^4 + c1 z^3 + ... + c4

    def poly(z):
        out = c[0] * jnp.ones_like(z)
        for ck in c[1:]:
            out = out * z + ck
        return out

    bound = 1 + jnp.max(jnp.abs(jnp.stack(coeffs[1:])))
    seed = jnp.asarray([(0.4 + 0.9j) ** k for k in range(4)])
    z0 = seed * jax.lax.complex(bound, jnp.zeros_like(bound))

    def step(_, z):
        diff = z[:, None] - z[None, :] + jnp.eye(4, dtype=z.dtype)
        return z - poly(z) / jnp.prod(diff, axis=1)

    return jax.lax.fori_loop(0, iterations, step, z0)


def floquet_modulus(rho):
    """The largest modulus among the (non-trivial) multipliers `rho` (NaN entries skipped)."""
    return jnp.max(jnp.where(jnp.isnan(rho), 0.0, jnp.abs(rho)))


def dynamic_start(orbit):
    """`(p0, 0, q0, r0)` of the orbit's start (for the Jacobian)."""
    return (orbit.angle_start, jnp.zeros_like(orbit.angle_start)) + tuple(orbit.filter_start)


def liouville_determinant(orbit, steps):
    """`exp(-integral (gamma K + 2 c |p'| + a3 + a4) dtau)` over a period: the product of the
    four multipliers, by Liouville's formula (a check of the Jacobian)."""
    osc = orbit.oscillator
    _, nodes = half_period(osc, orbit.phase_start, orbit.angle_start, steps, save_nodes=True,
                           filter_start=orbit.filter_start)
    v = jnp.abs(nodes[VELOCITY])
    h = np.pi / steps
    # composite Simpson on the nodes: |p'| is smooth inside the half period
    w = np.ones(steps + 1)
    w[1:-1:2], w[2:-1:2] = 4, 2
    integral = h / 3 * jnp.sum(w * v)
    fb = osc.feedback
    trace = (osc.loss * osc.stiffness + fb.rise + fb.decay) * np.pi + 2 * osc.drag * integral
    return jnp.exp(-2 * trace)

