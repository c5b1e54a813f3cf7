"""A serialised, ready-to-call point function for fast cold starts of `springwing point`.

JAX's persistent compilation cache skips XLA compilation on a second run, but tracing the solver
in Python still costs a second or more. `exported_point` stores the traced function itself
(`jax.export`, StableHLO) beside the compilation cache, keyed by model, form, solver settings,
the versions of the package and of JAX and a hash of the package's sources, so a later process
only deserialises it. Any problem with the stored file falls back to tracing (and rewrites it).
"""

from pathlib import Path

import jax
import jax.numpy as jnp

from ._observable import as_array, observables
from ._parameters import make_model, model_class, parameter_names
from ._point import PointResult, solve_point
from ._steady import SolverConfig


def outputs(model, form):
    """The names the exported point function returns: every observable of `PointResult` for
    this kind of model (`status` as its integer code)."""
    return tuple(observables(PointResult, model_class(model, form)))


def _flat_point(model, form, config):
    names = parameter_names(model, form)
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


def exported_point(model, form, config=SolverConfig(), cache_dir=None):
    """A function `values (dict, user units) -> dict of floats` for one system kind.

    Values must already be validated (`make_model` on the concrete values does that).
    """
    from . import __version__

    fn, n = _flat_point(model, form, config)
    call = fn
    if cache_dir is not None:
        key = "-".join(str(p) for p in (
            "point", model, form, *config.to_dict().values(), __version__, _source_hash(),
            jax.__version__))
        path = Path(cache_dir) / f"{key}.jaxexport"
        try:
            call = jax.export.deserialize(path.read_bytes()).call
        except Exception:  # noqa: BLE001 - missing, stale or corrupt: trace again
            try:
                exp = jax.export.export(fn)(jax.ShapeDtypeStruct((n,), jnp.float64))
                tmp = path.with_suffix(".tmp")
                tmp.write_bytes(exp.serialize())
                tmp.replace(path)
                call = exp.call
            except Exception:  # noqa: BLE001 - an unwritable cache must not stop the run
                call = fn
    names = parameter_names(model, form)

    def point(values):
        x = jnp.asarray([float(values[k]) for k in names], dtype=jnp.float64)
        out = [float(v) for v in call(x)]
        return dict(zip(outputs(model, form), out))

    return point

