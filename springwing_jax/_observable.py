"""The single definition of every reported quantity: name, unit, description, dtype.

A result type (`PointResult`, `Resonance`, `StiffnessOptimum`, ...) declares each of its fields
with `observable(...)`; everything that reports results (sweep variables, the CLI's table and
JSON keys, the exported point function's outputs, the experiment records) reads them back with
`observables(...)`. Adding an observable is one field here plus its computation.
"""

import dataclasses
from typing import NamedTuple

import equinox as eqx
import numpy as np


class Observable(NamedTuple):
    """One reported quantity.

    **Fields:** `name`; `unit` (`"1"` for dimensionless); `description`; `dtype` (a NumPy
    dtype: float64, bool or int32); `sweep` (written by sweeps and reported by the CLI; the
    status enumeration is not, `converged` says it).
    """

    name: str
    unit: str
    description: str
    dtype: type
    sweep: bool


_KEY = "springwing_observable"


def observable(unit, description, *, dtype=np.float64, nondimensional_unit=None,
               series_only=False, sweep=True, **kwargs):
    """An `eqx.field` carrying the metadata of a reported quantity.

    **Arguments:**

    - `unit`: the unit for dimensional operating points (SI; angles in rad).
    - `description`: one line, for Dataset attributes and documentation.
    - `dtype`: the NumPy dtype it is stored as.
    - `nondimensional_unit`: the unit for non-dimensional points, when it differs.
    - `series_only`: defined for the series model only (the kinematic gain).
    - `sweep`: written to sweep outputs and printed by the CLI.
    - `kwargs`: passed on to `eqx.field` (for example `static=True`).
    """
    meta = dict(unit=unit, description=description, dtype=dtype, sweep=sweep,
                nondimensional_unit=unit if nondimensional_unit is None else nondimensional_unit,
                series_only=series_only)
    return eqx.field(metadata={_KEY: meta}, **kwargs)


def as_array(value):
    """The array of a result field: an `eqx.Enumeration` item becomes its integer code."""
    return value._value if hasattr(value, "_enumeration") else value


def observables(result_type, model=None):
    """The observables of a result type, in field order, as `{name: Observable}`.

    **Arguments:**

    - `result_type`: a result class (`PointResult`, `Resonance`, ...) or an instance of one.
    - `model`: optional model class or instance (`SeriesSpringWing`, ...): units then follow
      its form (dimensional or not) and series-only quantities are dropped for parallel models.
    """
    cls = result_type if isinstance(result_type, type) else type(result_type)
    dimensional = True if model is None else bool(model.dimensional)
    series = True if model is None else bool(model.series)
    out = {}
    for f in dataclasses.fields(cls):
        meta = f.metadata.get(_KEY)
        if meta is None or (meta["series_only"] and not series):
            continue
        unit = meta["unit"] if dimensional else meta["nondimensional_unit"]
        out[f.name] = Observable(f.name, unit, meta["description"], meta["dtype"], meta["sweep"])
    return out
