"""The canonical (solver-facing) form shared by every model.

Every model of the package, dimensional or not, is integrated in drive-phase time `tau = w t`
with the wing angle scaled by a reference angle `s` (`p = th / s`). Dividing the dimensional
equations of docs/model.md §2 by `I w^2 s` gives, for both models (docs/model.md §3),

    p'' + K p + gamma K p' + c |p'| p' = forcing(tau),

with `K = k / (I w^2)` and `c = Gamma s / I`. The series model drives the spring through the
motor angle `m = D sin(tau)` (in units of `s`): forcing `= K (m + gamma m')`. The parallel
model is driven by the torque `D sin(tau)` (in units of `I w^2 s`). `c = 1 / N_s` where `N_s` is
the Weis-Fogh number built on the scale `s`.

Working in this form keeps every integration well scaled (one period is `2 pi` long and angles
are O(1)) whatever the dimensional units.
"""

import equinox as eqx
import jax
import jax.numpy as jnp

# Layout of the integrated state (a tuple of scalars: under `vmap` each is one contiguous
# vector). The shooting solve integrates only the first `SHOOTING_SIZE` states; the observables
# pass integrates all `STATE_SIZE`.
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
            return jax.lax.complex(self.stiffness, self.loss * self.stiffness)
        return jax.lax.complex(jnp.ones_like(self.stiffness), jnp.zeros_like(self.stiffness))

    # The drive phase enters only through `sc = (sin tau, cos tau)`; the integrator advances it by
    # rotation instead of evaluating sines at every stage.

    def motor(self, sc):
        """Motor angle and velocity (series) in units of `s`; unused for the parallel model."""
        sin, cos = sc
        return self.drive * sin, self.drive * cos

    def torques(self, sc, p, v):
        """Canonical torques on the wing: (motor, aero, structural, elastic).

        Motor torque is what the actuator transmits: the series spring's elastic plus structural
        torque `K (m - p) + gamma K (m' - p')`, or the applied torque `D sin tau` (parallel).
        """
        aero = self.drag * jnp.abs(v) * v
        if self.series:
            m, mdot = self.motor(sc)
            elastic = self.stiffness * (m - p)
            structural = self.loss * self.stiffness * (mdot - v)
            motor = elastic + structural
        else:
            elastic = self.stiffness * p
            structural = self.loss * self.stiffness * v
            motor = self.drive * sc[0]
        return motor, aero, structural, elastic

    def acceleration(self, sc, p, v):
        motor, aero, structural, elastic = self.torques(sc, p, v)
        if self.series:
            return motor - aero
        return motor - elastic - structural - aero

    def motor_power(self, sc, p, v):
        """Actuator power: torque times MOTOR velocity (series) or wing velocity (parallel)."""
        a, b = self.motor_power_factors(sc, p, v)
        return a * b

    def motor_power_factors(self, sc, p, v):
        """The two smooth factors whose product is `motor_power`: (torque, velocity).

        The rectified work splits its quadrature at the sign changes of each factor separately;
        locating the roots of the product instead would miss the thin negative lobes where the
        two factors change sign close together.
        """
        motor, _, _, _ = self.torques(sc, p, v)
        if self.series:
            return motor, self.motor(sc)[1]
        return motor, v

    def structural_power(self, sc, p, v):
        """Power dissipated by the hysteretic term: `gamma K (m' - p')^2` or `gamma K p'^2`."""
        rate = self.motor(sc)[1] - v if self.series else v
        return self.loss * self.stiffness * rate**2

    def rates(self, sc, y):
        """Right-hand side of the augmented state tuple: dynamics, Fourier and work integrals."""
        p, v = y[ANGLE], y[VELOCITY]
        sin, cos = sc
        out = (v, self.acceleration(sc, p, v), p * sin, p * cos)
        if len(y) == STATE_SIZE:
            out += (
                self.drag * jnp.abs(v) ** 3,
                self.motor_power(sc, p, v),
                self.structural_power(sc, p, v),
            )
        return out

    def vector_field(self, tau, y, args=None):
        """`rates` as an array function of drive phase, with the signature `diffrax.ODETerm`
        expects, for integrating the canonical form with diffrax's own solvers."""
        return jnp.stack(self.rates((jnp.sin(tau), jnp.cos(tau)), tuple(y)))
