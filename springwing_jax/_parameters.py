"""The user-facing parameter vocabulary shared by the CLI and sweep files.

A system is named by `model` (`series` | `parallel`) and `form` (`dimensional` |
`nondimensional`); each pair has a fixed set of parameters with units. Motor amplitudes are given
in DEGREES here (as in the paper's experiments) and converted to radians for the models.
"""

import jax.numpy as jnp

from .dynamics._plant import Flow
from .models import (
    NondimensionalParallel,
    NondimensionalSeries,
    ParallelSpringWing,
    SeriesSpringWing,
)
from .models._base import ParameterError, parameters
from .models.stretch import StretchActivation

_CLASSES = {
    ("series", "dimensional"): SeriesSpringWing,
    ("parallel", "dimensional"): ParallelSpringWing,
    ("series", "nondimensional"): NondimensionalSeries,
    ("parallel", "nondimensional"): NondimensionalParallel,
}

MODELS = ("series", "parallel")
FORMS = ("dimensional", "nondimensional")

_USER_UNITS = {"motor_amplitude": "deg"}
"""Parameters whose user unit differs from the model's SI unit (converted in `make_model`)."""

_DECLARED = {name: meta for cls in _CLASSES.values() for name, meta in parameters(cls).items()}

UNITS = {name: _USER_UNITS.get(name, meta["unit"]) for name, meta in _DECLARED.items()}
"""User unit of every parameter (the models' units, motor amplitudes in degrees)."""

NONNEGATIVE = frozenset(name for name, meta in _DECLARED.items() if meta["nonnegative"])
"""Parameters that may be zero; all others must be strictly positive (declared by the models),
except the `SIGNED` ones."""

SIGNED = frozenset(name for name, meta in _DECLARED.items() if meta.get("signed"))
"""Parameters that may be any finite number (`cubic_stiffness`: negative is a softening
spring)."""

FLOW = {f"flow_{name}": meta for name, meta in parameters(Flow).items()}
"""Sweep keys of an external flow (`flow_speed`, `flow_radius`), declared by `dynamics.Flow`:
`{key: {"unit", "description", "signed", ...}}`; a `signed` one may be any finite number."""

UNITS.update({name: meta["unit"] for name, meta in FLOW.items()})

ACTIVATION = {"feedback_gain": "gain", "time_to_peak": "time_to_peak", "rate_ratio": "rate_ratio"}
"""The user names (CLI flags, sweep keys) of `StretchActivation`'s parameters: its `gain` is
`feedback_gain` (`gain` names the kinematic gain among the observables)."""

SELF_EXCITED = ("inertia", "stiffness", "drag", "loss", "torque_amplitude", "frequency",
                "feedback_gain", "time_to_peak")
"""The parameters of a system with the stretch-activation drive (a dimensional parallel one)."""

SELF_EXCITED_OPTIONAL = ("rate_ratio", "sync_fraction")
"""Its optional parameters: `rate_ratio` (default `models.stretch.RATE_RATIO`) and
`sync_fraction` `K_r` (default 0, the asynchronous drive alone)."""

_ACTIVATION_META = parameters(StretchActivation)
UNITS.update({user: _ACTIVATION_META[name]["unit"] for user, name in ACTIVATION.items()})
UNITS["sync_fraction"] = "1"
NONNEGATIVE = NONNEGATIVE | {"feedback_gain", "sync_fraction"}

BOUNDED = {"sync_fraction": (1.0, True), "rate_ratio": (1.0, False)}
"""Upper bounds of parameters that have one: `(bound, whether the bound itself is allowed)`."""


def model_class(model, form):
    """The model class of `(model, form)`, e.g. `("series", "dimensional")`."""
    if model not in MODELS:
        raise ValueError(f"model must be one of {', '.join(MODELS)}, got {model!r}")
    if form not in FORMS:
        raise ValueError(f"form must be one of {', '.join(FORMS)}, got {form!r}")
    return _CLASSES[(model, form)]


