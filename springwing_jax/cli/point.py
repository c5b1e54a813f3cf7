"""`springwing point`: one operating point on its exact periodic steady state."""

from typing import Annotated

import typer

from ._app import app
from ._common import (
    F,
    JsonOpt,
    ModelOpt,
    StepsOpt,
    UserError,
    build_model,
    enable_compilation_cache,
    flag,
    print_table,
    solver_config,
    system_values,
    to_json,
    with_model_flags,
)


@app.command()
@with_model_flags()
def point(
    model: ModelOpt = "series",
    values: dict = None,
    steps: StepsOpt = 16,
    flow_speed: Annotated[F, typer.Option(help="External flow speed U (m/s) at the wing.")]
    = None,
    flow_radius: Annotated[F, typer.Option(help="Radius r_f (m) where the flow is taken.")]
    = None,
    as_json: JsonOpt = False,
):
    """Solve one operating point on its exact periodic steady state and print the observables."""
    form, values = system_values(model, values)
    system = build_model(model, form, values)  # validated; the exported function rebuilds it
    if flow_speed is not None or flow_radius is not None:
        from .._parameters import optional_parameter_names
        from .dynamics import point_in_flow

        for name in optional_parameter_names(model, form):
            if name in values:
                raise UserError(f"{flag(name)}: the steady state in an external flow has no "
                                f"{name.replace('_', ' ')} term; leave out {flag(name)} or the "
                                "flow")
        return point_in_flow(system, model, form, values, flow_speed, flow_radius, as_json)
    config = solver_config(steps)
    from .._exported import exported_point
    from .._observable import observables
    from .._parameters import UNITS
    from .._point import PointResult
    from .._steady import status_message

    result = exported_point(model, form, config, enable_compilation_cache())(values)
    reported = {k: o for k, o in observables(PointResult, system).items() if o.sweep}
    res = {k: o.dtype(result[k]).item() for k, o in reported.items()}
    res["status"] = status_message(int(result["status"]))
    out = {"model": model, "form": form, **values, **res}
    if as_json:
        typer.echo(to_json(out))
        return
    units = {k: ("" if o.unit == "1" else o.unit) for k, o in reported.items()}
    rows = [(k, v, "" if UNITS[k] == "1" else UNITS[k]) for k, v in values.items()]
    rows += [(k, v, units.get(k, "")) for k, v in res.items()]
    print_table(rows, f"springwing point: {form} {model} system")
    if not res["converged"]:
        typer.echo("warning: the steady state did not converge; observables are NaN", err=True)
