"""Which quantities a measured record shares with a simulated one, and their units.

A measured trial and a simulated operating point are the same kind of record: the observables of
`PointResult` (names, units and descriptions from its field metadata, as `springwing sweep`
writes them; docs/model.md §4). A trial is measured for those that `TrialAnalysis` has a field
of the same name for; the others (the steady-state solver's diagnostics, properties of the
simulated orbit) appear only as the engine's values, `simulated_<name>`.
"""

import dataclasses

from .._observable import observables
from .._point import PointResult
from ..models import SeriesSpringWing
from ._analyse import TrialAnalysis

SIMULATED_PREFIX = "simulated_"
"""Prefix of the engine's values at a trial's fitted drive in an analysed Dataset."""


def simulated_observables():
    """`{name: Observable}` of a dimensional series point as a sweep writes them."""
    return {n: o for n, o in observables(PointResult, SeriesSpringWing).items() if o.sweep}


def measured_observables():
    """The observables of a simulated point that a trial is measured for."""
    fields = {f.name for f in dataclasses.fields(TrialAnalysis)}
    return {n: o for n, o in simulated_observables().items() if n in fields}


def unmeasured_observables():
    """The names of a simulated point's observables that a trial is not measured for."""
    return [n for n in simulated_observables() if n not in measured_observables()]
