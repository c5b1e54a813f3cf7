"""`springwing resonance` and `springwing optimise`: exact resonance and optimal springs."""

import math
from typing import Annotated

import typer

from ._app import app
from ._common import (
    DragOpt,
    F,
    FrequencyOpt,
    InertiaOpt,
    JsonOpt,
    LossOpt,
    ModelOpt,
    MotorAmplitudeOpt,
    StepsOpt,
    StiffnessOpt,
    UserError,
    WeisFoghOpt,
    build_model,
    emit,
    enable_compilation_cache,
    flag,
    series_system,
    solver_config,
)


@app.command()
def resonance(
    model: ModelOpt = "series",
    inertia: InertiaOpt = None,
    stiffness: StiffnessOpt = None,
    drag: DragOpt = None,
    loss: LossOpt = None,
    motor_amplitude: MotorAmplitudeOpt = None,
    steps: StepsOpt = 16,
    as_json: JsonOpt = False,
):
    """Exact resonant frequency, peak gain and quality factor of a dimensional series system."""
    if model != "series":
        raise UserError("--model: resonance is defined for the series system (the parallel "
                        "model has no kinematic gain)")
    series_system(inertia, stiffness, drag, loss, motor_amplitude, None,  # validates
                  ("inertia", "stiffness", "drag", "loss", "motor_amplitude"))
    config = solver_config(steps)
    from .. import closed_forms
    from .._exported import exported_resonance
    from .._observable import observables
    from .._resonance import PAPER_FREQUENCIES, Resonance, polyfit_resonance

    values = dict(inertia=inertia, stiffness=stiffness, drag=drag, loss=loss,
                  motor_amplitude=motor_amplitude, frequency=1.0)  # frequency: ignored
    # The search and the paper's sampled gains, one exported, pre-traced function (as `point`).
    res, gains = exported_resonance(config, enable_compilation_cache())(values)
    f_poly, g_poly = polyfit_resonance(PAPER_FREQUENCIES, gains)
    reported = {k: o for k, o in observables(Resonance).items()
                if o.sweep and k != "converged"}
    out = {"model": "series", "motor_amplitude": motor_amplitude}
    out.update({k: o.dtype(res[k]).item() for k, o in reported.items()})
    out["polyfit_resonant_frequency"] = f_poly
    out["polyfit_peak_gain"] = g_poly
    out["quality_factor_paper_fit"] = float(closed_forms.quality_factor_fit(res["weis_fogh"]))
    out["converged"] = bool(res["converged"])
    units = {k: o.unit for k, o in reported.items() if o.unit != "1"}
    units.update(polyfit_resonant_frequency="Hz", motor_amplitude="deg")
    emit(out, as_json, "springwing resonance: dimensional series system", units)


@app.command()
def optimise(
    model: ModelOpt = "series",
    weis_fogh: WeisFoghOpt = None,
    inertia: Annotated[F, typer.Option(help="Total inertia I (kg m^2), dimensional.")] = None,
    drag: DragOpt = None,
    loss: LossOpt = None,
    motor_amplitude: MotorAmplitudeOpt = None,
    frequency: FrequencyOpt = None,
    objective: Annotated[str, typer.Option(help="gain | efficiency")] = "efficiency",
    k_min: Annotated[float, typer.Option(help="Lower bound of K_hat.")] = 0.2,
    k_max: Annotated[float, typer.Option(help="Upper bound of K_hat.")] = 5.0,
    steps: StepsOpt = 16,
    as_json: JsonOpt = False,
):
    """The spring that maximises gain or efficiency: non-dimensional (--weis-fogh) or for a
    dimensional series wing (--inertia --drag --motor-amplitude --frequency)."""
    if model != "series":
        raise UserError("--model: stiffness optimisation is implemented for the series system")
    if objective not in ("gain", "efficiency"):
        raise UserError(f"--objective must be gain or efficiency, got {objective!r}")
    if loss is None:
        raise UserError("--loss is required")
    if not (0 < k_min < k_max < math.inf):
        raise UserError(f"--k-min/--k-max must satisfy 0 < k_min < k_max, got {k_min}, {k_max}")
    nondim = weis_fogh is not None
    if nondim:
        for name, val in (("inertia", inertia), ("drag", drag),
                          ("motor_amplitude", motor_amplitude), ("frequency", frequency)):
            if val is not None:
                raise UserError(f"{flag(name)} does not apply with --weis-fogh")
        # The reduced stiffness is what the optimiser solves for; 1.0 is a placeholder.
        values = dict(weis_fogh=weis_fogh, reduced_stiffness=1.0, loss=loss)
        build_model("series", "nondimensional", values)  # validates, naming the flag
    else:
        series_system(inertia, None, drag, loss, motor_amplitude, frequency,
                      ("inertia", "drag", "loss", "motor_amplitude", "frequency"))
        values = dict(inertia=inertia, stiffness=1.0, drag=drag, loss=loss,
                      motor_amplitude=motor_amplitude, frequency=frequency)  # stiffness: ignored
    config = solver_config(steps)
    from .._exported import exported_optimum
    from .._observable import observables
    from .._optimise import StiffnessOptimum

    form = "nondimensional" if nondim else "dimensional"
    # The scan and the golden-section search, one exported, pre-traced function (as `point`).
    res = exported_optimum(form, objective, (k_min, k_max), config,
                           enable_compilation_cache())(values)
    if nondim:
        out = {"model": "series", "form": "nondimensional", "weis_fogh": weis_fogh,
               "loss": loss, "objective": objective}
        keys = ("reduced_stiffness", "gain", "efficiency", "bennett_reduced_stiffness")
    else:
        out = {"model": "series", "form": "dimensional", "inertia": inertia, "drag": drag,
               "loss": loss, "motor_amplitude": motor_amplitude, "frequency": frequency,
               "objective": objective}
        keys = ("stiffness", "reduced_stiffness", "gain", "efficiency", "weis_fogh",
                "bennett_reduced_stiffness")
    out.update({k: res[k] for k in keys})
    out["converged"] = bool(res["converged"])
    units = {k: o.unit for k, o in observables(StiffnessOptimum).items() if o.unit != "1"}
    emit(out, as_json, f"springwing optimise: maximise {objective}",
         {**units, "motor_amplitude": "deg", "frequency": "Hz"})
    if not out["converged"]:
        typer.echo("warning: the optimum lies at a bound of the search or a solve failed",
                   err=True)
