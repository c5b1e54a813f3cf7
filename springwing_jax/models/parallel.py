"""The parallel spring-wing system (spec section 1)."""

import jax.numpy as jnp

from .._canonical import CanonicalOscillator
from ._base import AbstractSpringWing, check_field


class ParallelSpringWing(AbstractSpringWing):
    """Dimensional parallel system: the torque acts on the wing, the spring to ground.

    `I th'' + k th + (gamma k / w) th' + Gamma |th'| th' = T0 sin(w t)`.

    **Fields** (SI units): `inertia` (kg m^2), `stiffness` (N m/rad), `drag` (N m s^2),
    `loss` (-), `torque_amplitude` `T0` (N m), `frequency` (Hz).

    The canonical angle scale is `s = T0 / (I w^2)`, the angle a free inertia reaches.
    """

    inertia: jnp.ndarray
    stiffness: jnp.ndarray
    drag: jnp.ndarray
    loss: jnp.ndarray
    torque_amplitude: jnp.ndarray
    frequency: jnp.ndarray

    series = False
    dimensional = True

    def __check_init__(self):
        for name in ("inertia", "stiffness", "torque_amplitude", "frequency"):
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
        torque = self.torque_amplitude * jnp.sin(w * t)
        spring = self.stiffness * th + self.loss * self.stiffness / w * thdot
        acc = (torque - spring - self.drag * jnp.abs(thdot) * thdot) / self.inertia
        return jnp.stack([thdot, acc])

    def angle_scale(self):
        return self.torque_amplitude / (self.inertia * self.omega**2)

    def work_scale(self):
        return self.inertia * self.omega**2 * self.angle_scale() ** 2

    def canonical(self):
        k_hat = self.stiffness / (self.inertia * self.omega**2)
        c = self.drag * self.angle_scale() / self.inertia
        return CanonicalOscillator(k_hat, self.loss, c, jnp.ones_like(k_hat), series=False)
