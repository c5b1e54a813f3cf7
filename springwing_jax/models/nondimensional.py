"""Non-dimensional operating points `(N, K_hat, gamma)` (spec section 2).

`q'' + K q + gamma K q' + (1/N) |q'| q' = T_hat(tau)` with `q = th / th0`. The wing amplitude is
1 by construction and the forcing amplitude is the unknown that makes it so.
"""

import jax.numpy as jnp

from .._canonical import CanonicalOscillator
from ._base import AbstractSpringWing, check_field


class _AbstractNondimensional(AbstractSpringWing):
    weis_fogh: jnp.ndarray
    reduced_stiffness: jnp.ndarray
    loss: jnp.ndarray

    dimensional = False

    def __check_init__(self):
        check_field("weis_fogh", self.weis_fogh, positive=True)
        check_field("reduced_stiffness", self.reduced_stiffness, positive=True)
        check_field("loss", self.loss, nonnegative=True)

    def angle_scale(self):
        return jnp.ones_like(self.weis_fogh)

    def work_scale(self):
        return jnp.ones_like(self.weis_fogh)

    def canonical(self):
        k = jnp.asarray(self.reduced_stiffness, dtype=float)
        return CanonicalOscillator(
            k, jnp.asarray(self.loss, float), 1 / self.weis_fogh, jnp.ones_like(k), self.series
        )


class NondimensionalSeries(_AbstractNondimensional):
    """Series point at Weis-Fogh number `N`, reduced stiffness `K_hat`, loss factor `gamma`.

    Forcing `T_hat = K (A sin tau + gamma A cos tau)`; the solved `A = ph0 / th0 = 1 / G_K`.
    """

    series = True


class NondimensionalParallel(_AbstractNondimensional):
    """Parallel point at `(N, K_hat, gamma)`; the solved forcing is `T_hat = T0 / (I th0 w^2)`."""

    series = False
