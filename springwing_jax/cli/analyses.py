"""`springwing resonance` and `springwing optimise`: exact resonance and optimal springs."""

import math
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
    emit,
    enable_compilation_cache,
    series_system,
)


@app.command()
def resonance(
    model: ModelOpt = "series",
    inertia: InertiaOpt = None,
    stiffness: StiffnessOpt = None,
    drag: DragOpt = None,
    loss: LossOpt = None,
    motor_amplitude: Annotated[F, typer.Option(help="Motor amplitude (degrees).")] = None,
    steps: StepsOpt = 16,
    as_json: JsonOpt = False,
):
    """Exact resonant frequency, peak gain and quality factor of a dimensional series system."""
    if model != "series":
        raise UserError("--model: resonance is defined for the series system (spec section 3)")
    system = series_system(inertia, stiffness, drag, loss, motor_amplitude, None,
                            ("inertia", "stiffness", "drag", "loss", "motor_amplitude"))
    enable_compilation_cache()
    import equinox as eqx

    import springwing_jax as sw

    from ..resonance import PAPER_FREQUENCIES, polyfit_resonance, sampled_gains, solve_resonance

    config = sw.SolverConfig(steps=steps)
    res = solve_resonance(system, config)
    gains = eqx.filter_jit(sampled_gains)(system, PAPER_FREQUENCIES, config)
    f_poly, g_poly = polyfit_resonance(PAPER_FREQUENCIES, gains)
    keys = ("resonant_frequency", "peak_gain", "quality_factor", "lower_frequency",
            "upper_frequency", "natural_frequency", "weis_fogh", "reduced_stiffness",
            "bennett_frequency", "efficiency")
    out = {"model": "series", "motor_amplitude": motor_amplitude}
    out.update({k: float(getattr(res, k)) for k in keys})
    out["polyfit_resonant_frequency"] = f_poly
    out["polyfit_peak_gain"] = g_poly
    out["quality_factor_paper_fit"] = float(sw.closed_forms.quality_factor_fit(res.weis_fogh))
    out["converged"] = bool(res.converged)
    units = {k: "Hz" for k in keys if k.endswith("frequency")}
    units.update(polyfit_resonant_frequency="Hz", motor_amplitude="deg")
    emit(out, as_json, "springwing resonance: dimensional series system", units)


@app.command()
def optimise(
    model: ModelOpt = "series",
    weis_fogh: WeisFoghOpt = None,
    inertia: Annotated[F, typer.Option(help="Total inertia I (kg m^2), dimensional.")] = None,
    drag: DragOpt = None,
    loss: LossOpt = None,
    motor_amplitude: Annotated[F, typer.Option(help="Motor amplitude (degrees).")] = None,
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
        for flag, val in (("inertia", inertia), ("drag", drag),
                          ("motor-amplitude", motor_amplitude), ("frequency", frequency)):
            if val is not None:
                raise UserError(f"--{flag} does not apply with --weis-fogh")
        check_finite_flags({"weis_fogh": weis_fogh, "loss": loss})
        if weis_fogh <= 0:
            raise UserError(f"--weis-fogh must be positive, got {weis_fogh}")
        if loss < 0:
            raise UserError(f"--loss must be non-negative, got {loss}")
    else:
        system = series_system(inertia, None, drag, loss, motor_amplitude, frequency,
                                ("inertia", "drag", "motor_amplitude", "frequency"))
    enable_compilation_cache()
    import jax.numpy as jnp

    import springwing_jax as sw

    from ..optimise import solve_optimal_reduced_stiffness, solve_optimal_stiffness

    config = sw.SolverConfig(steps=steps)
    bounds = (k_min, k_max)
    if nondim:
        res = solve_optimal_reduced_stiffness(jnp.asarray(weis_fogh), jnp.asarray(loss),
                                              objective, config, bounds)
        out = {"model": "series", "form": "nondimensional", "weis_fogh": weis_fogh,
               "loss": loss, "objective": objective}
        keys = ("reduced_stiffness", "gain", "efficiency", "bennett_reduced_stiffness")
    else:
        res = solve_optimal_stiffness(system.inertia, system.drag, system.loss,
                                      system.motor_amplitude, system.frequency, objective,
                                      config, bounds)
        out = {"model": "series", "form": "dimensional", "inertia": inertia, "drag": drag,
               "loss": loss, "motor_amplitude": motor_amplitude, "frequency": frequency,
               "objective": objective}
        keys = ("stiffness", "reduced_stiffness", "gain", "efficiency", "weis_fogh",
                "bennett_reduced_stiffness")
    out.update({k: float(getattr(res, k)) for k in keys})
    out["converged"] = bool(res.converged)
    emit(out, as_json, f"springwing optimise: maximise {objective}",
          {"stiffness": "N m/rad", "motor_amplitude": "deg", "frequency": "Hz"})
    if not res.converged:
        typer.echo("warning: the optimum lies at a bound of the search or a solve failed",
                   err=True)
