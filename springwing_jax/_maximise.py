"""Bracketed scalar root and maximum finding that `vmap` passes through.

Maxima are found from EXACT derivatives: a coarse scan brackets the maximum, then bisection on
the sign of the derivative (forward-mode `jax.jvp` through the steady state) pins it down.
Bisection is used rather than Newton because it cannot leave the bracket and needs only the
sign of the derivative, which is exact; 48 halvings reduce a bracket to 4e-15 of its width.
"""

import jax
import jax.numpy as jnp


def bisect(fn, lo, hi, iters=48):
    """A sign change of `fn` in `[lo, hi]` by bisection (`fn(lo)` and `fn(hi)` of opposite sign).

    **Returns:** the midpoint of the final bracket. If the signs at the ends agree, the result
    is meaningless: callers check `fn(lo) * fn(hi) <= 0` and flag the point.
    """
    f_lo = fn(lo)

    def body(_, carry):
        lo, hi, f_lo = carry
        mid = 0.5 * (lo + hi)
        f_mid = fn(mid)
        left = jnp.sign(f_mid) == jnp.sign(f_lo)
        return (jnp.where(left, mid, lo), jnp.where(left, hi, mid), jnp.where(left, f_mid, f_lo))

    lo, hi, _ = jax.lax.fori_loop(0, iters, body, (lo, hi, f_lo))
    return 0.5 * (lo + hi)


def derivative(fn):
    """`fn'` by forward mode (one tangent: the cheapest exact derivative of a scalar map)."""

    def d(x):
        return jax.jvp(fn, (x,), (jnp.ones_like(x),))[1]

    return d


def bracket_extremum(grid, values, *, maximum=True):
    """Bracket `[grid[i-1], grid[i+1]]` around the best sample; flags a best sample at an end."""
    score = jnp.where(jnp.isfinite(values), values if maximum else -values, -jnp.inf)
    i = jnp.argmax(score)
    n = grid.shape[0]
    at_bound = (i == 0) | (i == n - 1)
    return grid[jnp.maximum(i - 1, 0)], grid[jnp.minimum(i + 1, n - 1)], i, at_bound


def maximise(fn, grid, *, iters=48):
    """Maximiser of a smooth scalar `fn` over the span of `grid` (1-D, increasing).

    **Returns:** `(x_max, fn(x_max), ok)`. `ok` is False when the best sample is at an end of
    the grid (the maximum may lie outside) or the derivative does not change sign in the bracket.
    """
    values = jax.vmap(fn)(grid)
    lo, hi, _, at_bound = bracket_extremum(grid, values)
    d = derivative(fn)
    sign_change = d(lo) * d(hi) <= 0
    x = bisect(d, lo, hi, iters)
    return x, fn(x), sign_change & ~at_bound
