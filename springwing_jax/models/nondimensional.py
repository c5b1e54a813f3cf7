"""Non-dimensional operating points `(N, K_hat, gamma)` (docs/model.md eq. (M3)).

`q'' + K q + gamma K q' + (1/N) |q'| q' [+ F_hat sign(q')] = T_hat(tau)` with `q = th / th0`. The
wing amplitude is 1 by construction and the forcing amplitude is the unknown that makes it so.
The keyword-only `reduced_friction` `F_hat = f / (I w^2 th0)` is the Coulomb friction's group
(docs/model.md §3.1); default `None`, no friction term.
"""

import jax.numpy as jnp
from jaxtyping import ArrayLike, Real

from .._canonical import CanonicalOscillator
from ._base import AbstractSpringWing, parameter


class _AbstractNondimensional(AbstractSpringWing):
    weis_fogh: Real[ArrayLike, "*batch"] = parameter("1", "Weis-Fogh number N")
    reduced_stiffness: Real[ArrayLike, "*batch"] = parameter(
        "1", "reduced stiffness K_hat = k / (I w^2)")
    loss: Real[ArrayLike, "*batch"] = parameter(
        "1", "structural loss factor gamma", nonnegative=True)
    reduced_friction: Real[ArrayLike, "*batch"] | None = parameter(
        "1", "reduced Coulomb friction F_hat = f / (I w^2 th0)", nonnegative=True, optional=True)

    dimensional = False

    def angle_scale(self):
        return jnp.ones_like(self.weis_fogh)

    def work_scale(self):
        return jnp.ones_like(self.weis_fogh)

    def canonical(self):
        k = jnp.asarray(self.reduced_stiffness, dtype=float)
        friction = (None if self.reduced_friction is None
                    else jnp.asarray(self.reduced_friction, float))
        return CanonicalOscillator(
            k, jnp.asarray(self.loss, float), 1 / self.weis_fogh, jnp.ones_like(k), self.series,
            friction=friction,
        )


class NondimensionalSeries(_AbstractNondimensional):
    """Series point at Weis-Fogh number `N`, reduced stiffness `K_hat`, loss factor `gamma`.

    Forcing `T_hat = K (A sin tau + gamma A cos tau)`; the solved `A = ph0 / th0 = 1 / G_K`.
    """

    series = True


class NondimensionalParallel(_AbstractNondimensional):
    """Parallel point at `(N, K_hat, gamma)`; the solved forcing is `T_hat = T0 / (I th0 w^2)`."""

    series = False
