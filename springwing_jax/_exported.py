"""Serialised, ready-to-call functions for fast cold starts of the CLI's interactive commands
(`springwing point`, `resonance`, `optimise`).

JAX's persistent compilation cache skips XLA compilation on a second run, but tracing the solver
in Python still costs a second or more (about ten for the resonance search). Each function here
stores the traced function itself (`jax.export`, StableHLO) beside the compilation cache, keyed
by its name, its static settings, the versions of the package and of JAX and a hash of the
package's sources, so a later process only deserialises it. Any problem with the stored file
falls back to tracing (and rewrites it).
"""

import functools
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ._observable import as_array, observables
from ._parameters import given_names, make_model, model_class, parameter_names
from ._point import PointResult, solve_point
from ._steady import SolverConfig


def outputs(model, form):
    """The names the exported point function returns: every observable of `PointResult` for
    this kind of model (`status` as its integer code)."""
    return tuple(observables(PointResult, model_class(model, form)))


def _flat_point(model, form, config, names=None):
    names = parameter_names(model, form) if names is None else names
    keys = outputs(model, form)

    def run(x):
        r = solve_point(make_model(model, form, dict(zip(names, x))), config)
        return jnp.stack([jnp.asarray(as_array(getattr(r, k)), dtype=x.dtype) for k in keys])

    return jax.jit(run), len(names)


def _source_hash():
    """Hash of the package's Python sources: an edited engine (an editable install, a
    development checkout) never reuses a function traced from older code."""
    import hashlib

    digest = hashlib.sha256()
    root = Path(__file__).parent
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def _cached(name, fn, n, settings, cache_dir):
    """`fn` (a jitted function of one float64 vector of length `n`), deserialised from
    `cache_dir` when a matching export is stored there, else traced, exported and stored.

    The key is `name`, the `settings` (everything static the trace depends on), the package
    and JAX versions and the source hash. Any problem with the stored file falls back to
    tracing; an unwritable cache to plain `fn`.
    """
    if cache_dir is None:
        return fn
    from . import __version__

    key = "-".join(str(p) for p in (name, *settings, __version__, _source_hash(),
                                    jax.__version__))
    path = Path(cache_dir) / f"{key}.jaxexport"
    try:
        return jax.export.deserialize(path.read_bytes()).call
    except Exception:  # noqa: BLE001 - missing, stale or corrupt: trace again
        try:
            exp = jax.export.export(fn)(jax.ShapeDtypeStruct((n,), jnp.float64))
            tmp = path.with_suffix(".tmp")
            tmp.write_bytes(exp.serialize())
            tmp.replace(path)
            return exp.call
        except Exception:  # noqa: BLE001 - an unwritable cache must not stop the run
            return fn


def _vector(values, names, *extra):
    """The exported functions' input: numpy, so that building it compiles nothing."""
    return np.asarray([float(values[k]) for k in names] + [float(e) for e in extra],
                      dtype=np.float64)


def _floats(array):
    """The exported functions' output as Python floats: one transfer, no per-element op."""
    return np.asarray(array).tolist()


def exported_point(model, form, config=SolverConfig(), cache_dir=None):
    """A function `values (dict, user units) -> dict of floats` for one system kind.

    Values must already be validated (`make_model` on the concrete values does that).
    """
    calls = {}

    def point(values):
        # A system with an optional parameter (a friction) is another function, keyed by it.
        names = given_names(model, form, values)
        if names not in calls:
            fn, n = _flat_point(model, form, config, names)
            optional = names[len(parameter_names(model, form)):]
            calls[names] = _cached("point", fn, n, (model, form, *optional,
                                                    *config.to_dict().values()), cache_dir)
        return dict(zip(outputs(model, form), _floats(calls[names](_vector(values, names)))))

    return point


def _fields(result, keys, dtype):
    return [jnp.asarray(as_array(getattr(result, k)), dtype=dtype) for k in keys]


def exported_resonance(config=SolverConfig(), cache_dir=None):
    """`values (dict, user units, a dimensional series system) -> (resonance, gains)`:
    `resonance` a dict of every `Resonance` observable (floats; flags as 0/1), `gains` the
    kinematic gains at `PAPER_FREQUENCIES` (for the paper's polynomial estimate). One exported
    function, as `exported_point`, so that `springwing resonance` never traces the search; the
    gains come from the search's own loop (`resonance_and_gains`), not a second solver."""
    from ._resonance import PAPER_FREQUENCIES, Resonance, resonance_and_gains

    keys = tuple(observables(Resonance))
    calls = {}

    def run(names, x):
        system = make_model("series", "dimensional", dict(zip(names, x)))
        res, gains = resonance_and_gains(system, config, PAPER_FREQUENCIES)
        return jnp.concatenate([jnp.stack(_fields(res, keys, x.dtype)), gains.astype(x.dtype)])

    def fn(values):
        names = given_names("series", "dimensional", values)
        if names not in calls:
            optional = names[len(parameter_names("series", "dimensional")):]
            calls[names] = _cached("resonance", jax.jit(functools.partial(run, names)),
                                   len(names), (*optional, *config.to_dict().values()),
                                   cache_dir)
        out = _floats(calls[names](_vector(values, names)))
        return dict(zip(keys, out[:len(keys)])), out[len(keys):]

    return fn


