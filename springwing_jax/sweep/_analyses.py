"""Sweep-file analyses beyond the steady state: resonance tables, optimal springs and
minimum-gradient curves, each a vmapped function of a grid of systems.

A sweep file selects one with a top-level `analysis = "..."`; its grid omits the parameter the
analysis solves for (frequency for `resonance`, reduced stiffness for the others).
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np

from .._parameters import make_model
from .._steady import SolverConfig

ANALYSES = {
    "steady_state": dict(model=None, form=None, solves_for=None),
    "resonance": dict(model="series", form="dimensional", solves_for="frequency"),
    "optimal_gain": dict(model="series", form="nondimensional", solves_for="reduced_stiffness"),
    "optimal_efficiency": dict(model="series", form="nondimensional",
                               solves_for="reduced_stiffness"),
    "minimum_gradient": dict(model="series", form="nondimensional",
                             solves_for="reduced_stiffness"),
}

_F = np.float64
_B = np.bool_
VARIABLES = {
    "resonance": {
        "resonant_frequency": ("Hz", "frequency of maximum kinematic gain", _F),
        "peak_gain": ("1", "kinematic gain at resonance", _F),
        "quality_factor": ("1", "Q = f_r / (f_hi - f_lo), half-maximum width", _F),
        "lower_frequency": ("Hz", "half-maximum frequency below resonance", _F),
        "upper_frequency": ("Hz", "half-maximum frequency above resonance", _F),
        "natural_frequency": ("Hz", "sqrt(k / I) / (2 pi)", _F),
        "weis_fogh": ("1", "Weis-Fogh number at resonance", _F),
        "reduced_stiffness": ("1", "reduced stiffness at resonance", _F),
        "bennett_frequency": ("Hz", "f_n / (1 + 4/N^2)^(1/4) at that N", _F),
        "efficiency": ("1", "dynamic efficiency at resonance", _F),
        "converged": ("1", "peak bracketed and all solves converged", _B),
    },
    "optimal": {
        "reduced_stiffness": ("1", "optimal reduced stiffness", _F),
        "gain": ("1", "kinematic gain at the optimum", _F),
        "efficiency": ("1", "dynamic efficiency at the optimum", _F),
        "bennett_reduced_stiffness": ("1", "sqrt(1 + 4/N^2)", _F),
        "converged": ("1", "optimum bracketed inside the bounds and solves converged", _B),
    },
    "minimum_gradient": {
        "reduced_stiffness": ("1", "K_hat minimising |grad eta| over (N, K_hat)", _F),
        "gradient_norm": ("1", "|grad eta| there", _F),
        "efficiency": ("1", "dynamic efficiency there", _F),
        "converged": ("1", "minimum bracketed and solves converged", _B),
    },
}


def variables(analysis):
    key = "optimal" if analysis.startswith("optimal_") else analysis
    return VARIABLES[key]


@functools.cache
def analysis_solver(analysis, model, form, solver_items):
    """`jit(vmap(analysis))` for one analysis and solver configuration (cached per process)."""
    from ..optimise import minimum_gradient_stiffness, optimal_reduced_stiffness
    from ..resonance import resonance

    config = SolverConfig(**dict(solver_items))

    if analysis == "resonance":
        def one(system):
            return resonance(system, config)

        @jax.jit
        def run(values):
            values = dict(values, frequency=jnp.ones_like(values["inertia"]))
            return jax.vmap(one)(make_model(model, form, values))
    elif analysis.startswith("optimal_"):
        objective = analysis.removeprefix("optimal_")

        @jax.jit
        def run(values):
            return jax.vmap(
                lambda n, g: optimal_reduced_stiffness(n, g, objective, config)
            )(values["weis_fogh"], values["loss"])
    else:
        @jax.jit
        def run(values):
            return jax.vmap(lambda n, g: minimum_gradient_stiffness(n, g, config))(
                values["weis_fogh"], values["loss"]
            )
    return run
