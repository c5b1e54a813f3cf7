"""Which quantities a measured record shares with a simulated one, and their units.

A measured trial and a simulated operating point are the same kind of record: the observables of
`PointResult` (names, units and descriptions from its field metadata, as `springwing sweep`
writes them), less the diagnostics of the steady-state solve that a measurement does not have
(docs/model.md §4).
"""

from .._observable import observables
from .._point import PointResult
from ..models import SeriesSpringWing

SOLVE_DIAGNOSTICS = frozenset({"converged", "residual", "iterations"})
"""Observables of a simulated point that describe the solver, not the motion."""

SIMULATED_PREFIX = "simulated_"
"""Prefix of the engine's values at a trial's fitted drive in an analysed Dataset."""


def simulated_observables():
    """`{name: Observable}` of a dimensional series point as a sweep writes them."""
    return {n: o for n, o in observables(PointResult, SeriesSpringWing).items() if o.sweep}


def measured_observables():
    """The observables a trial is measured for: those of a simulated point less the solver's."""
    return {n: o for n, o in simulated_observables().items() if n not in SOLVE_DIAGNOSTICS}
