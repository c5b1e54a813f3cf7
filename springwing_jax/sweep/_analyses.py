"""Sweep-file analyses beyond the steady state: resonance tables, optimal springs and
minimum-gradient curves, each a vmapped function of a grid of systems.

A sweep file selects one with a top-level `analysis = "..."`; its grid omits the parameter the
analysis solves for (frequency for `resonance`, reduced stiffness for the others;
`resonant_step_response` solves for either, by form: `solved_parameter`). What each
writes is its result type's observables (`springwing_jax.observables`).
"""

import functools

import jax
import jax.numpy as jnp

from .._observable import observables
from .._optimise import (
    MinimumGradient,
    StiffnessOptimum,
    minimum_gradient_stiffness,
    optimal_stiffness,
)
from .._parameters import (
    SELF_EXCITED,
    SELF_EXCITED_OPTIONAL,
    make_model,
    make_self_excited,
    model_class,
    optional_parameter_names,
    parameter_names,
)
from .._point import PointResult
from .._resonance import Resonance, resonance
from .._selfexcited import SelfExcitedResult, solve_self_excited_gathered
from .._steady import SolverConfig
from ..dynamics import Flow, FlowSteadyState, StepResponse, flow_steady_state, step_response
from ..dynamics._flow_steady import _ATOL, _RTOL
from ..dynamics._regime import REGIME_TRANSIENT, classify_unlocked
from ..dynamics._step import SWEEP_TRANSIENT, ResonantStepResponse, resonant_step_response

ANALYSES = {
    "steady_state": dict(model=None, form=None, solves_for=None, result=PointResult),
    "resonance": dict(model="series", form="dimensional", solves_for="frequency",
                      result=Resonance),
    "optimal_gain": dict(model="series", form="nondimensional", solves_for="reduced_stiffness",
                         result=StiffnessOptimum),
    "optimal_efficiency": dict(model="series", form="nondimensional",
                               solves_for="reduced_stiffness", result=StiffnessOptimum),
    "minimum_gradient": dict(model="series", form="nondimensional",
                             solves_for="reduced_stiffness", result=MinimumGradient),
    "step_response": dict(model=None, form=None, solves_for=None, result=StepResponse),
    # Chosen by the grid keys `flow_speed`, `flow_radius` (`_grid._flow_analysis`).
    "flow_response": dict(model=None, form=None, solves_for=None, result=FlowSteadyState),
    # Series systems put at resonance first, then stepped; solves for K_hat (non-dimensional)
    # or the frequency (dimensional).
    "resonant_step_response": dict(
        model="series", form=None, result=ResonantStepResponse,
        solves_for={"nondimensional": "reduced_stiffness", "dimensional": "frequency"}),
    # A dimensional parallel system with the stretch-activation drive (docs/model.md §2.7):
    # its own parameter set (`_parameters.SELF_EXCITED`), the regime of every point
    # (`dynamics.self_excited_regime`: orbits, and transients where none is locked).
    "self_excited": dict(model="parallel", form="dimensional", solves_for=None,
                         result=SelfExcitedResult, parameters=SELF_EXCITED,
                         optional=SELF_EXCITED_OPTIONAL),
}
# Branches over a grid of dimensional systems (`continuation.hysteresis_map`): not a vmapped
# program (a branch is a loop around one), so it runs point by point, written whole at the end
# (`sweep/_hysteresis.py`); the frequency span is the file's `[continuation]` table.
ANALYSES["hysteresis"] = dict(model=None, form="dimensional", solves_for="frequency",
                              result=None)
STEP_RATIO = 1.2
"""`analysis = "step_response"` and `"resonant_step_response"`: the drive amplitude is stepped
up 20% at drive phase 0 (fixed-step transients, `dynamics._step.SWEEP_TRANSIENT`)."""

_ENGINE = "Dormand-Prince 8 (diffrax.Dopri8 tableau), fixed steps per half period"


def analysis_parameters(analysis, model, form):
    """`(required, optional)`: the parameters a sweep of `analysis` over a `(model, form)`
    system takes (the model's own, or the analysis's where it declares them)."""
    need = ANALYSES[analysis]
    if "parameters" in need:
        return tuple(need["parameters"]), tuple(need["optional"])
    return parameter_names(model, form), optional_parameter_names(model, form)


