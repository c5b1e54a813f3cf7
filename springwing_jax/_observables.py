"""Observables of a steady period in canonical units (docs/model.md §4).

Everything here is computed over exactly one drive period of the orbit found by `_steady.py`.
Smooth integrals (first-harmonic Fourier coefficients, aero, net motor and structural work) are
extra states of the integration, so they are exact to the order of the Runge-Kutta method. The
RECTIFIED motor work has kinks where the motor power changes sign and has its own quadrature
(`_rectified.py`).
"""

import dataclasses

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ._canonical import ANGLE, VELOCITY, WORK_AERO, WORK_FRICTION, WORK_MOTOR, WORK_STRUCT
from ._floquet import jacobian_of, variations_start, with_variations
from ._flow import first_harmonic, half_period, tableau
from ._integrate import Refined, integrate, steps_of
from ._rectified import rectified_and_net_work, substep_works

# The states whose nodes the observables pass keeps: the angle and velocity, all that the
# rectified work and its check need (the check recomputes the integrator's net motor work per
# interval, `_rectified._integrator_net_work`). Stacking the other nodes is memory traffic for
# nothing (W2R in benchmarks/README.md), and saving the net motor work's cost W2 more than
# recomputing it.
_SAVED_NODES = VELOCITY + 1


class PeriodObservables(eqx.Module):
    """First-harmonic fit and works over one steady period, canonical units.

    Works are in units of `I w^2 s^2` (s the canonical angle scale); their ratios are unitless.
    `half_jacobian` is the half-period Jacobian `d(p, p')(tau0 + pi) / d(p, p')(tau0)` of the
    orbit, whose eigenvalues give its Floquet multipliers (`_floquet.py`); with a friction
    term it includes the saltation at the start reversal. `quadrature_gap` is the rectified
    work's check (`_rectified.rectified_and_net_work`), in work units. `work_friction` is the
    Coulomb friction's work, `None` where the oscillator has no friction term. `min_travel` is the
    smallest `direction * p'` at the nodes relative to the largest `|p'|` (`None` without
    friction, or at a refined resolution, which saves no nodes): negative where the wing
    reverses inside a half period.
    """

    amplitude: jnp.ndarray
    phase: jnp.ndarray
    work_aero: jnp.ndarray
    work_structural: jnp.ndarray
    work_motor_net: jnp.ndarray
    work_motor_positive: jnp.ndarray
    half_jacobian: jnp.ndarray
    quadrature_gap: jnp.ndarray
    work_friction: jnp.ndarray | None = None
    min_travel: jnp.ndarray | None = None

    def _imbalance(self):
        """`W_motor_net - W_aero - W_struct [- W_friction]`, subtracted in that order (a zero
        friction then changes no rounding)."""
        out = self.work_motor_net - self.work_aero - self.work_structural
        if self.work_friction is not None:
            out = out - self.work_friction
        return out

    @property
    def efficiency(self):
        """Dynamic efficiency `eta = W_aero / W_motor+` (docs/model.md §4)."""
        return self.work_aero / self.work_motor_positive

    @property
    def energy_residual(self):
        """`(W_motor_net - W_aero - W_struct [- W_friction]) / W_motor_net`: zero on an exact
        steady period."""
        if self.work_friction is None:
            return (self.work_motor_net - self.work_aero - self.work_structural) / (
                self.work_motor_net)
        return self._imbalance() / self.work_motor_net

    @property
    def quadrature_residual(self):
        """The rectified work's check over `W_motor+`: the net motor work of each interval by
        the rectified work's quadrature against the integrator's, summed with signs over the
        intervals where `P > 0` throughout and in absolute value over those that hold a root
        of `P` (`_rectified._piecewise_works`); zero up to the interpolant's error."""
        return self.quadrature_gap / self.work_motor_positive

    @property
    def error_estimate(self):
        """Estimated relative error of the observables: the larger of the energy balance's and
        the quadrature's residual, both relative to the rectified motor work `W_motor+`, the
        scale of the power integrated (relative to the net work, as `energy_residual` is, a
        nearly undamped wing's balance would measure the cancellation in its tiny net work,
        not the integration's error; docs/model.md §5.10). NaN or inf where not finite."""
        if self.work_friction is None:
            balance = (self.work_motor_net - self.work_aero - self.work_structural) / (
                self.work_motor_positive)
        else:
            balance = self._imbalance() / self.work_motor_positive
        return jnp.maximum(jnp.abs(balance), self.quadrature_residual)