def exported_optimum(form, objective, bounds, config=SolverConfig(), cache_dir=None):
    """`values (dict, user units) -> dict` of every `StiffnessOptimum` observable (floats;
    flags as 0/1) for a series system of `form` (`"dimensional"`: its stiffness is ignored;
    `"nondimensional"`: its reduced stiffness is ignored), searched over `bounds` (Python
    floats, part of the key: one export per search interval)."""
    from ._optimise import StiffnessOptimum, optimal_stiffness

    keys = tuple(observables(StiffnessOptimum))
    bounds = (float(bounds[0]), float(bounds[1]))
    calls = {}

    def run(names, x):
        system = make_model("series", form, dict(zip(names, x)))
        res = optimal_stiffness(system, objective, config, bounds=bounds)
        return jnp.stack(_fields(res, keys, x.dtype))

    def fn(values):
        names = given_names("series", form, values)
        if names not in calls:
            optional = names[len(parameter_names("series", form)):]
            calls[names] = _cached("optimum", jax.jit(functools.partial(run, names)),
                                   len(names), (form, *optional, objective, *bounds,
                                                *config.to_dict().values()), cache_dir)
        return dict(zip(keys, _floats(calls[names](_vector(values, names)))))

    return fn


_STEP_SCALARS = ("amplitude_before", "amplitude_after", "drive_before", "drive_after",
                 "rise_periods_63", "rise_periods_90", "overshoot", "transient_energy",
                 "settled", "converged")


def exported_step(model, form, ratio, periods, config=SolverConfig(), cache_dir=None):
    """`(values (dict, user units), target) -> (dict, amplitudes)` of `step_response` for one
    system kind: `target` the drive amplitude after the step (model units: rad, N m or the
    forcing amplitude) or, with `ratio`, the new amplitude over the old one. The dict holds the
    scalar `StepResponse` fields (floats; flags as 0/1), `amplitudes` the wing amplitude of
    each of the `periods` periods. `ratio` and `periods` are static (part of the key), so
    `springwing step` never traces the transient twice."""
    from .dynamics import step_response

    calls = {}

    def run(names, x):
        system = make_model(model, form, dict(zip(names, x[:-1])))
        if ratio:
            r = step_response(system, amplitude_ratio=x[-1], periods=periods, config=config)
        else:
            r = step_response(system, x[-1], periods=periods, config=config)
        return jnp.concatenate([jnp.stack(_fields(r, _STEP_SCALARS, x.dtype)),
                                r.amplitudes.astype(x.dtype)])

    def fn(values, target):
        # A system with an optional parameter is another function, keyed by it (as `point`).
        names = given_names(model, form, values)
        if names not in calls:
            optional = names[len(parameter_names(model, form)):]
            calls[names] = _cached("step", jax.jit(functools.partial(run, names)),
                                   len(names) + 1, (model, form, *optional, ratio, periods,
                                                    *config.to_dict().values()), cache_dir)
        out = _floats(calls[names](_vector(values, names, target)))
        k = len(_STEP_SCALARS)
        return dict(zip(_STEP_SCALARS, out[:k])), out[k:]

    return fn


def exported_flow_point(model, config=SolverConfig(), cache_dir=None):
    """`(values (dict, user units, a dimensional system), flow_speed, flow_radius) -> dict` of
    every scalar `FlowSteadyState` observable (floats; flags as 0/1), as `exported_point`, so
    that `springwing point --flow-speed` never traces the full-period shooting."""
    from .dynamics import Flow, FlowSteadyState, flow_steady_state

    names = parameter_names(model, "dimensional")
    keys = tuple(k for k, o in observables(FlowSteadyState, model_class(model, "dimensional"))
                 .items() if k != "state")

    def run(x):
        system = make_model(model, "dimensional", dict(zip(names, x[:-2])))
        r = flow_steady_state(system, Flow(x[-2], x[-1]), config=config)
        return jnp.stack(_fields(r, keys, x.dtype))

    call = _cached("flow-point", jax.jit(run), len(names) + 2,
                   (model, *config.to_dict().values()), cache_dir)

    def fn(values, flow_speed, flow_radius):
        return dict(zip(keys, _floats(call(_vector(values, names, flow_speed, flow_radius)))))

    return fn
