"""The parallel spring-wing system (docs/model.md eq. (M1))."""

import jax.numpy as jnp
from jaxtyping import ArrayLike, Real

from .._canonical import CanonicalOscillator
from ._base import AbstractDimensional, parameter


class ParallelSpringWing(AbstractDimensional):
    """Dimensional parallel system: the torque acts on the wing, the spring to ground.

    `I th'' + k th + (gamma k / w) th' + Gamma |th'| th' = T0 sin(w t)`.

    **Fields** (SI units): `inertia` (kg m^2), `stiffness` (N m/rad), `drag` (N m s^2),
    `loss` (-), `torque_amplitude` `T0` (N m), `frequency` (Hz); keyword-only `friction` `f`
    (N m), a Coulomb torque `f sign(th')` added to the left side (default `None`: no friction
    term; docs/model.md §2.5).

    The canonical angle scale is `s = T0 / (I w^2)`, the angle a free inertia reaches.
    """

    torque_amplitude: Real[ArrayLike, "*batch"] = parameter("N m", "applied torque amplitude T0")
    frequency: Real[ArrayLike, "*batch"] = parameter("Hz", "drive frequency f")

    series = False
    dimensional = True

    def angle_scale(self):
        return self.torque_amplitude / (self.inertia * self.omega**2)

    def work_scale(self):
        return self.inertia * self.omega**2 * self.angle_scale() ** 2

    def canonical(self):
        k_hat = self.stiffness / (self.inertia * self.omega**2)
        c = self.drag * self.angle_scale() / self.inertia
        return CanonicalOscillator(k_hat, self.loss, c, jnp.ones_like(k_hat), series=False,
                                   friction=self.canonical_friction(),
                                   cubic=self.canonical_cubic())
