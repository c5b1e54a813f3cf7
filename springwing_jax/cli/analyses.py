"""`springwing resonance` and `springwing optimise`: exact resonance and optimal springs."""

import math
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
    enable_compilation_cache,
    flag,
    solver_config,
    with_model_flags,
)

SERIES = (("series", "dimensional"),)


def _series_values(values, need, placeholder):
    """The flags of a dimensional series system: those in `need` given, `placeholder` (the
    parameters the analysis solves for or ignores) filled with 1.0, validated (a `ParameterError`
    names the flag)."""
    given = {k: v for k, v in values.items() if v is not None}
    for key in need:
        if key not in given:
            raise UserError(f"{flag(key)} is required")
    system = {**given, **{k: 1.0 for k in placeholder}}
    build_model("series", "dimensional", system)
    return system


@app.command()
@with_model_flags(SERIES, exclude=("frequency",))
def resonance(
    model: ModelOpt = "series",
    values: dict = None,
    steps: StepsOpt = 16,
    as_json: JsonOpt = False,
):
    """Exact resonant frequency, peak gain and quality factor of a dimensional series system."""
    if model != "series":
        raise UserError("--model: resonance is defined for the series system (the parallel "
                        "model has no kinematic gain)")
    values = _series_values(values, ("inertia", "stiffness", "drag", "loss", "motor_amplitude"),
                            ("frequency",))  # the frequency: what the search solves for
    config = solver_config(steps)
    from .. import closed_forms
    from .._exported import exported_resonance
    from .._observable import observables
    from .._resonance import PAPER_FREQUENCIES, Resonance, polyfit_resonance

    # The search and the paper's sampled gains, one exported, pre-traced function (as `point`).
    res, gains = exported_resonance(config, enable_compilation_cache())(values)
    f_poly, g_poly = polyfit_resonance(PAPER_FREQUENCIES, gains)
    reported = {k: o for k, o in observables(Resonance).items()
                if o.sweep and k != "converged"}
    out = {"model": "series", "motor_amplitude": values["motor_amplitude"]}
    out.update({k: o.dtype(res[k]).item() for k, o in reported.items()})
    out["polyfit_resonant_frequency"] = f_poly
    out["polyfit_peak_gain"] = g_poly
    out["quality_factor_paper_fit"] = float(closed_forms.quality_factor_fit(res["weis_fogh"]))
    out["converged"] = bool(res["converged"])
    units = {k: o.unit for k, o in reported.items() if o.unit != "1"}
    units.update(polyfit_resonant_frequency="Hz", motor_amplitude="deg")
    emit(out, as_json, "springwing resonance: dimensional series system", units)


@app.command()
@with_model_flags(SERIES + (("series", "nondimensional"),),
                  exclude=("stiffness", "reduced_stiffness"))
def optimise(
    model: ModelOpt = "series",
    values: dict = None,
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
    if values["loss"] is None:
        raise UserError("--loss is required")
    if not (0 < k_min < k_max < math.inf):
        raise UserError(f"--k-min/--k-max must satisfy 0 < k_min < k_max, got {k_min}, {k_max}")
    given = {k: v for k, v in values.items() if v is not None}
    nondim = "weis_fogh" in given
    if nondim:
        for name in given:
            if name not in ("weis_fogh", "loss", "reduced_friction"):
                raise UserError(f"{flag(name)} does not apply with --weis-fogh")
        # The reduced stiffness is what the optimiser solves for; 1.0 is a placeholder.
        values = {**given, "reduced_stiffness": 1.0}
        build_model("series", "nondimensional", values)  # validates, naming the flag
    else:
        if "reduced_friction" in given:
            raise UserError("--reduced-friction applies with --weis-fogh (--friction for a "
                            "dimensional wing)")
        values = _series_values(values, ("inertia", "drag", "loss", "motor_amplitude",
                                         "frequency"), ("stiffness",))  # stiffness: solved for
    config = solver_config(steps)
    from .._exported import exported_optimum
    from .._observable import observables
    from .._optimise import StiffnessOptimum

    form = "nondimensional" if nondim else "dimensional"
    # The scan and the golden-section search, one exported, pre-traced function (as `point`).
    res = exported_optimum(form, objective, (k_min, k_max), config,
                           enable_compilation_cache())(values)
    shown = {k: v for k, v in values.items() if k not in ("stiffness", "reduced_stiffness")}
    out = {"model": "series", "form": form, **shown, "objective": objective}
    if nondim:
        keys = ("reduced_stiffness", "gain", "efficiency", "bennett_reduced_stiffness")
    else:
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
