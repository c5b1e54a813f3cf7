"""The canonical (solver-facing) form shared by every model.

Every model of the package, dimensional or not, is integrated in drive-phase time `tau = w t`
with the wing angle scaled by a reference angle `s` (`p = th / s`). Dividing the dimensional
equations of spec section 1 by `I w^2 s` gives, for both models (spec section 2),

    p'' + K p + gamma K p' + c |p'| p' = forcing(tau),

with `K = k / (I w^2)` and `c = Gamma s / I`. The series model drives the spring through the
motor angle `m = D sin(tau)` (in units of `s`): forcing `= K (m + gamma m')`. The parallel
model is driven by the torque `D sin(tau)` (in units of `I w^2 s`). `c = 1 / N_s` where `N_s` is
the Weis-Fogh number built on the scale `s`.

Working in this form keeps every integration well scaled (one period is `2 pi` long and angles
are O(1)) whatever the dimensional units.
"""

import equinox as eqx
import jax.numpy as jnp

# Layout of the integrated state vector. The shooting Newton integrates only the first
# `SHOOTING_SIZE` states; the observables pass integrates all `STATE_SIZE`.
ANGLE, VELOCITY, FOURIER_SIN, FOURIER_COS, WORK_AERO, WORK_MOTOR, WORK_STRUCT = range(7)
SHOOTING_SIZE = 4
STATE_SIZE = 7


class CanonicalOscillator(eqx.Module):
    """`p'' + K p + gamma K p' + c|p'|p' = forcing(tau)`, one operating point.

    **Fields:**

    - `stiffness`: reduced stiffness `K` (-).
    - `loss`: structural loss factor `gamma` (-).
    - `drag`: non-dimensional drag `c` (-).
    - `drive`: drive amplitude `D`: motor angle (series) or torque (parallel), canonical units.
    - `series`: static; `True` for the series model, `False` for the parallel model.
    """

    stiffness: jnp.ndarray
    loss: jnp.ndarray
    drag: jnp.ndarray
    drive: jnp.ndarray
    series: bool = eqx.field(static=True)

    def with_drive(self, drive):
        return eqx.tree_at(lambda o: o.drive, self, drive)

    def drive_unit_forcing(self):
        """Complex amplitude of the forcing per unit drive: forcing = Im(F e^{i tau})."""
        if self.series:
            return self.stiffness * (1.0 + 1j * self.loss)
        return jnp.ones_like(self.stiffness) + 0j

    def motor(self, tau):
        """Motor angle and velocity (series) in units of `s`; unused for the parallel model."""
        return self.drive * jnp.sin(tau), self.drive * jnp.cos(tau)

    def torques(self, tau, p, v):
        """Canonical torques on the wing: (motor, aero, structural part of motor, elastic).

        Motor torque is what the actuator transmits: the series spring's elastic plus structural
        torque `K (m - p) + gamma K (m' - p')`, or the applied torque `D sin tau` (parallel).
        """
        aero = self.drag * jnp.abs(v) * v
        if self.series:
            m, mdot = self.motor(tau)
            elastic = self.stiffness * (m - p)
            structural = self.loss * self.stiffness * (mdot - v)
            motor = elastic + structural
        else:
            elastic = self.stiffness * p
            structural = self.loss * self.stiffness * v
            motor = self.drive * jnp.sin(tau)
        return motor, aero, structural, elastic

    def acceleration(self, tau, p, v):
        motor, aero, structural, elastic = self.torques(tau, p, v)
        if self.series:
            return motor - aero
        return motor - elastic - structural - aero

    def motor_power(self, tau, p, v):
        """Actuator power: torque times MOTOR velocity (series) or wing velocity (parallel)."""
        motor, _, _, _ = self.torques(tau, p, v)
        if self.series:
            _, mdot = self.motor(tau)
            return motor * mdot
        return motor * v

    def motor_power_factors(self, tau, p, v):
        """The two smooth factors whose product is `motor_power`: (torque, velocity).

        The rectified work splits its quadrature at the sign changes of each factor separately;
        locating the roots of the product instead would miss the thin negative lobes where the
        two factors change sign close together.
        """
        motor, _, _, _ = self.torques(tau, p, v)
        if self.series:
            return motor, jnp.cos(tau)
        return jnp.sin(tau), v

    def structural_power(self, tau, p, v):
        """Power dissipated by the hysteretic term: `gamma K (m' - p')^2` or `gamma K p'^2`."""
        if self.series:
            _, mdot = self.motor(tau)
            rate = mdot - v
        else:
            rate = v
        return self.loss * self.stiffness * rate**2

    def vector_field(self, tau, y, args=None):
        """Right-hand side of the augmented state: dynamics, Fourier and work integrals.

        Signature `(t, y, args)` as `diffrax.ODETerm` expects. A state of length
        `SHOOTING_SIZE` carries only the dynamics and the Fourier integrals.
        """
        p, v = y[ANGLE], y[VELOCITY]
        a = self.acceleration(tau, p, v)
        sin, cos = jnp.sin(tau), jnp.cos(tau)
        rates = [v, a, p * sin, p * cos]
        if y.shape[0] == STATE_SIZE:
            rates += [
                self.drag * jnp.abs(v) ** 3,
                self.motor_power(tau, p, v),
                self.structural_power(tau, p, v),
            ]
        return jnp.stack(rates)
