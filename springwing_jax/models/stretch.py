"""Delayed stretch activation: the asynchronous flight muscle as a model component
(docs/model.md §2.7)."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike, Real

from ._base import _KEY, ParameterError, check_field, parameters

RATE_RATIO = 0.62
"""The decay-to-rise rate ratio `rho = r4 / r3` of the stretch-activation kernel in the runs of
Gau et al. (Nature 2023)."""


def _declared(unit, description, *, nonnegative=False, default=None):
    meta = {_KEY: dict(unit=unit, description=description, nonnegative=nonnegative,
                       optional=False)}
    if default is None:
        return eqx.field(metadata=meta)
    return eqx.field(default=default, metadata=meta)


class StretchActivation(eqx.Module):
    """A delayed stretch-activation feedback (Gau, Lynch, Aiello, Wold, Gravish, Sponberg,
    Nature 623, 2023): the muscle's force answers the wing's strain rate through the
    two-exponential kernel `h(t) = r3 r4 / (r3 - r4) (exp(-r4 t) - exp(-r3 t))` (unit area),
    whose transfer function is `r3 r4 / ((s + r3)(s + r4))`, and acts on the wing as the torque
    `-g z`, `z = h * th'` (docs/model.md §2.7, eq. (M36)).

    **Fields:**

    - `gain` `g` (N m s/rad, `>= 0`): the feedback's gain.
    - `time_to_peak` `t0` (s, `> 0`): when the kernel peaks, `t0 = ln(r3 / r4) / (r3 - r4)`.
    - `rate_ratio` `rho = r4 / r3` (in `(0, 1)`; default 0.62, the authors' value).

    The rise and decay rates follow: `r3 = ln(1 / rho) / ((1 - rho) t0)`, `r4 = rho r3`
    (`rates`). A component of `ParallelSpringWing` (its `stretch_activation`); its drive blend
    is the model's `sync_fraction`.
    """

    gain: Real[ArrayLike, "*batch"] = _declared(
        "N m s/rad", "stretch-activation feedback gain g", nonnegative=True)
    time_to_peak: Real[ArrayLike, "*batch"] = _declared(
        "s", "time to peak t0 of the stretch-activation kernel")
    rate_ratio: Real[ArrayLike, "*batch"] = _declared(
        "1", "decay-to-rise rate ratio rho = r4 / r3 of the kernel, in (0, 1)",
        default=RATE_RATIO)

    def __check_init__(self):
        for name, meta in parameters(self).items():
            check_field(name, getattr(self, name), positive=not meta["nonnegative"],
                        nonnegative=meta["nonnegative"])
        if not isinstance(self.rate_ratio, jax.core.Tracer):
            arr = np.asarray(self.rate_ratio, dtype=float)
            if not np.all(arr < 1):
                raise ParameterError("rate_ratio", f"must be below 1 (the decay is slower than "
                                                   f"the rise), got {float(arr.max())!r}")

    def rates(self):
        """`(r3, r4)` (1/s): the kernel's rise and decay rates."""
        rho = jnp.asarray(self.rate_ratio, float)
        r3 = jnp.log(1 / rho) / ((1 - rho) * self.time_to_peak)
        return r3, rho * r3

    def kernel(self, t):
        """`h(t)` (1/s) at times `t >= 0`: unit area, peak at `time_to_peak`."""
        r3, r4 = self.rates()
        return r3 * r4 / (r3 - r4) * (jnp.exp(-r4 * t) - jnp.exp(-r3 * t))
