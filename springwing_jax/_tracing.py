"""Initial loop carries traced like the values the loop body depends on.

`jax.lax.scan`, `while_loop` and `fori_loop` trace their body again whenever the body turns a
carry that entered the loop unbatched (under `jax.vmap`) or with a zero tangent (under
`jax.jvp`) into a batched or differentiated one: the carry's pattern is iterated to a fixed
point, one trace of the body per change. A constant start next to a batched state (the zero
velocity at a reversal, the Fourier states, an iteration counter) therefore costs a second trace
of the whole Runge-Kutta body, and more under nested transformations. Starting such carries
"like" the state they will depend on makes the first trace the last; the values are unchanged.
For the Hessian-vector product of the efficiency this cut tracing from 15.6 to 10.6 s.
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

    The value is bitwise unchanged: it gains `-0.0` (`x + -0.0 == x` for every `x`, signed
    zeros included), and a non-finite `ref` is replaced by 0 first, so it cannot leak in.
    """
    value = jnp.asarray(value)
    if jnp.issubdtype(value.dtype, jnp.floating):
        finite = jnp.where(jnp.isfinite(ref), ref, 0.0)
        return value + (-0.0 * jnp.abs(finite)).astype(value.dtype)
    return jnp.where(ref == ref, value, value)
