"""Initial loop carries traced like the values the loop body depends on.

`jax.lax.scan`, `while_loop` and `fori_loop` trace their body again whenever the body turns a
carry that entered the loop unbatched (under `jax.vmap`) or with a zero tangent (under
`jax.jvp`) into a batched or differentiated one: the carry's pattern is iterated to a fixed
point, one trace of the body per change. A constant start next to a batched state (the zero
velocity at a reversal, the Fourier states, an iteration counter) therefore costs a second trace
of the whole Runge-Kutta body, and more under nested transformations. Starting such carries
"like" the state they will depend on makes the first trace the last; the values are unchanged
(`carried_like`).
Tracing `minimum_gradient_stiffness` under `vmap` took 53 s of CPU before and 25 s after
(`python -m benchmarks.studies.trace_cost`; benchmarks/README.md).
"""

import jax
import jax.numpy as jnp


def anchor(*trees):
    """A scalar that depends on every inexact array leaf of `trees`: batched wherever one of
    them is, with a tangent wherever one of them has one. Its value is meaningless (use it only
    through `carried_like`)."""
    leaves = [x for x in jax.tree.leaves(trees)
              if isinstance(x, jax.Array) and jnp.issubdtype(x.dtype, jnp.inexact)]
    return sum((jnp.sum(jnp.real(x)) for x in leaves), jnp.zeros(()))


def carried_like(value, ref):
    """`value` unchanged, but traced like the scalar `ref` (from `anchor`): batched where `ref`
    is and, for an inexact `value`, with a tangent (identically zero) where `ref` has one.

    A float `value` gains `+0.0` (zero times the magnitude of `ref`, with a non-finite `ref`
    replaced by 0 first, so that it cannot leak in): every value comes back bitwise as it went
    in, except `-0.0`, which becomes `+0.0` (IEEE `-0 + +0`), and subnormals, which XLA:CPU
    flushes to zero in any arithmetic. The engine's constant starts are `+0.0` and ones.
    """
    value = jnp.asarray(value)
    if jnp.issubdtype(value.dtype, jnp.floating):
        finite = jnp.where(jnp.isfinite(ref), ref, 0.0)
        return value + (0.0 * jnp.abs(finite)).astype(value.dtype)
    return jnp.where(ref == ref, value, value)
