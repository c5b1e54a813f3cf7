"""`springwing continue`: the frequency-response branch of a dimensional system through its
folds (`springwing_jax.continuation`)."""

import math
import os
from pathlib import Path
from typing import Annotated

import typer

from ._app import app
from ._common import (
    JsonOpt,
    ModelOpt,
    StepsOpt,
    UserError,
    build_model,
    emit,
    flag,
    solver_config,
    with_model_flags,
)

DIMENSIONAL = (("series", "dimensional"), ("parallel", "dimensional"))


@app.command("continue")
@with_model_flags(DIMENSIONAL, note="; the continued --parameter's own value may be left out")
def continue_(
    model: ModelOpt = "series",
    values: dict = None,
    parameter: Annotated[str, typer.Option(
        help="The parameter continued: frequency, motor_amplitude (deg), torque_amplitude, "
             "cubic_stiffness or any other of the model's.")] = "frequency",
    start: Annotated[float, typer.Option("--from", help="Start of the span (its user unit).")]
    = math.nan,
    end: Annotated[float, typer.Option("--to", help="End of the span.")] = math.nan,
    out: Annotated[Path, typer.Option("--out", help="The branch, a netCDF file (.nc).")] = Path(
        "branch.nc"),
    overwrite: Annotated[bool, typer.Option(help="Replace an existing --out.")] = False,
    steps: StepsOpt = 16,
    as_json: JsonOpt = False,
):
    """The whole frequency-response branch of a dimensional system, its unstable orbits and
    folds included (pseudo-arclength continuation): the branch to --out, a summary (folds,
    jump frequencies, hysteresis width, peak) printed."""
    from .._parameters import optional_parameter_names, parameter_names

    names = parameter_names(model, "dimensional") if model in ("series", "parallel") else ()
    if model not in ("series", "parallel"):
        raise UserError(f"--model must be series or parallel, got {model!r}")
    allowed = names + optional_parameter_names(model, "dimensional")
    if parameter not in allowed:
        raise UserError(f"--parameter: {parameter!r} is not a parameter of a dimensional "
                        f"{model} system (one of {', '.join(allowed)})")
    for opt, value in (("--from", start), ("--to", end)):
        if not math.isfinite(value):
            raise UserError(f"{opt} is required (a finite number)")
    if start == end:
        raise UserError("--to must differ from --from")
    if out.suffix.lower() != ".nc":
        raise UserError(f"--out: {out} must end in .nc")
    if out.exists() and not overwrite:
        raise UserError(f"--out: {out} exists (use --overwrite)")
    if not out.parent.exists():
        raise UserError(f"--out: folder {out.parent} does not exist")
    given = {k: v for k, v in values.items() if v is not None}
    for key in names:
        if key not in given and key != parameter:
            raise UserError(f"{flag(key)} is required for a dimensional {model} system")
    if parameter in optional_parameter_names(model, "dimensional") and parameter not in given:
        given[parameter] = start  # the term is present: the branch starts at --from
    # The span is validated as the parameter's own values (its first value builds the model).
    build_model(model, "dimensional", {**given, parameter: end})
    system = build_model(model, "dimensional", {**given, parameter: start})
    config = solver_config(steps)
    import numpy as np

    from ..continuation import response_curve, summary

    span = (start, end)
    if parameter == "motor_amplitude":  # degrees on the command line, radians in the model
        span = (float(np.deg2rad(start)), float(np.deg2rad(end)))
    try:
        branch = response_curve(system, parameter, span, solver=config)
    except ValueError as err:
        raise UserError(str(err)) from None
    ds = branch.to_dataset(attrs=dict(model=model, **{
        f"system_{k}": float(v) for k, v in given.items() if k != parameter}))
    if getattr(system, "cubic_stiffness", None) is not None and parameter != "cubic_stiffness":
        # The linear spring's curve over the same span, for comparison (`springwing plot`).
        import equinox as eqx

        linear = eqx.tree_at(lambda m: m.cubic_stiffness, system, None,
                             is_leaf=lambda x: x is None)
        lin = response_curve(linear, parameter, span, solver=config)
        for key in ("value", "gain", "wing_amplitude", "stable"):
            ds[f"linear_{key}"] = (("linear",), np.asarray(getattr(lin, key)),
                                   {"description": f"{key} of the linear spring's curve"})
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    try:
        ds.to_netcdf(str(tmp))
        tmp.replace(out)
    finally:
        tmp.unlink(missing_ok=True)
    result = summary(branch)
    result = {"model": model, **result}
    if not as_json:
        folds = result.pop("folds")
        for k, fold in enumerate(folds):
            for key, value in fold.items():
                result[f"fold_{k + 1}_{key}"] = value
        result["symmetry_breaking"] = ", ".join(f"{v:.10g}" for v in result[
            "symmetry_breaking"]) or "none"
    emit(result, as_json, f"springwing continue: dimensional {model} system", {})
    typer.echo(f"wrote {out}", err=True)
