"""The user-facing parameter vocabulary shared by the CLI and sweep files.

A system is named by `model` (`series` | `parallel`) and `form` (`dimensional` |
`nondimensional`); each pair has a fixed set of parameters with units. Motor amplitudes are given
in DEGREES here (as in the paper's experiments) and converted to radians for the models.
"""

import jax.numpy as jnp

from .models import (
    NondimensionalParallel,
    NondimensionalSeries,
    ParallelSpringWing,
    SeriesSpringWing,
)

UNITS = {
    "inertia": "kg m^2",
    "stiffness": "N m/rad",
    "drag": "N m s^2",
    "loss": "1",
    "motor_amplitude": "deg",
    "torque_amplitude": "N m",
    "frequency": "Hz",
    "weis_fogh": "1",
    "reduced_stiffness": "1",
}

PARAMETERS = {
    ("series", "dimensional"): (
        "inertia", "stiffness", "drag", "loss", "motor_amplitude", "frequency",
    ),
    ("parallel", "dimensional"): (
        "inertia", "stiffness", "drag", "loss", "torque_amplitude", "frequency",
    ),
    ("series", "nondimensional"): ("weis_fogh", "reduced_stiffness", "loss"),
    ("parallel", "nondimensional"): ("weis_fogh", "reduced_stiffness", "loss"),
}

_CLASSES = {
    ("series", "dimensional"): SeriesSpringWing,
    ("parallel", "dimensional"): ParallelSpringWing,
    ("series", "nondimensional"): NondimensionalSeries,
    ("parallel", "nondimensional"): NondimensionalParallel,
}

NONNEGATIVE = frozenset({"drag", "loss"})
"""Parameters that may be zero; all others must be strictly positive."""

MODELS = ("series", "parallel")
FORMS = ("dimensional", "nondimensional")


def parameter_names(model, form):
    """The parameters that define a `(model, form)` system, in order."""
    if model not in MODELS:
        raise ValueError(f"model must be one of {', '.join(MODELS)}, got {model!r}")
    if form not in FORMS:
        raise ValueError(f"form must be one of {', '.join(FORMS)}, got {form!r}")
    return PARAMETERS[(model, form)]


def make_model(model, form, values):
    """Build the model of `(model, form)` from user-unit `values` (a dict; arrays allowed).

    Raises `ValueError` naming the field for a missing, unknown or invalid parameter.
    """
    names = parameter_names(model, form)
    missing = [n for n in names if n not in values]
    if missing:
        raise ValueError(f"missing parameter {missing[0]!r} for a {form} {model} system")
    unknown = [n for n in values if n not in names]
    if unknown:
        raise ValueError(
            f"unknown parameter {unknown[0]!r} for a {form} {model} system "
            f"(expected {', '.join(names)})"
        )
    args = {n: jnp.asarray(values[n], dtype=float) for n in names}
    if "motor_amplitude" in args:
        args["motor_amplitude"] = jnp.deg2rad(args["motor_amplitude"])
    return _CLASSES[(model, form)](**args)
