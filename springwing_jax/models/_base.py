"""The abstract operating point: a model with its drive, reducible to canonical form."""

import abc

import equinox as eqx
import jax
import numpy as np


def check_field(name, value, *, positive=False, nonnegative=False):
    """Reject non-finite, non-positive or negative values with a message naming the field.

    Only concrete values are checked: under `jit`, `vmap` or `grad` the fields are tracers
    and the check was already made where the concrete values entered.
    """
    if isinstance(value, jax.core.Tracer):
        return
    arr = np.asarray(value, dtype=float)
    if arr.size == 0:
        raise ValueError(f"{name} is empty")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {_show(arr, ~np.isfinite(arr))}")
    if positive and not np.all(arr > 0):
        raise ValueError(f"{name} must be positive, got {_show(arr, ~(arr > 0))}")
    if nonnegative and not np.all(arr >= 0):
        raise ValueError(f"{name} must be non-negative, got {_show(arr, ~(arr >= 0))}")


def _show(arr, bad):
    return repr(float(arr)) if arr.ndim == 0 else repr(float(arr[bad].ravel()[0]))


class AbstractSpringWing(eqx.Module):
    """One operating point of a spring-wing system: parameters plus drive.

    Subclasses are final. Each reduces itself to the canonical equation of `_canonical.py`
    (`canonical()`), says whether its drive is unknown (`solve_drive`, the non-dimensional points
    whose wing amplitude is fixed to 1), and scales canonical results back (`angle_scale`, ...).
    """

    series: eqx.AbstractClassVar[bool]
    dimensional: eqx.AbstractClassVar[bool]

    @abc.abstractmethod
    def canonical(self):
        """The `CanonicalOscillator` of this point (drive = 1 when it is solved for)."""

    @abc.abstractmethod
    def angle_scale(self):
        """The reference angle `s` (rad) of the canonical form (`th = s p`)."""

    @abc.abstractmethod
    def work_scale(self):
        """Canonical work unit `I w^2 s^2` (J for dimensional points; 1 for non-dimensional)."""

    @property
    def solve_drive(self):
        return not self.dimensional
