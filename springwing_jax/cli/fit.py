"""`springwing fit`: a rig's parameters fitted to its measured trials
(`springwing_jax.experiment.fit`).

The command has one flag per rig parameter the dimensional models declare (read from the models,
so a parameter added to a model is a flag here with no edit): each gives a fixed value, or the
starting value of a parameter named in `--free`.
"""

import json
from pathlib import Path
from typing import Annotated

import typer

from .._parameters import DRIVES as _DRIVES
from ._app import app
from ._common import (
    JsonOpt,
    ModelOpt,
    StepsOpt,
    UserError,
    enable_compilation_cache,
    flag,
    with_model_flags,
)


def _rig_parameters():
    """`{name: declaration}` of every rig parameter of the dimensional models, in order."""
    from .._parameters import model_class, system_parameters
    from ..models._base import parameters

    out = {}
    for model in ("series", "parallel"):
        declared = parameters(model_class(model, "dimensional"))
        for name in system_parameters(model):
            out.setdefault(name, declared[name])
    return out


def _names(text, option):
    names = [n.strip() for n in text.split(",") if n.strip()]
    if len(set(names)) != len(names):
        raise UserError(f"{option} names a parameter twice: {text}")
    return names


def fit_command(measured, model, free, out, compare_without, steps, max_steps, overwrite,
                as_json, values):
    """The work of `springwing fit` (the parameter flags arrive as `values`)."""
    from .._parameters import system_parameters
    from ..experiment import FitError, OutputError, fit, measured_response
    from ..experiment._fit import FIT_CONFIG, declared_defaults
    from ..experiment._fitreport import fit_record, write_fit
    from ..experiment._output import check_output
    from ..sweep import open_results

    if model not in ("series", "parallel"):
        raise UserError(f"--model must be series or parallel, got {model!r}")
    names = system_parameters(model)
    given = {k: v for k, v in values.items() if v is not None}
    for k in given:
        if k not in names:
            raise UserError(f"{flag(k)} does not apply to the {model} model")
    free_names = _names(free, "--free")
    if not free_names:
        raise UserError("--free names no parameter")
    for k in free_names:
        if k not in names:
            raise UserError(f"--free: unknown parameter {k!r} of the {model} model (its "
                            f"parameters: {', '.join(names)})")
    declared = _rig_parameters()
    defaults = declared_defaults(model)  # a term the rig may lack (a friction): its default
    for k in names:
        if k not in given and k not in defaults:
            raise UserError(f"{flag(k)} is required (the {'starting' if k in free_names else ''}"
                            f"{' ' if k in free_names else ''}value of the rig's "
                            f"{declared[k]['description']})")
    start = {**defaults, **given}
    for k in free_names:
        if start[k] is None:
            raise UserError(f"{flag(k)} is required (the starting value of the free "
                            f"{declared[k]['description']})")
        if not start[k] > 0:
            raise UserError(f"{flag(k)}: the starting value of a free parameter must be "
                            f"positive (the fit is in its logarithm), got {start[k]:g}")
    # A term the rig may lack and no flag gave (a friction: `None`) stays absent.
    fixed = {k: v for k, v in start.items() if k not in free_names and v is not None}
    initial = {k: start[k] for k in free_names}
    if compare_without in ("auto", ""):
        without = None
    elif compare_without == "none":
        without = ()
    else:
        without = tuple(_names(compare_without, "--compare-without"))
    try:
        check_output(out, overwrite=overwrite)
    except OutputError as err:
        raise UserError(str(err)) from None
    if not measured.exists():
        raise UserError(f"MEASURED {measured}: no such results")
    try:
        ds = open_results(measured)
    except Exception as err:  # noqa: BLE001 - any unreadable store
        raise UserError(f"MEASURED {measured}: cannot open as results ({type(err).__name__})"
                        ) from None
    try:
        config = FIT_CONFIG if steps == FIT_CONFIG.steps else FIT_CONFIG.__class__(
            steps=steps, refinements=0)
    except ValueError as err:
        raise UserError(f"--steps: {err}") from None
    enable_compilation_cache()
    try:
        response = measured_response(ds, model)
        result = fit(response, fixed, initial, config=config, compare_without=without,
                     max_steps=max_steps)
    except FitError as err:
        raise UserError(str(err)) from None
    record = fit_record(result, measured, config)
    write_fit(record, out, config)
    if as_json:
        typer.echo(json.dumps(record, indent=2))
    else:
        for name in result.free:
            p = record["parameters"][name]
            ci = (f"[{p['ci95'][0]:.6g}, {p['ci95'][1]:.6g}]" if p["determined"]
                  else "not determined")
            typer.echo(f"  {name:<10} {p['estimate']:.6g} {p['unit']}  95% {ci}")
        typer.echo(f"  reduced chi-square {result.reduced_chi2:.4g} ({result.n_trials} trials)")
    for w in result.warnings:
        typer.echo(f"warning: {w}", err=True)
    typer.echo(f"wrote {out}/: fit.json, FIT.md, fitted.toml, response.png, residuals.png",
               err=True)


@app.command("fit")
@with_model_flags((("series", "dimensional"), ("parallel", "dimensional")),
                  exclude=tuple(sorted({n for d in _DRIVES.values() for n in d})),
                  note=": fixed, or the start of a free one")
def fit(
    measured: Annotated[Path, typer.Argument(
        help="Analysed experiment (springwing analyze) or dimensional steady-state sweep "
             "(.zarr or .nc).")],
    model: ModelOpt = "series",
    values: dict = None,
    free: Annotated[str, typer.Option(
        help="Comma-separated parameters to fit; the others are fixed at their flags' "
             "values.")] = "drag,loss",
    out: Annotated[Path, typer.Option("--out", help="Output folder.")] = Path("fit"),
    compare_without: Annotated[str, typer.Option(
        help="Free parameters to drop in turn (fixed at 0) for the model comparison: names, "
             "'none', or 'auto' (every free one that may be zero).")] = "auto",
    steps: StepsOpt = 16,
    max_steps: Annotated[int, typer.Option(help="Levenberg-Marquardt steps at the most.")] = 100,
    overwrite: Annotated[bool, typer.Option(help="Replace an existing output.")] = False,
    as_json: JsonOpt = False,
):
    """Fit a rig's parameters to its measured trials: weighted least squares of the model's
    exact steady-state gain and phase at each trial's fitted drive, with 95% intervals,
    identifiability warnings and a model comparison. Writes fit.json, FIT.md, fitted.toml and
    two figures into the --out folder."""
    fit_command(measured, model, free, out, compare_without, steps, max_steps, overwrite,
                as_json, values)
