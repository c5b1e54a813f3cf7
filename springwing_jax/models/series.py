"""The series spring-wing system (docs/model.md eq. (M2))."""

import jax.numpy as jnp
from jaxtyping import ArrayLike, Real

from .._canonical import CanonicalOscillator
from ._base import AbstractDimensional, parameter


class SeriesSpringWing(AbstractDimensional):
    """Dimensional series system: the motor drives the wing through the spring.

    `I th'' + Gamma |th'| th' = k (ph - th) + (gamma k / w)(ph' - th')`, `ph = ph0 sin(w t)`.

    **Fields** (SI units; angles in radians):

    - `inertia`: total inertia `I` (kg m^2), wing + transmission + added mass.
    - `stiffness`: series spring stiffness `k` (N m/rad).
    - `drag`: quasi-steady drag torque coefficient `Gamma` (N m s^2).
    - `loss`: structural loss factor `gamma` (-).
    - `motor_amplitude`: motor angle amplitude `ph0` (rad).
    - `frequency`: drive frequency `f` (Hz), `w = 2 pi f`.
    - `friction` (keyword-only): Coulomb bearing friction `f` (N m), a torque `-f sign(th')`
      on the wing added to the left side; default `None`, no friction term (docs/model.md §2.5).
    """

    motor_amplitude: Real[ArrayLike, "*batch"] = parameter("rad", "motor angle amplitude ph0")
    frequency: Real[ArrayLike, "*batch"] = parameter("Hz", "drive frequency f")

    series = True
    dimensional = True

    def angle_scale(self):
        return self.motor_amplitude

    def work_scale(self):
        return self.inertia * self.omega**2 * self.motor_amplitude**2

    def canonical(self):
        k_hat = self.stiffness / (self.inertia * self.omega**2)
        c = self.drag * self.motor_amplitude / self.inertia
        return CanonicalOscillator(k_hat, self.loss, c, jnp.ones_like(k_hat), series=True,
                                   friction=self.canonical_friction(),
                                   cubic=self.canonical_cubic())