def integrator(analysis):
    """The methods an analysis integrates with, in words: the sweep Dataset's `integrator`
    attribute."""
    if analysis == "self_excited":
        return (f"orbits: {_ENGINE} (autonomous shooting at K_r = 0, forced with the filter "
                f"states above); unlocked points: Dormand-Prince 8, "
                f"{REGIME_TRANSIENT.steps_per_period} fixed steps per drive period")
    if analysis == "flow_response":
        return (f"diffrax.Dopri8, adaptive (rtol {_RTOL:g}, atol {_ATOL:g}), full periods with "
                f"and without the flow; started from the orbit without flow by {_ENGINE}")
    if analysis in ("step_response", "resonant_step_response"):
        return (f"steady state: {_ENGINE}; transient: Dormand-Prince 8, "
                f"{SWEEP_TRANSIENT.steps_per_period} fixed steps per drive period")
    return _ENGINE


# Fields that are NaN by definition for a sweep's form, so not written (the dimensional optimum
# `stiffness` of a non-dimensional problem).
_UNDEFINED = {"optimal_gain": {"stiffness"}, "optimal_efficiency": {"stiffness"},
              ("resonant_step_response", "nondimensional"): {"frequency"}}


def solved_parameter(analysis, form):
    """The parameter an analysis solves for in a sweep of that form (absent from its grid), or
    None."""
    solves = ANALYSES[analysis]["solves_for"]
    return solves.get(form) if isinstance(solves, dict) else solves


def variables(analysis, model, form):
    """`name -> Observable` of what an analysis (or the steady state) of a system reports."""
    found = observables(ANALYSES[analysis]["result"], model_class(model, form))
    undefined = set(_UNDEFINED.get(analysis, ())) | set(_UNDEFINED.get((analysis, form), ()))
    return {n: o for n, o in found.items() if o.sweep and n not in undefined}


@functools.cache
def analysis_solver(analysis, model, form, solver_items):
    """`jit(vmap(analysis))` for one analysis and solver configuration (cached per process)."""
    config = SolverConfig(**dict(solver_items))

    if analysis == "flow_response":
        @jax.jit
        def run(values):
            values = dict(values)
            flow = Flow(values.pop("flow_speed"), values.pop("flow_radius"))
            return jax.vmap(lambda s, f: flow_steady_state(s, f, config=config))(
                make_model(model, form, values), flow)

        return run
    if analysis == "self_excited":
        @jax.jit
        def run(values):
            # the orbits with the refinement run on the gathered points that need it, then
            # the transients of the points left without an orbit
            systems = make_self_excited(values)
            orbits = solve_self_excited_gathered(systems, config)
            return jax.vmap(lambda s, r: classify_unlocked(s, r))(systems, orbits)

        return run
    if analysis == "step_response":
        @jax.jit
        def run(values):
            return jax.vmap(lambda s: step_response(s, amplitude_ratio=STEP_RATIO,
                                                    config=config,
                                                    transient_config=SWEEP_TRANSIENT))(
                make_model(model, form, values))

        return run
    if analysis == "resonant_step_response":
        solved = solved_parameter(analysis, form)

        @jax.jit
        def run(values):
            # The solved parameter is the unknown: any placeholder value is ignored.
            like = next(iter(values.values()))
            systems = make_model(model, form, dict(values, **{solved: jnp.ones_like(like)}))
            return jax.vmap(lambda s: resonant_step_response(
                s, amplitude_ratio=STEP_RATIO, config=config,
                transient_config=SWEEP_TRANSIENT))(systems)

        return run
    if analysis == "resonance":
        def one(system):
            return resonance(system, config)

        @jax.jit
        def run(values):
            values = dict(values, frequency=jnp.ones_like(values["inertia"]))
            return jax.vmap(one)(make_model(model, form, values))
    else:
        def systems(values):
            # The reduced stiffness is the unknown: any placeholder value is ignored.
            return make_model(model, form, dict(
                values, reduced_stiffness=jnp.ones_like(values["weis_fogh"])))

        if analysis.startswith("optimal_"):
            objective = analysis.removeprefix("optimal_")

            def one(system):
                return optimal_stiffness(system, objective, config)
        else:
            def one(system):
                return minimum_gradient_stiffness(system, config)

        @jax.jit
        def run(values):
            return jax.vmap(one)(systems(values))
    return run
