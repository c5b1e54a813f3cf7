"""Shared pieces of the command-line face: the user-error type, option aliases, output."""

import functools
import inspect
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
StepsOpt = Annotated[int, typer.Option(
    help="Dopri8 steps per half period at the least; points that need it are re-solved finer.")]

KINDS = (("series", "dimensional"), ("parallel", "dimensional"),
         ("series", "nondimensional"), ("parallel", "nondimensional"))
"""Every `(model, form)` a command can build."""


def declared(kinds=KINDS):
    """`{name: declaration}` of the parameters the models of `kinds` declare, in declaration
    order (dimensional series first), with `kinds` the kinds that declare each."""
    from .._parameters import model_class
    from ..models._base import parameters

    out = {}
    for kind in kinds:
        for name, meta in parameters(model_class(*kind)).items():
            out.setdefault(name, {**meta, "kinds": []})["kinds"].append(kind)
    return out


def _applies(kinds, everywhere):
    if set(kinds) == set(everywhere):
        return ""
    models = sorted({m for m, _ in kinds}, key=("series", "parallel").index)
    forms = sorted({f for _, f in kinds}, key=("dimensional", "nondimensional").index)
    words = []
    if len(models) < len({m for m, _ in everywhere}):
        words.append(" and ".join(models))
    if len(forms) < len({f for _, f in everywhere}):
        words.append(" and ".join(forms))
    return f"; {', '.join(words)}" if words else ""


def parameter_option(name, meta, help=None, everywhere=KINDS, note=""):
    """The Typer option of one declared parameter: `--name`, its description and user unit
    (motor amplitudes in degrees), and the systems it applies to; `help` replaces the
    description, `note` is appended."""
    from .._parameters import UNITS

    unit = "-" if UNITS[name] == "1" else UNITS[name]
    text = help or f"{meta['description'][0].upper()}{meta['description'][1:]}"
    extra = "; optional, default none" if meta["optional"] and not note else ""
    return Annotated[F, typer.Option(
        flag(name), help=f"{text} ({unit}{_applies(meta['kinds'], everywhere)}{extra}){note}.")]


def with_model_flags(kinds=KINDS, *, exclude=(), help=None, note=""):
    """Give a command one flag per parameter the models of `kinds` declare (read from the
    declarations: a parameter added to a model is a flag of every command that builds it, with
    no edit here), except `exclude`; `help` overrides a parameter's description, `note` is
    appended to every flag's help.

    The command takes its other options as usual and the parameters as one keyword argument
    `values`, `{name: value or None}`. The flags come after the command's `--model` option (or
    first, without one)."""
    def decorate(command):
        own = inspect.signature(command).parameters
        if "values" not in own:
            raise TypeError(f"{command.__name__} needs a `values` parameter for the model flags")
        names = {n: m for n, m in declared(kinds).items() if n not in exclude}
        flags = [inspect.Parameter(n, inspect.Parameter.KEYWORD_ONLY, default=None,
                                   annotation=parameter_option(n, m, (help or {}).get(n), kinds,
                                                               note))
                 for n, m in names.items()]
        params = []
        for p in own.values():
            if p.name == "values":
                continue
            positional = p.default is inspect.Parameter.empty  # a Typer argument
            params.append(p if positional else p.replace(kind=inspect.Parameter.KEYWORD_ONLY))
            if p.name == "model":
                params += flags
        if "model" not in own:
            params = [p for p in params if p.default is inspect.Parameter.empty] + flags + [
                p for p in params if p.default is not inspect.Parameter.empty]

        @functools.wraps(command)
        def run(**kwargs):
            values = {n: kwargs.pop(n) for n in names}
            return command(values=values, **kwargs)

        del run.__wrapped__  # Typer reads `__signature__`, not the wrapped function's
        run.__signature__ = inspect.Signature(params)
        return run

    return decorate


def system_values(model, values):
    """Decide the form from the flags given (`values`, `{name: value or None}`) and collect the
    parameters, naming what is wrong. The optional parameters (a friction) may be left out."""
    from .._parameters import optional_parameter_names, parameter_names

    given = {k: v for k, v in values.items() if v is not None}
    if model not in ("series", "parallel"):
        raise UserError(f"--model must be series or parallel, got {model!r}")
    # Non-dimensional when a parameter only a non-dimensional system needs is given (N, K_hat)
    only = set(parameter_names(model, "nondimensional")) - set(
        parameter_names(model, "dimensional"))
    form = "nondimensional" if only & set(given) else "dimensional"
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


def solver_config(steps):
    """The `SolverConfig` of the `--steps` flag."""
    import springwing_jax as sw

    try:
        return sw.SolverConfig(steps=steps)
    except ValueError as err:
        raise UserError(f"--steps: {err}") from None
