"""Sweep files: TOML in, a validated `SweepSpec` out, before any work starts.

```toml
model = "series"            # series | parallel
form = "nondimensional"     # dimensional | nondimensional

[grid]                      # one key per parameter of the system, in the order of the dims
weis_fogh = { geomspace = [0.5, 10, 100] }
reduced_stiffness = { linspace = [0.3, 3, 100] }
loss = [0.0, 0.1, 0.2, 0.5]

[solver]                    # optional: SolverConfig fields
steps = 16

[output]                    # optional
chunk_size = 8192
```

A grid value is a number (a scalar coordinate: stored as an attribute-like scalar coordinate,
not a dimension), a list (a dimension, even of length 1), `{ linspace = [a, b, n] }`,
`{ geomspace = [a, b, n] }` or `{ arange = [start, stop, step] }`. `arange` includes `stop` when
it lies on the grid to within 1e-9 of a step (so `{ arange = [10, 65, 5] }` gives 10, 15, ..., 65),
unlike `numpy.arange`.

The keys `flow_speed` (m/s, signed) and `flow_radius` (m, positive) of an external flow
(declared by `dynamics.Flow`), given together in a dimensional grid, make the sweep the steady
state in that flow (analysis `flow_response`, docs/model.md §5.9).
"""

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._parameters import (
    BOUNDED,
    FLOW,
    FORMS,
    MODELS,
    NONNEGATIVE,
    SIGNED,
)
from .._steady import SolverConfig
from ._analyses import ANALYSES, analysis_parameters, solved_parameter

MAX_BRANCHES = 10_000
"""The most grid points of a `hysteresis` sweep: one branch each, about a second apiece."""
TOP_KEYS = ("model", "form", "analysis", "grid", "solver", "output", "continuation")
# The `[solver]` table takes the `SolverConfig` fields, each of its default's type.
SOLVER_KEYS = {f.name: type(f.default) for f in dataclasses.fields(SolverConfig)}
OUTPUT_KEYS = {"chunk_size": int}
DEFAULT_CHUNK = 8192
MAX_POINTS = 10**9
MAX_AXIS = 10**7  # values per dimension: each dimension's coordinates are held in memory


