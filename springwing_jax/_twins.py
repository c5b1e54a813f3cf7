"""The `<name>_jit` twins of the public functions: `equinox.filter_jit`, with the numbers held
in model-like arguments traced.

`equinox.filter_jit` traces arrays and treats every other leaf as static, part of the compiled
program. A model built from Python numbers (`SeriesSpringWing(inertia=1e-3, ...)`, the natural
way to write one point) would therefore compile a new program for each new value: seconds per
call in a loop over stiffnesses, instead of microseconds. A twin turns the Python numbers
(`float` or `int`, not `bool`) among the leaves of every `equinox.Module` argument (a model, a
`Flow`, a drive schedule) into float64 arrays before the call, so it compiles once per model
class, shape and setting. Those modules validated their values when they were built. The
settings (`SolverConfig`, `TransientConfig`: static fields) and bare Python numbers among the
arguments (`amplitude_ratio=1.5`, `t0`) stay static: they are checked, with a clear error, when
the function is traced, and a new value compiles again (pass a `jnp` array to avoid that).
"""

import functools

import equinox as eqx
import jax
import jax.numpy as jnp


def _traced_number(x):
    if isinstance(x, (int, float)) and not isinstance(x, bool):
        return jnp.asarray(x, dtype=jnp.float64)
    return x


def _traced_numbers(arg):
    return jax.tree.map(_traced_number, arg) if isinstance(arg, eqx.Module) else arg


def jit_twin(fn):
    """`equinox.filter_jit(fn)`, called with the Python numbers of its `equinox.Module`
    arguments as float64 arrays (module docstring). Keeps `fn`'s name and docstring
    (`functools.wraps`; `twin.__wrapped__` is `fn`)."""
    compiled = eqx.filter_jit(fn)

    @functools.wraps(fn)
    def twin(*args, **kwargs):
        return compiled(*map(_traced_numbers, args),
                        **{k: _traced_numbers(v) for k, v in kwargs.items()})

    return twin
