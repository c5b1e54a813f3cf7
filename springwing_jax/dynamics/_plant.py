"""The equation a transient integrates: a model's canonical form with a time-varying drive.

In drive-phase time `tau = w0 t` (w0 the model's drive frequency) and with the wing angle in
units of the model's angle scale `s` (`th = s p`), both models read (paper, equations of the
series and parallel systems; `docs/model.md`, "Canonical form")

    series:   p'' = K (m - p) + (gamma K / r)(m' - p') - c |w| w
    parallel: p'' = D sin(phi) - K p - (gamma K / r) p' - c |w| w

with the drive `D(tau) sin(phi(tau))` (motor angle `m` for series, applied torque for parallel)
given by a schedule, `r = phi'` the drive frequency in units of `w0` (the hysteretic damping
`gamma k / w` follows the current drive frequency) and `w` the wing's velocity relative to the
air, `w = p' - u cos(s p)`, `u = U / (r_f w0 s)` the external flow (zero without flow).

A Coulomb friction `mu sign(p')` (`docs/model.md` §2.5; `mu = f / (I w0^2 s)`) makes the plant a
hybrid system, integrated exactly, without smoothing: its state carries the mode (`+1`, `-1`
sliding, `0` stuck), the vector field of a mode is smooth, and `_simulate._hybrid` switches
modes at events (a velocity zero; the net torque reaching the friction while stuck). A stuck
wing has `p' = p'' = 0` while `|R| <= mu`, `R` the acceleration of everything else.
"""

import equinox as eqx
import jax.numpy as jnp

from ..models._base import _KEY as _PARAMETER_KEY
from ..models._base import require_point

# Layout of the transient state (an array): dynamics, then integrals used by the observables.
# (No rectified motor work: `max(P, 0)` has a kink at every sign change of the power, which
# would cost the error control more steps than all the velocity reversals.)
ANGLE, VELOCITY, WORK_MOTOR, WORK_AERO, WORK_STRUCT, FOURIER_SIN, FOURIER_COS = range(7)
SIZE = 7
# With a Coulomb friction: its work, and the sliding mode (`+1`, `-1`, or `0` stuck; rate zero,
# set between the segments of the hybrid integration, `_simulate._hybrid`).
WORK_FRICTION, MODE = 7, 8
SIZE_FRICTION = 9


class Plant(eqx.Module):
    """Canonical coefficients of one model plus the unit conversions back to the model's units.

    **Fields:** `stiffness` `K`, `loss` `gamma`, `drag` `c`, `drive` `D` (canonical), `flow`
    `u`, `angle_scale` `s` (rad), `omega` (the model's angular drive frequency `w0`; 1 for
    non-dimensional models), `inertia` (1 for non-dimensional models), `amplitude_unit` (model
    units of one canonical drive unit), `series`, `dimensional` (static); the optional
    `friction` `mu` and cubic stiffness `cubic` `K3` (`None` where the model has no such term;
    with `cubic` the spring torque is `K d + K3 d^3` on its deflection `d`).
    """

    stiffness: jnp.ndarray
    loss: jnp.ndarray
    drag: jnp.ndarray
    drive: jnp.ndarray
    flow: jnp.ndarray
    angle_scale: jnp.ndarray
    omega: jnp.ndarray
    inertia: jnp.ndarray
    amplitude_unit: jnp.ndarray
    series: bool = eqx.field(static=True)
    dimensional: bool = eqx.field(static=True)
    friction: jnp.ndarray | None = None
    cubic: jnp.ndarray | None = None

    @property
    def size(self):
        """The length of the transient state: `SIZE`, or `SIZE_FRICTION` with a friction."""
        return SIZE if self.friction is None else SIZE_FRICTION

    @property
    def time_unit(self):
        return 1 / self.omega

    @property
    def torque_unit(self):
        return self.inertia * self.omega**2 * self.angle_scale

    @property
    def work_unit(self):
        return self.torque_unit * self.angle_scale

    def frequency_to_omega(self, frequency):
        """A schedule's frequency (Hz; or a multiple of `w0` for non-dimensional models) as an
        angular frequency in the model's units."""
        if self.dimensional:
            return 2 * jnp.pi * frequency
        return frequency * self.omega

    def schedule(self, drive, tau):
        """`(D, D', phi, r)` of `drive` at drive-phase time `tau`, canonical units."""
        a, da, phase, w = drive.evaluate(
            tau * self.time_unit, self.drive * self.amplitude_unit, self.omega,
            self.frequency_to_omega,
        )
        unit = self.amplitude_unit
        return a / unit, da / (unit * self.omega), phase, w / self.omega

    def torques(self, drive, tau, p, v):
        """Canonical `(motor, aero, structural, elastic, motor_velocity, motor_angle, r, phi)`."""
        d, dd, phase, r = self.schedule(drive, tau)
        sin, cos = jnp.sin(phase), jnp.cos(phase)
        rel = v - self.flow * jnp.cos(self.angle_scale * p)
        aero = self.drag * jnp.abs(rel) * rel
        damping = self.loss * self.stiffness / r
        if self.series:
            m, mdot = d * sin, dd * sin + d * r * cos
            elastic = self.stiffness * (m - p)
            if self.cubic is not None:
                elastic = elastic + self.cubic * (m - p) ** 3
            structural = damping * (mdot - v)
            motor = elastic + structural
        else:
            m, mdot = d * sin, v
            elastic = self.stiffness * p
            if self.cubic is not None:
                elastic = elastic + self.cubic * p**3
            structural = damping * v
            motor = m
        return motor, aero, structural, elastic, mdot, m, phase

    def acceleration(self, drive, tau, p, v, mode=None):
        """`p''`; with a friction, in the sliding or stuck `mode` (`+1`, `-1`, `0`)."""
        motor, aero, structural, elastic, _, _, _ = self.torques(drive, tau, p, v)
        if self.series:
            acc = motor - aero
        else:
            acc = motor - elastic - structural - aero
        if self.friction is None:
            return acc
        return jnp.where(mode != 0, acc - self.friction * mode, 0.0)

    def rest_acceleration(self, drive, tau, p):
        """`R`: the acceleration without the friction of a wing at rest at `p`."""
        motor, aero, structural, elastic, _, _, _ = self.torques(drive, tau, p, 0.0 * p)
        if self.series:
            return motor - aero
        return motor - elastic - structural - aero

    def vector_field(self, tau, y, drive):
        """Right-hand side of the transient state (signature of `diffrax.ODETerm`)."""
        p, v = y[ANGLE], y[VELOCITY]
        motor, aero, structural, elastic, mdot, _, phase = self.torques(drive, tau, p, v)
        acc = motor - aero if self.series else motor - elastic - structural - aero
        power = motor * mdot
        struct_power = structural * ((mdot - v) if self.series else v)
        rates = [v, acc, power, aero * v, struct_power, p * jnp.sin(phase), p * jnp.cos(phase)]
        if self.friction is not None:
            mode = y[MODE]
            rates[1] = jnp.where(mode != 0, acc - self.friction * mode, 0.0)
            rates += [self.friction * mode * v, jnp.zeros_like(v)]
        return jnp.stack(rates)