class SweepError(ValueError):
    """A malformed sweep file; the message names the key."""


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep: system, grid axes in order, solver and output settings."""

    model: str
    form: str
    axes: dict  # name -> 1-D float array (dimensions, in order)
    scalars: dict  # name -> float (scalar coordinates)
    solver: dict = field(default_factory=dict)
    chunk_size: int = DEFAULT_CHUNK
    source: str = ""
    analysis: str = "steady_state"
    span: tuple | None = None  # the `hysteresis` analysis's frequency span (Hz)

    @property
    def shape(self):
        return tuple(len(v) for v in self.axes.values())

    @property
    def size(self):
        return math.prod(self.shape)

    def to_dict(self):
        """The resolved sweep: every axis as an explicit list (stored in the output's attrs)."""
        return {
            "analysis": self.analysis,
            "model": self.model,
            "form": self.form,
            "grid": {**{k: [float(x) for x in v] for k, v in self.axes.items()},
                     **{k: float(v) for k, v in self.scalars.items()}},
            "solver": dict(self.solver),
            "output": {"chunk_size": self.chunk_size},
            **({"continuation": {"from": self.span[0], "to": self.span[1]}}
               if self.span is not None else {}),
        }


def _number(key, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SweepError(f"{key}: expected a number, got {type(value).__name__} {value!r}")
    if not math.isfinite(value):
        raise SweepError(f"{key}: must be finite, got {value!r}")
    return float(value)


def _count(key, value):
    if isinstance(value, bool) or not isinstance(value, int) or isinstance(value, float):
        raise SweepError(f"{key}: the number of points must be an integer, got {value!r}")
    if value < 1:
        raise SweepError(f"{key}: the number of points must be at least 1, got {value}")
    if value > MAX_POINTS:
        raise SweepError(f"{key}: {value} points is more than the limit of {MAX_POINTS}")
    return value


def _within(key, n, budget):
    if n > MAX_AXIS:
        raise SweepError(f"{key}: {n} values is more than the limit of {MAX_AXIS} per dimension")
    if n > budget:
        raise SweepError(f"{key}: takes the grid past the limit of {MAX_POINTS} points")
    return n


def _axis(key, value, budget=MAX_POINTS):
    """One grid value -> (array, is_dimension); `budget`: the most points it may have."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return np.array([_number(key, value)]), False
    if isinstance(value, list):
        if not value:
            raise SweepError(f"{key}: empty list")
        _within(key, len(value), budget)
        return np.array([_number(f"{key}[{i}]", v) for i, v in enumerate(value)]), True
    if isinstance(value, dict):
        if len(value) != 1:
            raise SweepError(
                f"{key}: a range table needs exactly one of linspace, geomspace, arange; "
                f"got {', '.join(value) or 'nothing'}"
            )
        (kind, args), = value.items()
        if kind not in ("linspace", "geomspace", "arange"):
            raise SweepError(f"{key}: unknown range {kind!r} (use linspace, geomspace or arange)")
        if not isinstance(args, list) or len(args) != 3:
            raise SweepError(f"{key}.{kind}: expected a list of 3 numbers, got {args!r}")
        if kind == "arange":
            start, stop, step = (_number(f"{key}.arange", a) for a in args)
            span = (stop - start) / step if step != 0 else -1.0
            if not span >= 0:
                raise SweepError(f"{key}.arange: step {step} does not lead from {start} to {stop}")
            if not span < MAX_POINTS:  # also an overflow to inf
                raise SweepError(f"{key}.arange: more than {MAX_POINTS} points")
            n = _within(key, math.floor(span + 1e-9) + 1, budget)
            # Rounded to 12 significant digits: 0.5 + 17 * 0.2 is 3.9, not 3.9000000000000004.
            return np.array([float(f"{v:.12g}") for v in start + step * np.arange(n)]), True
        a, b = _number(f"{key}.{kind}", args[0]), _number(f"{key}.{kind}", args[1])
        n = _within(key, _count(f"{key}.{kind}", args[2]), budget)
        if kind == "geomspace":
            if a <= 0 or b <= 0:
                raise SweepError(f"{key}.geomspace: bounds must be positive, got {a}, {b}")
            return np.geomspace(a, b, n), True
        return np.linspace(a, b, n), True
    raise SweepError(
        f"{key}: expected a number, a list or a range table, got {type(value).__name__}"
    )


def _check_values(key, arr):
    if FLOW.get(key, {}).get("signed") or key in SIGNED:
        return  # any finite number (checked by `_number`)
    positive = key not in NONNEGATIVE
    bad = ~(arr > 0) if positive else ~(arr >= 0)
    if np.any(bad):
        what = "positive" if positive else "non-negative"
        raise SweepError(f"grid.{key}: values must be {what}, got {float(arr[bad][0])!r}")
    if key in BOUNDED:
        bound, inclusive = BOUNDED[key]
        bad = ~(arr <= bound) if inclusive else ~(arr < bound)
        if np.any(bad):
            what = f"at most {bound:g}" if inclusive else f"below {bound:g}"
            raise SweepError(f"grid.{key}: values must be {what}, got {float(arr[bad][0])!r}")


_MAY_BE_ZERO = ("refinements",)

# The analyses whose transients or orbits have no friction term (their integrations assume the
# smooth equation): a friction key is refused there instead of being ignored.
_NO_FRICTION = ("flow_response", "step_response", "resonant_step_response", "hysteresis")


def _settings(table, name, allowed):
    if not isinstance(table, dict):
        raise SweepError(f"{name}: expected a table")
    out = {}
    for key, value in table.items():
        if key not in allowed:
            raise SweepError(f"{name}.{key}: unknown key (allowed: {', '.join(allowed)})")
        kind = allowed[key]
        if kind is int:
            # `refinements = 0` is the floor resolution alone (`SolverConfig`); every other
            # integer setting counts something that must be at least one.
            least = 0 if key in _MAY_BE_ZERO else 1
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                what = "non-negative" if least == 0 else "positive"
                raise SweepError(f"{name}.{key}: expected a {what} integer, got {value!r}")
        else:
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                0 < value < math.inf
            ):
                raise SweepError(f"{name}.{key}: expected a positive number, got {value!r}")
            value = float(value)
        out[key] = value
    return out


def _flow_analysis(analysis, form, grid):
    """The analysis of a sweep whose grid has the flow keys (`flow_speed`, `flow_radius`, read
    from `dynamics.Flow`): the steady state in the flow, `flow_response` (also when the file
    says `analysis = "steady_state"`, the default); one-line errors for anything else."""
    given = [k for k in FLOW if k in grid]
    if not given:
        if analysis == "flow_response":
            raise SweepError(f"grid.{next(iter(FLOW))}: missing (the flow_response analysis "
                             f"needs {' and '.join(FLOW)})")
        return analysis
    if analysis not in ("steady_state", "flow_response"):
        raise SweepError(f"grid.{given[0]}: the {analysis} analysis has no external flow; "
                         f"remove {' and '.join(given)}")
    if form != "dimensional":
        raise SweepError(f"grid.{given[0]}: an external flow needs form = \"dimensional\" "
                         "(its effect depends on the wing angle in radians)")
    missing = [k for k in FLOW if k not in grid]
    if missing:
        raise SweepError(f"grid.{missing[0]}: missing (an external flow needs "
                         f"{' and '.join(FLOW)} together)")
    return "flow_response"


def _span(table, analysis):
    """The `[continuation]` table (`from`, `to`: the frequency span in Hz) of a `hysteresis`
    sweep; no other analysis takes one."""
    if analysis != "hysteresis":
        if table is not None:
            raise SweepError(f"continuation: only the hysteresis analysis takes it, not "
                             f"{analysis}")
        return None
    if not isinstance(table, dict):
        raise SweepError("continuation: missing (a hysteresis sweep needs [continuation] with "
                         "from and to, the frequency span in Hz)")
    for key in table:
        if key not in ("from", "to"):
            raise SweepError(f"continuation.{key}: unknown key (allowed: from, to)")
    for key in ("from", "to"):
        if key not in table:
            raise SweepError(f"continuation.{key}: missing")
    low, high = (_number(f"continuation.{k}", table[k]) for k in ("from", "to"))
    if not 0 < low < high:
        raise SweepError(f"continuation: needs 0 < from < to, got from = {low:g}, to = {high:g}")
    return (low, high)


def parse_sweep(data, source=""):
    """Validate a sweep given as a dict (the parsed TOML); raise `SweepError` naming the key."""
    for key in data:
        if key not in TOP_KEYS:
            raise SweepError(f"{key}: unknown key (allowed: {', '.join(TOP_KEYS)})")
    for key in ("model", "form", "grid"):
        if key not in data:
            raise SweepError(f"{key}: missing")
    model, form = data["model"], data["form"]
    if model not in MODELS:
        raise SweepError(f"model: must be one of {', '.join(MODELS)}, got {model!r}")
    if form not in FORMS:
        raise SweepError(f"form: must be one of {', '.join(FORMS)}, got {form!r}")
    grid = data["grid"]
    if not isinstance(grid, dict):
        raise SweepError("grid: expected a table")
    analysis = data.get("analysis", "steady_state")
    if analysis not in ANALYSES:
        raise SweepError(f"analysis: must be one of {', '.join(ANALYSES)}, got {analysis!r}")
    analysis = _flow_analysis(analysis, form, grid)
    need = ANALYSES[analysis]
    if need["form"] and form != need["form"] and not need["model"]:
        raise SweepError(f"analysis: {analysis} needs form = {need['form']!r}")
    span = _span(data.get("continuation"), analysis)
    if need["model"] and need["form"] and (model, form) != (need["model"], need["form"]):
        raise SweepError(
            f"analysis: {analysis} needs model = {need['model']!r}, form = {need['form']!r}"
        )
    if need["model"] and model != need["model"]:
        raise SweepError(f"analysis: {analysis} needs model = {need['model']!r}")
    solved = solved_parameter(analysis, form)
    required, optional = analysis_parameters(analysis, model, form)
    names = tuple(n for n in required if n != solved)
    names += tuple(FLOW) if analysis == "flow_response" else ()
    if solved in grid:
        raise SweepError(
            f"grid.{solved}: the {analysis} analysis solves for it; remove it"
        )
    for key in grid:
        if key not in names + optional:
            raise SweepError(
                f"grid.{key}: unknown parameter for a {form} {model} system "
                f"(expected {', '.join(names + optional)})"
            )
    if analysis in ("resonance", "resonant_step_response") and "cubic_stiffness" in grid:
        raise SweepError(f"grid.cubic_stiffness: the {analysis} analysis's vmapped search "
                         "assumes a single-valued response; the resonance of a cubic spring "
                         "follows its branch (`springwing resonance`, `springwing continue`)")
    frictions = tuple(k for k in optional if k in ("friction", "reduced_friction"))
    if analysis in _NO_FRICTION and any(k in grid for k in frictions):
        key = next(k for k in frictions if k in grid)
        raise SweepError(f"grid.{key}: the {analysis} analysis has no friction term; "
                         f"remove {key}")
    for key in names:
        if key not in grid:
            raise SweepError(
                f"grid.{key}: missing (a {form} {model} sweep needs {', '.join(names)})"
            )
    axes, scalars = {}, {}
    budget = MAX_POINTS
    for key, value in grid.items():
        arr, is_dim = _axis(f"grid.{key}", value, budget)
        budget //= len(arr)
        _check_values(key, arr)
        if is_dim:
            axes[key] = arr
        else:
            scalars[key] = float(arr[0])
    solver = _settings(data.get("solver", {}), "solver", SOLVER_KEYS)
    output = _settings(data.get("output", {}), "output", OUTPUT_KEYS)
    default_chunk = DEFAULT_CHUNK if analysis == "steady_state" else 64
    spec = SweepSpec(model, form, axes, scalars, solver,
                     output.get("chunk_size", default_chunk), source, analysis, span)
    if analysis == "hysteresis" and spec.size > MAX_BRANCHES:
        raise SweepError(f"grid: {spec.size} branches is more than the hysteresis analysis's "
                         f"limit of {MAX_BRANCHES} (each is continued on its own)")
    if spec.size > MAX_POINTS:
        raise SweepError(f"grid: {spec.size} points is more than the limit of {MAX_POINTS}")
    try:
        SolverConfig(**solver)
    except ValueError as err:
        raise SweepError(str(err)) from None
    return spec


def load_sweep(path):
    """Read and validate a TOML sweep file."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise SweepError(f"{path}: no such sweep file") from None
    except OSError as err:
        raise SweepError(f"{path}: cannot read ({err.strerror})") from None
    except UnicodeDecodeError:
        raise SweepError(f"{path}: not a text (UTF-8) file") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SweepError(f"{path}: invalid TOML ({err})") from None
    return parse_sweep(data, source=text)