def parameter_names(model, form):
    """The parameters that define a `(model, form)` system, in order (the optional ones, such as
    `friction`, are not among them: `optional_parameter_names`)."""
    return tuple(name for name, meta in parameters(model_class(model, form)).items()
                 if not meta["optional"])


def optional_parameter_names(model, form):
    """The optional parameters of a `(model, form)` system (`friction` or `reduced_friction`):
    a term of the equation that is absent where the parameter is not given."""
    return tuple(name for name, meta in parameters(model_class(model, form)).items()
                 if meta["optional"])


def given_names(model, form, values):
    """`parameter_names` plus the optional parameters present in `values`, in order: the inputs
    of a system built from `values`."""
    optional = optional_parameter_names(model, form)
    return parameter_names(model, form) + tuple(n for n in optional if n in values)


def make_model(model, form, values):
    """Build the model of `(model, form)` from user-unit `values` (a dict; arrays allowed).

    The optional parameters may be left out (their term is then absent). Raises `ValueError`
    naming the field for a missing, unknown or invalid parameter.
    """
    names = parameter_names(model, form)
    allowed = names + optional_parameter_names(model, form)
    missing = [n for n in names if n not in values]
    if missing:
        raise ValueError(f"missing parameter {missing[0]!r} for a {form} {model} system")
    unknown = [n for n in values if n not in allowed]
    if unknown:
        raise ValueError(
            f"unknown parameter {unknown[0]!r} for a {form} {model} system "
            f"(expected {', '.join(allowed)})"
        )
    args = {n: jnp.asarray(values[n], dtype=float) for n in allowed if n in values}
    if "motor_amplitude" in args:
        args["motor_amplitude"] = jnp.deg2rad(args["motor_amplitude"])
    return model_class(model, form)(**args)


DRIVES = {"series": ("motor_amplitude", "frequency"),
          "parallel": ("torque_amplitude", "frequency")}
"""The drive of each dimensional model: what a trial supplies; every other parameter the model
declares describes the rig (`system_parameters`)."""


def system_parameters(model):
    """The parameters that describe a dimensional `model`'s rig (every declared one but the
    drive, the optional ones such as `friction` last, the signed `cubic_stiffness` left out), in
    the model's order: what `springwing fit` can fix or free."""
    drive = DRIVES[model]
    names = parameter_names(model, "dimensional") + optional_parameter_names(model, "dimensional")
    # A signed parameter (the cubic stiffness) is no rig parameter the fit can take: it fits
    # log-parameters.
    return tuple(n for n in names if n not in drive and n not in SIGNED)


def make_self_excited(values):
    """A `ParallelSpringWing` with a `StretchActivation` from user-unit `values` (a dict of
    `SELF_EXCITED` and any of `SELF_EXCITED_OPTIONAL`; arrays allowed). Raises `ValueError`
    (a `ParameterError` naming the user's key) for a missing, unknown or invalid parameter."""
    allowed = SELF_EXCITED + SELF_EXCITED_OPTIONAL
    missing = [n for n in SELF_EXCITED if n not in values]
    if missing:
        raise ValueError(f"missing parameter {missing[0]!r} for a self-excited system")
    unknown = [n for n in values if n not in allowed]
    if unknown:
        raise ValueError(f"unknown parameter {unknown[0]!r} for a self-excited system "
                         f"(expected {', '.join(allowed)})")
    args = {n: jnp.asarray(values[n], dtype=float) for n in allowed if n in values}
    if "rate_ratio" not in args:
        from .models.stretch import RATE_RATIO

        args["rate_ratio"] = jnp.full_like(args["time_to_peak"], RATE_RATIO)
    if "sync_fraction" not in args:
        args["sync_fraction"] = jnp.zeros_like(args["time_to_peak"])
    back = {name: user for user, name in ACTIVATION.items()}
    try:
        activation = StretchActivation(*(args.pop(user) for user in ACTIVATION))
    except ParameterError as err:
        raise ParameterError(back.get(err.name, err.name), err.problem) from None
    return ParallelSpringWing(**args, stretch_activation=activation)
