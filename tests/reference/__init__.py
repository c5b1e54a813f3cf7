"""The committed scipy reference (`points.json`) and its generator (`generate.py`).

`load()` returns the fixture as a dict; `group(form, kind)` the points of one model kind with the
engine's model class and its fields as arrays, so that a test solves a whole kind in one
`jit(vmap(...))` call.
"""

import functools
import json
import os

import numpy as np

PATH = os.path.join(os.path.dirname(__file__), "points.json")
GROUPS = (("dimensional", "series"), ("dimensional", "parallel"),
          ("nondimensional", "series"), ("nondimensional", "parallel"))


@functools.cache
def load():
    with open(PATH) as f:
        return json.load(f)


def model_class(form, kind):
    import springwing_jax as sw

    return {("dimensional", "series"): sw.SeriesSpringWing,
            ("dimensional", "parallel"): sw.ParallelSpringWing,
            ("nondimensional", "series"): sw.NondimensionalSeries,
            ("nondimensional", "parallel"): sw.NondimensionalParallel}[(form, kind)]


def group(form, kind):
    """`(points, fields)`: the fixture's points of one kind and their parameters as arrays."""
    points = [p for p in load()["points"] if p["form"] == form and p["kind"] == kind]
    names = list(points[0]["params"])
    fields = {k: np.array([p["params"][k] for p in points], dtype=np.float64) for k in names}
    return points, fields


def reference_array(points, key):
    return np.array([p["reference"].get(key, np.nan) for p in points], dtype=np.float64)
