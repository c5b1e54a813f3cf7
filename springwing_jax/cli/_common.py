"""Shared pieces of the command-line face: the user-error type, option aliases, output."""

import json
import math
import os
from typing import Annotated

import typer


class UserError(Exception):
    """A problem with the user's input: reported in one line, exit status 2."""


def enable_compilation_cache():
    """Persist XLA compilations across runs so a second cold start skips compiling."""
    from .._cache import use_compilation_cache, user_cache_dir

    return use_compilation_cache(os.environ.get("SPRINGWING_CACHE_DIR") or user_cache_dir())


def to_json(obj):
    """JSON text of a flat dict; non-finite floats become null."""
    def clean(x):
        if isinstance(x, float) and not math.isfinite(x):
            return None
        return x

    return json.dumps({k: clean(v) for k, v in obj.items()}, indent=2)


def print_table(rows, title):
    """Print `(key, value, unit)` rows under a title."""
    width = max(len(k) for k, _, _ in rows)
    typer.echo(title)
    for key, value, unit in rows:
        if isinstance(value, float):
            text = "n/a" if math.isnan(value) else f"{value:.10g}"
        else:
            text = str(value)
        typer.echo(f"  {key:<{width}}  {text} {unit}".rstrip())


def emit(out, as_json, title, units):
    """Print `out` as JSON or as a table with `units` (a dict key -> unit)."""
    if as_json:
        typer.echo(to_json(out))
    else:
        print_table([(k, v, units.get(k, "")) for k, v in out.items()], title)


def flag(name):
    """The CLI flag of a parameter name: `motor_amplitude` -> `--motor-amplitude`."""
    return "--" + name.replace("_", "-")


ModelOpt = Annotated[str, typer.Option("--model", help="series | parallel")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")]
F = float | None
InertiaOpt = Annotated[F, typer.Option(help="Total inertia I (kg m^2).")]
StiffnessOpt = Annotated[F, typer.Option(help="Spring stiffness k (N m/rad).")]
DragOpt = Annotated[F, typer.Option(help="Drag torque coefficient Gamma (N m s^2).")]
LossOpt = Annotated[F, typer.Option(help="Structural loss factor gamma (-).")]
FrequencyOpt = Annotated[F, typer.Option(help="Drive frequency (Hz).")]
MotorAmplitudeOpt = Annotated[F, typer.Option(help="Motor amplitude (degrees).")]
WeisFoghOpt = Annotated[F, typer.Option(help="Weis-Fogh number N (non-dimensional).")]
StepsOpt = Annotated[int, typer.Option(
    help="Dopri8 steps per half period at the least; points that need it are re-solved finer.")]


FrictionOpt = Annotated[F, typer.Option(
    help="Coulomb bearing friction f (N m), dimensional systems; default none.")]
ReducedFrictionOpt = Annotated[F, typer.Option(
    help="Reduced friction F_hat = f / (I w^2 th0), non-dimensional systems; default none.")]


def system_values(inertia, stiffness, drag, loss, motor_amplitude, torque_amplitude,
                  frequency, weis_fogh, reduced_stiffness, model, *, friction=None,
                  reduced_friction=None):
    """Decide the form from the flags given and collect the parameters, naming what is wrong.
    The optional parameters (`friction`, `reduced_friction`) may be left out."""
    from .._parameters import optional_parameter_names, parameter_names

    flags = {
        "inertia": inertia, "stiffness": stiffness, "drag": drag, "loss": loss,
        "motor_amplitude": motor_amplitude, "torque_amplitude": torque_amplitude,
        "frequency": frequency, "weis_fogh": weis_fogh, "reduced_stiffness": reduced_stiffness,
        "friction": friction, "reduced_friction": reduced_friction,
    }
    given = {k: v for k, v in flags.items() if v is not None}
    nondim = weis_fogh is not None or reduced_stiffness is not None
    form = "nondimensional" if nondim else "dimensional"
    if model not in ("series", "parallel"):
        raise UserError(f"--model must be series or parallel, got {model!r}")
    names = parameter_names(model, form)
    for key in given:
        if key not in names + optional_parameter_names(model, form):
            raise UserError(f"{flag(key)} does not apply to a {form} {model} system")
    for key in names:
        if key not in given:
            raise UserError(f"{flag(key)} is required for a {form} {model} system")
    return form, given


def build_model(model, form, values):
    """`make_model` from flag values (user units), its errors naming the flag.

    Every command that builds a model compiles or loads something, so the persistent cache is
    switched on first: the few small operations of the validation (unit conversions) are then
    loaded from it instead of compiled at every start."""
    from .._parameters import make_model
    from ..models import ParameterError

    enable_compilation_cache()
    try:
        return make_model(model, form, values)
    except ParameterError as err:
        raise UserError(f"{flag(err.name)} {err.problem}") from None
    except ValueError as err:
        raise UserError(str(err)) from None


def series_system(inertia, stiffness, drag, loss, motor_amplitude, frequency, need):
    """A dimensional series system from CLI flags; `need` lists the flags that must be given
    (the others are filled with a placeholder 1.0: the analysis ignores them)."""
    flags = dict(inertia=inertia, stiffness=stiffness, drag=drag, loss=loss,
                 motor_amplitude=motor_amplitude, frequency=frequency)
    for key in need:
        if flags[key] is None:
            raise UserError(f"{flag(key)} is required")
    for key, value in flags.items():
        if value is not None and key not in need:
            raise UserError(f"{flag(key)} does not apply here")
    return build_model("series", "dimensional", {k: 1.0 if v is None else v
                                                 for k, v in flags.items()})


def solver_config(steps):
    """The `SolverConfig` of the `--steps` flag."""
    import springwing_jax as sw

    try:
        return sw.SolverConfig(steps=steps)
    except ValueError as err:
        raise UserError(f"--steps: {err}") from None
