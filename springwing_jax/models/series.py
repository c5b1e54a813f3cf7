"""The series spring-wing system (spec section 1, paper eq. for the series model)."""

import jax.numpy as jnp

from .._canonical import CanonicalOscillator
from ._base import AbstractSpringWing, check_field


class SeriesSpringWing(AbstractSpringWing):
    """Dimensional series system: the motor drives the wing through the spring.

    `I th'' + Gamma |th'| th' = k (ph - th) + (gamma k / w)(ph' - th')`, `ph = ph0 sin(w t)`.

    **Fields** (SI units; angles in radians):

    - `inertia`: total inertia `I` (kg m^2), wing + transmission + added mass.
    - `stiffness`: series spring stiffness `k` (N m/rad).
    - `drag`: quasi-steady drag torque coefficient `Gamma` (N m s^2).
    - `loss`: structural loss factor `gamma` (-).
    - `motor_amplitude`: motor angle amplitude `ph0` (rad).
    - `frequency`: drive frequency `f` (Hz), `w = 2 pi f`.
    """

    inertia: jnp.ndarray
    stiffness: jnp.ndarray
    drag: jnp.ndarray
    loss: jnp.ndarray
    motor_amplitude: jnp.ndarray
    frequency: jnp.ndarray

    series = True
    dimensional = True

    def __check_init__(self):
        for name in ("inertia", "stiffness", "motor_amplitude", "frequency"):
            check_field(name, getattr(self, name), positive=True)
        for name in ("drag", "loss"):
            check_field(name, getattr(self, name), nonnegative=True)

    @property
    def omega(self):
        return 2 * jnp.pi * self.frequency

    def vector_field(self, t, y, args=None):
        """Dimensional right-hand side for `y = (th, th')`, signature as `diffrax.ODETerm`."""
        th, thdot = y[0], y[1]
        w = self.omega
        ph, phdot = self.motor_amplitude * jnp.sin(w * t), self.motor_amplitude * w * jnp.cos(w * t)
        torque = self.stiffness * (ph - th) + self.loss * self.stiffness / w * (phdot - thdot)
        acc = (torque - self.drag * jnp.abs(thdot) * thdot) / self.inertia
        return jnp.stack([thdot, acc])

    def angle_scale(self):
        return self.motor_amplitude

    def work_scale(self):
        return self.inertia * self.omega**2 * self.motor_amplitude**2

    def canonical(self):
        k_hat = self.stiffness / (self.inertia * self.omega**2)
        c = self.drag * self.motor_amplitude / self.inertia
        return CanonicalOscillator(k_hat, self.loss, c, jnp.ones_like(k_hat), series=True)