def _flow_parameter(unit, description, *, signed):
    """A `Flow` field declared as a model parameter (`models.parameter`: unit, description),
    plus `signed`: any finite value (else strictly positive). Sweep keys `flow_<name>` and their
    units are read from these declarations."""
    return eqx.field(metadata={_PARAMETER_KEY: dict(
        unit=unit, description=description, nonnegative=False, signed=signed)})


class Flow(eqx.Module):
    """A steady external flow of speed `speed` (m/s) directed at the wing, taken at the radius
    `radius` (m): the drag acts on the wing's velocity relative to the air,
    `w = th' - (speed / radius) cos(th)` (`cos th` the flow's component normal to a wing at
    angle `th`), aero torque `Gamma |w| w` (`docs/model.md` §5.9, eq. (M28)). The speed is
    signed: positive when the air moves the way the wing angle increases (a wing moving that
    way meets a smaller relative velocity); `-U` gives the mirror orbit of `U` (stroke offset
    of the opposite sign, the same amplitude, phase and works). Dimensional models only; the
    non-dimensional flow ratio is `speed / (radius w th0)`."""

    speed: jnp.ndarray = _flow_parameter(
        "m/s", "external flow speed U at the wing (signed: positive along increasing wing angle)",
        signed=True)
    radius: jnp.ndarray = _flow_parameter(
        "m", "radius r_f at which the flow meets the wing", signed=False)

    def __check_init__(self):
        import jax
        import numpy as np

        for name in ("speed", "radius"):
            value = getattr(self, name)
            if isinstance(value, jax.core.Tracer):
                continue
            arr = np.asarray(value, dtype=float)
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"flow.{name} must be finite, got {arr.ravel()[0]!r}")
            if name == "radius" and not np.all(arr > 0):
                raise ValueError(f"flow.radius must be positive, got "
                                 f"{float(arr[~(arr > 0)].ravel()[0])!r}")


def plant_of(model, drive_value, flow=None):
    """The `Plant` of a model; `drive_value` its canonical drive (1 for dimensional models, the
    solved forcing amplitude for non-dimensional ones); `flow` an optional `Flow`."""
    require_point(model)
    osc = model.canonical()
    if flow is not None and not model.dimensional:
        raise ValueError("flow: an external flow needs a dimensional model (the flow ratio "
                         "depends on the wing amplitude in radians)")
    if flow is not None and osc.friction is not None:
        raise ValueError("flow: the external-flow transient and orbit have no friction term; "
                         "give the model no friction")
    if model.dimensional:
        w0 = model.omega
        inertia = model.inertia
        unit = model.angle_scale() if model.series else model.torque_amplitude
    else:
        w0 = inertia = unit = jnp.ones_like(osc.stiffness)
    s = model.angle_scale()
    u = jnp.zeros_like(osc.stiffness) if flow is None else (
        flow.speed / (flow.radius * w0 * s))
    return Plant(
        stiffness=osc.stiffness, loss=osc.loss, drag=osc.drag,
        drive=jnp.asarray(drive_value, float) + 0 * osc.stiffness, flow=u, angle_scale=s,
        omega=w0, inertia=inertia, amplitude_unit=unit, series=model.series,
        dimensional=model.dimensional, friction=osc.friction, cubic=osc.cubic,
    )
