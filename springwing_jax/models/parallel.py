"""The parallel spring-wing system (docs/model.md eq. (M1)), optionally with a delayed stretch
activation blended with its sine torque (docs/model.md §2.7, eq. (M36))."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike, Real

from .._canonical import CanonicalOscillator, Feedback
from ._base import AbstractDimensional, ParameterError, check_field, parameter
from .stretch import StretchActivation


class ParallelSpringWing(AbstractDimensional):
    """Dimensional parallel system: the torque acts on the wing, the spring to ground.

    `I th'' + k th + (gamma k / w) th' + Gamma |th'| th' = T0 sin(w t)`.

    **Fields** (SI units): `inertia` (kg m^2), `stiffness` (N m/rad), `drag` (N m s^2),
    `loss` (-), `torque_amplitude` `T0` (N m), `frequency` (Hz); keyword-only `friction` `f`
    (N m), a Coulomb torque `f sign(th')` added to the left side (default `None`: no friction
    term; docs/model.md §2.5).

    Keyword-only, the asynchronous drive (docs/model.md §2.7): `stretch_activation`, a
    `StretchActivation(gain, time_to_peak, rate_ratio)` (default `None`: no such term), and
    `sync_fraction` `K_r` in `[0, 1]` (default `None`, read as 0 where there is a stretch
    activation), the blend

    `I th'' + k th + (gamma k / w) th' + Gamma |th'| th' = K_r T0 sin(w_s t) - (1 - K_r) g z`,

    `z` the stretch-activation response to `th'`, `w_s = 2 pi frequency` the synchronous
    drive's frequency and `w` in the structural term the frequency of the motion (the drive's
    where it is locked to it, the emergent one of a self-excited orbit). At `K_r = 0`
    `torque_amplitude` and `frequency` have no effect. *Decision:* only the parallel model
    takes the blend: its drive is a torque on the wing, which the muscle's torque adds to; the
    series model's drive is a prescribed motor angle, to which a muscle torque does not add
    (a muscle in series would be a different model). A model with a stretch activation is solved
    by `solve_self_excited` (not `solve_point`), and takes no friction.

    The canonical angle scale is `s = T0 / (I w^2)`, the angle a free inertia reaches.
    """

    torque_amplitude: Real[ArrayLike, "*batch"] = parameter("N m", "applied torque amplitude T0")
    frequency: Real[ArrayLike, "*batch"] = parameter("Hz", "drive frequency f")
    stretch_activation: StretchActivation | None = eqx.field(default=None, kw_only=True)
    sync_fraction: Real[ArrayLike, "*batch"] | None = eqx.field(default=None, kw_only=True)

    series = False
    dimensional = True

    def __check_init__(self):
        sa = self.stretch_activation
        if sa is None:
            if self.sync_fraction is not None:
                raise ParameterError("sync_fraction", "needs a stretch_activation (the blend of "
                                                      "the sine torque with its feedback)")
            return
        if not isinstance(sa, StretchActivation):
            raise ParameterError("stretch_activation",
                                 f"must be a StretchActivation, got {type(sa).__name__}")
        if self.friction is not None:
            raise ParameterError("friction", "is not supported with a stretch_activation")
        if self.cubic_stiffness is not None:
            raise ParameterError("cubic_stiffness",
                                 "is not supported with a stretch_activation")
        if self.sync_fraction is not None:
            check_field("sync_fraction", self.sync_fraction, nonnegative=True)
            if not isinstance(self.sync_fraction, jax.core.Tracer):
                arr = np.asarray(self.sync_fraction, dtype=float)
                if not np.all(arr <= 1):
                    raise ParameterError("sync_fraction",
                                         f"must be in [0, 1], got {float(arr.max())!r}")

    @property
    def blend(self):
        """`K_r`: the synchronous share of the drive (0 where `sync_fraction` is `None`)."""
        if self.sync_fraction is None:
            return jnp.zeros_like(jnp.asarray(self.inertia, float))
        return jnp.asarray(self.sync_fraction, float)

    @property
    def natural_omega(self):
        """`w_n = sqrt(k / I)` (rad/s)."""
        return jnp.sqrt(self.stiffness / self.inertia)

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

    def _feedback_at(self, w):
        """The canonical `Feedback` on a clock of `w` rad/s: `G = (1 - K_r) g / (I w)`,
        `a3 = r3 / w`, `a4 = r4 / w`."""
        sa = self.stretch_activation
        r3, r4 = sa.rates()
        gain = (1 - self.blend) * sa.gain / (self.inertia * w)
        return Feedback(gain, r3 / w, r4 / w)

    def canonical_blended(self):
        """The canonical oscillator of the blended drive on the synchronous drive's clock
        (`w_s`), angle scale `s = T0 / (I w_s^2)`: drive `K_r`, feedback `(1 - K_r) g`. At
        `K_r = 1` its wing equation is `canonical()`'s (drive 1, feedback gain 0)."""
        k_hat = self.stiffness / (self.inertia * self.omega**2)
        c = self.drag * self.angle_scale() / self.inertia
        return CanonicalOscillator(k_hat, self.loss, c, self.blend * jnp.ones_like(k_hat),
                                   series=False, feedback=self._feedback_at(self.omega))

    def canonical_autonomous(self):
        """The canonical oscillator of the asynchronous drive alone (no sine; feedback
        `(1 - K_r) g`) on the natural frequency's clock (`w_n`), angle scale 1 rad: `K = 1`,
        `c = Gamma / I`. Its orbit's frequency and amplitude are solved in these units."""
        w = self.natural_omega
        k_hat = self.stiffness / (self.inertia * w**2)
        c = self.drag / self.inertia
        return CanonicalOscillator(k_hat, self.loss, c, jnp.zeros_like(k_hat), series=False,
                                   feedback=self._feedback_at(w))
