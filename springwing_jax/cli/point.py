"""`springwing point`: one operating point on its exact periodic steady state."""

from typing import Annotated

import typer

from . import app
from ._common import (
    DragOpt,
    F,
    FrequencyOpt,
    InertiaOpt,
    JsonOpt,
    LossOpt,
    ModelOpt,
    StepsOpt,
    StiffnessOpt,
    UserError,
    WeisFoghOpt,
    check_finite_flags,
    enable_compilation_cache,
    print_table,
    system_values,
    to_json,
)


@app.command()
def point(
    model: ModelOpt = "series",
    inertia: InertiaOpt = None,
    stiffness: StiffnessOpt = None,
    drag: DragOpt = None,
    loss: LossOpt = None,
    motor_amplitude: Annotated[F, typer.Option(help="Motor amplitude (degrees), series.")] = None,
    torque_amplitude: Annotated[F, typer.Option(help="Torque amplitude (N m), parallel.")] = None,
    frequency: FrequencyOpt = None,
    weis_fogh: WeisFoghOpt = None,
    reduced_stiffness: Annotated[F, typer.Option(help="Reduced stiffness K_hat.")] = None,
    steps: StepsOpt = 16,
    as_json: JsonOpt = False,
):
    """Solve one operating point on its exact periodic steady state and print the observables."""
    form, values = system_values(inertia, stiffness, drag, loss, motor_amplitude,
                                  torque_amplitude, frequency, weis_fogh, reduced_stiffness, model)
    check_finite_flags(values)
    import springwing_jax as sw

    from .._parameters import UNITS, make_model

    try:
        system = make_model(model, form, values)
        config = sw.SolverConfig(steps=steps)
    except ValueError as err:
        raise UserError(str(err)) from None
    del system  # validated; the exported function rebuilds it from the same values
    from .._exported import exported_point

    result = exported_point(model, form, config, enable_compilation_cache())(values)
    out = {"model": model, "form": form}
    out.update(values)
    keys = ("wing_amplitude", "phase", "gain", "efficiency", "weis_fogh", "reduced_stiffness",
            "forcing_amplitude", "work_aero", "work_structural", "work_motor_net",
            "work_motor_positive", "energy_residual", "residual")
    res = {k: result[k] for k in keys}
    if model == "parallel":
        res.pop("gain")
    res["converged"] = bool(result["converged"])
    res["status"] = sw.STATUS_MESSAGES[int(result["status"])]
    out.update(res)
    if as_json:
        typer.echo(to_json(out))
        return
    work_unit = "J" if form == "dimensional" else "(I w^2 th0^2)"
    units = {"wing_amplitude": "rad", "phase": "rad", **{k: work_unit for k in keys
             if k.startswith("work_")}}
    rows = [(k, v, UNITS.get(k, "")) for k, v in values.items()]
    rows += [(k, v, units.get(k, "")) for k, v in res.items()]
    print_table(rows, f"springwing point: {form} {model} system")
    if not res["converged"]:
        typer.echo("warning: the steady state did not converge; observables are NaN", err=True)
