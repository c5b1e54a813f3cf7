"""`springwing step`: the wing's response to a step in the drive amplitude (transient with
diffrax between two exact steady states)."""

from typing import Annotated

import typer

from ._app import app
from ._common import (
    F,
    JsonOpt,
    ModelOpt,
    UserError,
    build_model,
    emit,
    system_values,
    to_json,
    with_model_flags,
)


@app.command()
@with_model_flags(help={"motor_amplitude": "Motor amplitude before the step",
                        "torque_amplitude": "Torque amplitude before the step"})
def step(
    model: ModelOpt = "series",
    values: dict = None,
    to_motor_amplitude: Annotated[F, typer.Option(help="Motor amplitude after (deg).")] = None,
    to_torque_amplitude: Annotated[F, typer.Option(help="Torque amplitude after (N m).")]
    = None,
    amplitude_ratio: Annotated[F, typer.Option(help="Drive amplitude after / before.")] = None,
    periods: Annotated[int, typer.Option(help="Drive periods integrated after the step.")] = 40,
    as_json: JsonOpt = False,
):
    """Step the drive amplitude at drive phase 0 and report how many wingbeats the wing
    amplitude needs to follow (63% and 90% of the change), overshoot and transient energy."""
    form, values = system_values(model, values)
    targets = {"--to-motor-amplitude": to_motor_amplitude,
               "--to-torque-amplitude": to_torque_amplitude, "--amplitude-ratio": amplitude_ratio}
    given = [k for k, v in targets.items() if v is not None]
    if len(given) != 1:
        raise UserError("give exactly one of --to-motor-amplitude (series), "
                        "--to-torque-amplitude (parallel), --amplitude-ratio")
    if to_motor_amplitude is not None and (model != "series" or form != "dimensional"):
        raise UserError("--to-motor-amplitude applies to a dimensional series system")
    if to_torque_amplitude is not None and (model != "parallel" or form != "dimensional"):
        raise UserError("--to-torque-amplitude applies to a dimensional parallel system")
    value = targets[given[0]]
    if not (value > 0 and value < float("inf")):
        raise UserError(f"{given[0]} must be a positive number, got {value!r}")
    if periods < 1 or periods > 10000:
        raise UserError(f"--periods must be between 1 and 10000, got {periods!r}")
    system = build_model(model, form, values)
    del system  # validated; the exported function rebuilds it
    import math

    from .._exported import exported_step
    from ._common import enable_compilation_cache

    target = math.radians(value) if to_motor_amplitude is not None else value
    step_fn = exported_step(model, form, amplitude_ratio is not None, periods,
                            cache_dir=enable_compilation_cache())
    try:
        r, amps = step_fn(values, target)
    except ValueError as err:  # a term the step response does not model (a friction)
        raise UserError(str(err)) from None
    out = {"model": model, "form": form, **values}
    for name in ("amplitude_before", "amplitude_after", "drive_before", "drive_after",
                 "rise_periods_63", "rise_periods_90", "overshoot", "transient_energy"):
        out[name] = r[name]
    out["settled"] = bool(r["settled"])
    out["converged"] = bool(r["converged"])
    dimensional = form == "dimensional"
    angle = "rad" if dimensional else "(th0 before)"
    units = {"amplitude_before": angle, "amplitude_after": angle,
             "transient_energy": "J" if dimensional else "(I w^2 th0^2)",
             "rise_periods_63": "periods", "rise_periods_90": "periods"}
    if as_json:
        import json

        text = to_json(out)
        data = json.loads(text)
        data["amplitudes"] = [a if math.isfinite(a) else None for a in amps]
        typer.echo(json.dumps(data, indent=2))
    else:
        emit(out, False, f"springwing step: {form} {model} system", units)
        typer.echo("  wing amplitude per period after the step: "
                   + " ".join(f"{a:.6g}" for a in amps[:12]) + (" ..." if len(amps) > 12 else ""))
    if not out["converged"]:
        typer.echo("warning: a steady state or the transient failed; results are NaN", err=True)


def point_in_flow(system, model, form, values, flow_speed, flow_radius, as_json):
    """`springwing point ... --flow-speed U --flow-radius R`: the full-period steady state in an
    external flow (`springwing_jax.dynamics.flow_steady_state`)."""
    import math

    if flow_speed is None or flow_radius is None:
        raise UserError("--flow-speed and --flow-radius go together")
    if form != "dimensional":
        raise UserError("--flow-speed needs a dimensional system (the flow ratio depends on "
                        "the wing amplitude in radians)")
    if not math.isfinite(flow_speed):
        raise UserError(f"--flow-speed must be finite, got {flow_speed!r}")
    if not (flow_radius > 0 and math.isfinite(flow_radius)):
        raise UserError(f"--flow-radius must be positive, got {flow_radius!r}")
    from .._exported import exported_flow_point
    from ._common import enable_compilation_cache

    del system  # validated; the exported function rebuilds it
    r = exported_flow_point(model, cache_dir=enable_compilation_cache())(
        values, flow_speed, flow_radius)
    from .._observable import observables
    from .._parameters import UNITS, model_class
    from ..dynamics import FlowSteadyState

    # Keys, units and dtypes as `FlowSteadyState` and `dynamics.Flow` declare them.
    reported = {k: o for k, o in observables(FlowSteadyState, model_class(model, form)).items()
                if o.sweep}
    out = {"model": model, "form": form, **values, "flow_speed": flow_speed,
           "flow_radius": flow_radius}
    out.update({k: o.dtype(r[k]).item() for k, o in reported.items()})
    units = {k: UNITS[k] for k in (*values, "flow_speed", "flow_radius")}
    units.update({k: o.unit for k, o in reported.items()})
    units = {k: "" if u == "1" else u for k, u in units.items()}
    emit(out, as_json, f"springwing point: {model} system in a flow", units)
    if not out["converged"]:
        typer.echo("warning: the steady state in the flow did not converge; results are NaN",
                   err=True)