def period_observables(ss, steps):
    """Amplitude, phase and works of the steady period `ss` (a `SteadyState`).

    **Arguments:**

    - `ss`: the `SteadyState`.
    - `steps`: Runge-Kutta steps per half period (as used for the solve), or a `Refined`
      resolution.

    **Returns:** a `PeriodObservables`. Works are doubled from the half period, which is exact
    for the half-wave-symmetric orbit (every integrand is even under `y -> -y, tau -> tau + pi`).
    The observables' states and the variational equation of the Floquet analysis are one
    integration (one scan to trace and compile instead of two).
    """
    p0 = ss.angle_start
    osc = ss.oscillator.from_reversal(p0)
    y0 = (p0,) + (jnp.zeros_like(p0),) * (osc.state_size - 1) + variations_start(p0)
    if isinstance(steps, Refined):
        # No nodes at a refined resolution: the rectified work and its check are summed
        # substep by substep.
        y1, (positive, gap) = integrate(
            with_variations(osc, osc.rates), ss.phase_start, y0, float(np.pi), steps,
            tableau(), accumulate=lambda phase, a, b, h: substep_works(osc, phase, a, b, h))
    else:
        y1, nodes = integrate(with_variations(osc, osc.rates), ss.phase_start, y0,
                              float(np.pi), steps, tableau(), save_nodes=_SAVED_NODES)
        positive, gap = rectified_and_net_work(osc, ss.phase_start, nodes)
    alpha, beta = first_harmonic(y1)
    # In the order the observables were always computed: without a friction term the traced
    # program is the one of earlier releases, operation for operation.
    amplitude = jnp.sqrt(alpha**2 + beta**2)
    phase = jnp.arctan2(beta, alpha)
    works = (2 * y1[WORK_AERO], 2 * y1[WORK_STRUCT], 2 * y1[WORK_MOTOR], 2 * positive)
    jac = jacobian_of(y1)
    gap = 2 * gap
    friction = travel = None
    if osc.friction is not None:
        friction = 2 * y1[WORK_FRICTION]
        sc0 = (jnp.sin(ss.phase_start), jnp.cos(ss.phase_start))
        jac = jac * jnp.stack([jnp.ones_like(p0), osc.reversal_saltation(sc0, p0)])[None, :]
        if not isinstance(steps, Refined):
            v = osc.direction * nodes[VELOCITY]
            travel = jnp.min(v) / jnp.max(jnp.abs(v))
    return PeriodObservables(
        amplitude=amplitude,
        phase=phase,
        work_aero=works[0],
        work_structural=works[1],
        work_motor_net=works[2],
        work_motor_positive=works[3],
        half_jacobian=jac,
        quadrature_gap=gap,
        work_friction=friction,
        min_travel=travel,
    )


def period_timeseries(ss, steps):
    """The steady orbit over one full period at the Runge-Kutta nodes, with its torques.

    **Returns:** a dict of arrays of length `2 * steps + 1` (canonical units): `tau`, `angle`,
    `velocity`, `acceleration`, and torques `aero`, `inertial`, `elastic`, `structural`, `motor`
    (docs/model.md §4), plus `motor_power`, and `friction` (the Coulomb torque `mu sign(p')`,
    as the direction of travel of each half period gives it) where the oscillator has one.
    """
    osc = ss.oscillator
    _, nodes = half_period(osc, ss.phase_start, ss.angle_start, steps, save_nodes=True)
    half = jnp.linspace(0.0, jnp.pi, steps_of(steps) + 1)
    tau = ss.phase_start + jnp.concatenate([half, half[1:] + jnp.pi])
    p = jnp.concatenate([nodes[ANGLE], -nodes[ANGLE][1:]])
    v = jnp.concatenate([nodes[VELOCITY], -nodes[VELOCITY][1:]])
    sc = (jnp.sin(tau), jnp.cos(tau))
    motor, aero, structural, elastic = osc.torques(sc, p, v)
    extra = {}
    if osc.friction is not None:
        # The first half period's direction of travel, reversed on the mirrored second half.
        d = osc.from_reversal(ss.angle_start).direction
        n = steps_of(steps)
        direction = jnp.concatenate([jnp.full((n + 1,), d), jnp.full((n,), -d)])
        osc = dataclasses.replace(osc, direction=direction)
        extra = dict(friction=osc.friction_torque(v))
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
        **extra,
    )
