"""The abstract operating point: a model with its drive, reducible to canonical form.

Each model declares its parameters once, with `parameter(...)` (unit, description, whether zero
is allowed); validation, the CLI and sweep vocabulary (`_parameters.py`) read them back.
"""

import abc
import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike, Real

_KEY = "springwing_parameter"


def parameter(unit, description, *, nonnegative=False, optional=False, signed=False):
    """An `eqx.field` declaring a model parameter: its SI `unit` (angles in rad), a one-line
    `description`, and whether it may be zero (`nonnegative`; otherwise it must be positive)
    or any finite number (`signed`, e.g. a softening cubic stiffness). Every parameter must be
    finite.

    An `optional` parameter is keyword-only and defaults to `None`: the term it sets is then
    absent from the model's equation, statically (`None` is no leaf of the pytree, so a model
    without it traces and compiles to the program it had before the term existed), where an
    explicit value, zero included, puts the term in. The CLI and sweep files may leave it out.
    """
    meta = dict(unit=unit, description=description, nonnegative=nonnegative, optional=optional,
                signed=signed)
    if optional:
        return eqx.field(default=None, kw_only=True, metadata={_KEY: meta})
    return eqx.field(metadata={_KEY: meta})


def parameters(model):
    """`{name: {"unit", "description", "nonnegative", "optional", "signed"}}` of a model class
    or instance, in order."""
    cls = model if isinstance(model, type) else type(model)
    return {f.name: f.metadata[_KEY] for f in dataclasses.fields(cls) if _KEY in f.metadata}


class ParameterError(ValueError):
    """An invalid model parameter. `str(err)` is `"<name> <problem>"`; the CLI names the flag
    instead (`--<name> <problem>`)."""

    def __init__(self, name, problem):
        super().__init__(f"{name} {problem}")
        self.name = name
        self.problem = problem


def check_field(name, value, *, positive=False, nonnegative=False):
    """Reject non-finite, non-positive or negative values with a message naming the field.

    Only concrete values are checked: under `jit`, `vmap` or `grad` the fields are tracers
    and the check was already made where the concrete values entered.
    """
    if isinstance(value, jax.core.Tracer):
        return
    arr = np.asarray(value, dtype=float)
    if arr.size == 0:
        raise ParameterError(name, "is empty")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(name, f"must be finite, got {_show(arr, ~np.isfinite(arr))}")
    if positive and not np.all(arr > 0):
        raise ParameterError(name, f"must be positive, got {_show(arr, ~(arr > 0))}")
    if nonnegative and not np.all(arr >= 0):
        raise ParameterError(name, f"must be non-negative, got {_show(arr, ~(arr >= 0))}")


def require_point(model, *, feedback=False):
    """Raise a `ParameterError` naming the first parameter of `model` that is not a scalar.

    The analyses solve one operating point; a batch of models is solved by mapping them over
    it (`jax.vmap`, inside which every field is a scalar again). Without this check a model of
    arrays failed deep in the solver with a broadcasting error that named no field.
    """
    activation = getattr(model, "stretch_activation", None)
    if activation is not None and not feedback:
        raise ParameterError("stretch_activation", "is solved by solve_self_excited (a model "
                                                   "with the asynchronous drive, docs/model.md "
                                                   "§2.7), not by this analysis")
    fields = [(name, getattr(model, name)) for name in parameters(model)]
    if activation is not None:
        fields += [(name, getattr(activation, name)) for name in parameters(activation)]
        fields += [("sync_fraction", model.sync_fraction)]
    for name, value in fields:
        if value is None:  # an optional term that is absent
            continue
        shape = jnp.shape(value)
        if shape != ():
            raise ParameterError(name, f"has shape {shape}: an analysis takes one operating "
                                       f"point (scalar fields); map it over a batch of models "
                                       f"with jax.vmap")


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

    def __check_init__(self):
        for name, meta in parameters(self).items():
            if meta["optional"] and getattr(self, name) is None:
                continue
            check_field(name, getattr(self, name),
                        positive=not (meta["nonnegative"] or meta["signed"]),
                        nonnegative=meta["nonnegative"])

    @property
    def solve_drive(self):
        return not self.dimensional


class AbstractDimensional(AbstractSpringWing):
    """A dimensional system: inertia, spring, drag and loss (SI units), plus the drive that each
    subclass adds (its amplitude, then `frequency` in Hz, `w = 2 pi f`), and the keyword-only
    Coulomb `friction` (N m; default `None`, no friction term; docs/model.md §2.5) and
    `cubic_stiffness` `k3` (N m/rad^3, any sign; default `None`, a linear spring; docs/model.md
    §2.6)."""

    inertia: Real[ArrayLike, "*batch"] = parameter("kg m^2", "total inertia I")
    stiffness: Real[ArrayLike, "*batch"] = parameter("N m/rad", "spring stiffness k")
    drag: Real[ArrayLike, "*batch"] = parameter(
        "N m s^2", "drag torque coefficient Gamma", nonnegative=True)
    loss: Real[ArrayLike, "*batch"] = parameter(
        "1", "structural loss factor gamma", nonnegative=True)
    friction: Real[ArrayLike, "*batch"] | None = parameter(
        "N m", "Coulomb bearing friction torque f (a torque -f sign(th') on the wing)",
        nonnegative=True, optional=True)
    cubic_stiffness: Real[ArrayLike, "*batch"] | None = parameter(
        "N m/rad^3", "cubic spring stiffness k3: spring torque k d + k3 d^3 on the deflection d "
        "(negative: softening)", signed=True, optional=True)

    dimensional = True

    @property
    def omega(self):
        """Angular drive frequency `w = 2 pi f` (rad/s)."""
        return 2 * jnp.pi * self.frequency

    def canonical_friction(self):
        """The friction in canonical units, `f / (I w^2 s)` (docs/model.md eq. (M13)), or
        `None` where the model has no friction term."""
        if self.friction is None:
            return None
        return self.friction / (self.inertia * self.omega**2 * self.angle_scale())

    def canonical_cubic(self):
        """The cubic stiffness in canonical units, `k3 s^2 / (I w^2)` (docs/model.md §2.6), or
        `None` where the model's spring is linear."""
        if self.cubic_stiffness is None:
            return None
        return self.cubic_stiffness * self.angle_scale() ** 2 / (self.inertia * self.omega**2)
