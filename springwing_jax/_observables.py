"""Observables of a steady period (spec section 3), in canonical units.

Everything here is computed over exactly one drive period of the orbit found by `_steady.py`.
Smooth integrals (first-harmonic Fourier coefficients, aero, net motor and structural work) are
extra states of the integration, so they are exact to the order of the Runge-Kutta method. The
RECTIFIED motor work `integral max(P, 0)` has a kink wherever the motor power changes sign: it is
integrated piecewise, on the quintic Hermite interpolant of the solution between steps, split at
the located roots of `P` (Newton on the interpolant), with Gauss-Legendre quadrature on each
smooth piece. This keeps the efficiency accurate to the integrator's order instead of the first
or second order that a quadrature across the kinks would give.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._canonical import ANGLE, VELOCITY, WORK_AERO, WORK_MOTOR, WORK_STRUCT
from ._steady import first_harmonic, half_period

_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(5)


class PeriodObservables(eqx.Module):
    """First-harmonic fit and works over one steady period, canonical units.

    Works are in units of `I w^2 s^2` (s the canonical angle scale); their ratios are unitless.
    """

    amplitude: jnp.ndarray
    phase: jnp.ndarray
    work_aero: jnp.ndarray
    work_structural: jnp.ndarray
    work_motor_net: jnp.ndarray
    work_motor_positive: jnp.ndarray

    @property
    def efficiency(self):
        """Dynamic efficiency `eta = W_aero / W_motor+` (spec section 3)."""
        return self.work_aero / self.work_motor_positive

    @property
    def energy_residual(self):
        """`(W_motor_net - W_aero - W_struct) / W_motor_net`: zero on an exact steady period."""
        return (self.work_motor_net - self.work_aero - self.work_structural) / self.work_motor_net


def _hermite5(h, p0, v0, a0, p1, v1, a1):
    """Coefficients (ascending powers of the local time) of the quintic Hermite interpolant."""
    # Solve for c3, c4, c5 from the conditions at the right end; closed form.
    d0 = p1 - (p0 + v0 * h + 0.5 * a0 * h**2)
    d1 = v1 - (v0 + a0 * h)
    d2 = a1 - a0
    c3 = (10 * d0 - 4 * d1 * h + 0.5 * d2 * h**2) / h**3
    c4 = (-15 * d0 + 7 * d1 * h - d2 * h**2) / h**4
    c5 = (6 * d0 - 3 * d1 * h + 0.5 * d2 * h**2) / h**5
    return jnp.stack([p0, v0, 0.5 * a0, c3, c4, c5])


def _poly(c, s):
    p = c[5]
    for k in (4, 3, 2, 1, 0):
        p = p * s + c[k]
    dp = 5 * c[5]
    for k in (4, 3, 2, 1):
        dp = dp * s + k * c[k]
    return p, dp


def _sc(tau):
    return jnp.sin(tau), jnp.cos(tau)


def _rectified_motor_work(osc, taus, nodes):
    """`integral max(P, 0) dtau` over the half period, piecewise between the roots of `P`."""
    p, v = nodes[ANGLE], nodes[VELOCITY]
    a = osc.acceleration(_sc(taus), p, v)
    h = taus[1] - taus[0]

    def interval(t0, p0, v0, a0, p1, v1, a1):
        c = _hermite5(h, p0, v0, a0, p1, v1, a1)

        def factors(s):
            q, dq = _poly(c, s)
            return osc.motor_power_factors(_sc(t0 + s), q, dq)

        def power(s):
            f1, f2 = factors(s)
            return f1 * f2

        def root(factor):
            f0, f1 = factor(0.0), factor(h)
            crossing = f0 * f1 < 0
            s = jnp.where(crossing, h * f0 / jnp.where(crossing, f0 - f1, 1.0), h)

            def newton_step(s):
                val, slope = jax.jvp(factor, (s,), (jnp.ones_like(s),))
                s = s - val / jnp.where(slope == 0, 1.0, slope)
                return jnp.clip(jnp.where(crossing, s, h), 0.0, h)

            s = jax.lax.stop_gradient(s)
            for _ in range(5):
                s = jax.lax.stop_gradient(newton_step(s))
            # One last step with derivatives: the root's derivative by the implicit function
            # theorem, without differentiating the iterations. (First derivatives of the work
            # would not need it, since the integrand vanishes at the root; second ones do.)
            return newton_step(s)

        r1 = root(lambda s: factors(s)[0])
        r2 = root(lambda s: factors(s)[1])
        lo, hi = jnp.minimum(r1, r2), jnp.maximum(r1, r2)

        def gauss(a, b):
            mid, half = 0.5 * (a + b), 0.5 * (b - a)
            vals = jax.vmap(power)(mid + half * _GAUSS_X)
            return half * jnp.sum(_GAUSS_W * jnp.maximum(vals, 0.0))

        return gauss(0.0, lo) + gauss(lo, hi) + gauss(hi, h)

    pieces = jax.vmap(interval)(taus[:-1], p[:-1], v[:-1], a[:-1], p[1:], v[1:], a[1:])
    return jnp.sum(pieces)


def period_observables(ss, steps):
    """Amplitude, phase and works of the steady period `ss` (a `SteadyState`).

    **Arguments:**

    - `ss`: the `SteadyState`.
    - `steps`: Runge-Kutta steps per half period (as used for the solve).

    **Returns:** a `PeriodObservables`. Works are doubled from the half period, which is exact
    for the half-wave-symmetric orbit (every integrand is even under `y -> -y, tau -> tau + pi`).
    """
    osc = ss.oscillator
    y1, nodes = half_period(
        osc, ss.phase_start, ss.angle_start, steps, observables=True, save_nodes=True
    )
    alpha, beta = first_harmonic(y1)
    taus = ss.phase_start + jnp.linspace(0.0, jnp.pi, steps + 1)
    return PeriodObservables(
        amplitude=jnp.sqrt(alpha**2 + beta**2),
        phase=jnp.arctan2(beta, alpha),
        work_aero=2 * y1[WORK_AERO],
        work_structural=2 * y1[WORK_STRUCT],
        work_motor_net=2 * y1[WORK_MOTOR],
        work_motor_positive=2 * _rectified_motor_work(osc, taus, nodes),
    )


def period_timeseries(ss, steps):
    """The steady orbit over one full period at the Runge-Kutta nodes, with its torques.

    **Returns:** a dict of arrays of length `2 * steps + 1` (canonical units): `tau`, `angle`,
    `velocity`, `acceleration`, and torques `aero`, `inertial`, `elastic`, `structural`, `motor`
    (spec section 3), plus `motor_power`.
    """
    osc = ss.oscillator
    _, nodes = half_period(osc, ss.phase_start, ss.angle_start, steps, save_nodes=True)
    half = jnp.linspace(0.0, jnp.pi, steps + 1)
    tau = ss.phase_start + jnp.concatenate([half, half[1:] + jnp.pi])
    p = jnp.concatenate([nodes[ANGLE], -nodes[ANGLE][1:]])
    v = jnp.concatenate([nodes[VELOCITY], -nodes[VELOCITY][1:]])
    sc = _sc(tau)
    motor, aero, structural, elastic = osc.torques(sc, p, v)
    acc = osc.acceleration(sc, p, v)
    return dict(
        tau=tau,
        angle=p,
        velocity=v,
        acceleration=acc,
        aero=aero,
        inertial=acc,
        elastic=elastic,
        structural=structural,
        motor=motor,
        motor_power=osc.motor_power(sc, p, v),
    )
