"""Bracketed maxima and level crossings of a scalar function, from exact derivatives.

A coarse scan brackets the maximum, bisection on the sign of the exact derivative pins it down
(48 halvings: 4e-15 of the bracket), and optionally two more bisections find where the function
falls to half its maximum on either side (the resonance width). Bisection cannot leave its
bracket and needs only signs, which are exact. Values at further points (`also_at`: the
resonance command's fixed frequency grid) come from the same loop after the search.

Every evaluation goes through ONE loop body that computes the value, its forward-mode
derivative and auxiliary outputs together, so the steady-state solver is compiled once per
search instead of once per call site (the difference is a factor of 5 in compile time).
"""

import equinox as eqx
import jax
import jax.extend
import jax.numpy as jnp

from ._tracing import anchor, carried_like


class Search(eqx.Module):
    """Result of `search`: the maximiser `x`, `value` and `aux` there; `lower` and `upper`
    half-maximum crossings (NaN unless requested and bracketed); flags `ok` (maximum bracketed
    inside the grid, derivative sign change), `has_lower`, `has_upper`; `also` the values at
    `also_at` (empty without it)."""

    x: jnp.ndarray
    value: jnp.ndarray
    aux: object
    lower: jnp.ndarray
    upper: jnp.ndarray
    ok: jnp.ndarray
    has_lower: jnp.ndarray
    has_upper: jnp.ndarray
    also: jnp.ndarray


class _SearchState(eqx.Module):
    """The carry of `search`'s single loop: the scan's samples (`vals`, `ders`), the current
    bracket `[a, b]` with the criterion's value `ca` at `a`, the half-maximum level, the
    maximiser found (`peak_*`, `i_peak` its scan index), the crossings and the flags."""

    vals: jnp.ndarray
    ders: jnp.ndarray
    a: jnp.ndarray
    b: jnp.ndarray
    ca: jnp.ndarray
    half: jnp.ndarray
    peak_x: jnp.ndarray
    peak_v: jnp.ndarray
    peak_aux: object
    lower: jnp.ndarray
    upper: jnp.ndarray
    ok: jnp.ndarray
    has_lower: jnp.ndarray
    has_upper: jnp.ndarray
    i_peak: jnp.ndarray
    also: jnp.ndarray


def search(fn, grid, *, half_width=False, iters=48, also_at=None):
    """Maximise `fn` over the span of the increasing 1-D `grid`.

    **Arguments:**

    - `fn`: `x -> (value, aux)`, smooth in `x`; `aux` any pytree (returned at the maximum).
    - `grid`: the bracketing scan.
    - `half_width`: also locate where `value` falls to half its maximum below and above.
    - `iters`: bisection steps per stage.
    - `also_at`: optional 1-D points where `value` is wanted too (`Search.also`), evaluated
      after the search by the same loop body: one trace and one compilation of `fn` serve
      both, where a separate evaluation would compile `fn` again.

    **Returns:** a `Search`.
    """
    n = grid.shape[0]
    stages = 3 if half_width else 1
    searched = n + stages * iters  # iterations of the search proper; then `also_at`
    also_at = jnp.zeros((0,), grid.dtype) if also_at is None else jnp.asarray(also_at,
                                                                             grid.dtype)
    total = searched + also_at.shape[0]
    idx = jnp.arange(n)
    also_idx = searched + jnp.arange(also_at.shape[0])

    def traced(x):
        (v, aux), (dv, _) = jax.jvp(fn, (x,), (jnp.ones_like(x),))
        return v, dv, aux

    # Traced once: the shapes of `aux` and the loop body share that trace (the solver inside
    # `fn` is the bulk of the program, and tracing it takes seconds).
    closed, shapes = jax.make_jaxpr(traced, return_shape=True)(grid[0])
    structure = jax.tree.structure(shapes)

    def value_and_derivative(x):
        return jax.tree.unflatten(structure, jax.extend.core.jaxpr_as_fun(closed)(x))

    v0, d0, aux0 = shapes
    # The loop's state starts traced like what the body closes over (the system: batched under
    # `vmap`), so that the body, the whole solver, is traced once (`_tracing.py`).
    ref = anchor(closed.consts, grid)
    zero = carried_like(jnp.zeros((), grid.dtype), ref)
    false = carried_like(False, ref)
    init = _SearchState(
        vals=carried_like(jnp.full(n, -jnp.inf, grid.dtype), ref),
        ders=carried_like(jnp.zeros(n, grid.dtype), ref),
        a=zero, b=zero, ca=zero, half=zero, peak_x=zero, peak_v=zero,
        peak_aux=jax.tree.map(lambda s: carried_like(jnp.zeros(s.shape, s.dtype), ref), aux0),
        lower=zero, upper=zero, ok=false, has_lower=false, has_upper=false,
        i_peak=carried_like(0, ref),
        also=carried_like(jnp.full(also_at.shape, jnp.nan, grid.dtype), ref),
    )

    def body(i, c):
        scanning = i < n
        x = jnp.where(scanning, grid[jnp.minimum(i, n - 1)], 0.5 * (c.a + c.b))
        if also_at.shape[0]:
            x = jnp.where(i < searched, x, also_at[jnp.clip(i - searched, 0,
                                                            also_at.shape[0] - 1)])
        v, dv, aux = value_and_derivative(x)
        vals = jnp.where(scanning & (idx == i), jnp.where(jnp.isfinite(v), v, -jnp.inf), c.vals)
        ders = jnp.where(scanning & (idx == i), dv, c.ders)
        # Bisection update: the criterion is the derivative (stage 1) or value - half (2, 3).
        crit = jnp.where(i < n + iters, dv, v - c.half)
        left = jnp.sign(crit) == jnp.sign(c.ca)
        a = jnp.where(~scanning & left, x, c.a)
        ca = jnp.where(~scanning & left, crit, c.ca)
        b = jnp.where(~scanning & ~left, x, c.b)

        # End of the scan: bracket the best sample.
        end_scan = i == n - 1
        k = jnp.argmax(vals)
        lo, hi = jnp.maximum(k - 1, 0), jnp.minimum(k + 1, n - 1)
        # A sample the model could not solve (-inf: e.g. a wing that sticks in its bearing at
        # the scan's low end) may lie outside the peak's bracket, never inside it.
        interior = (k > 0) & (k < n - 1) & jnp.isfinite(vals[lo]) & jnp.isfinite(vals[hi])
        ok = jnp.where(end_scan, interior & (ders[lo] * ders[hi] <= 0), c.ok)
        i_peak = jnp.where(end_scan, k, c.i_peak)
        a = jnp.where(end_scan, grid[lo], a)
        b = jnp.where(end_scan, grid[hi], b)
        ca = jnp.where(end_scan, ders[lo], ca)

        # End of the peak bisection: the last point evaluated is the maximiser (to 2^-iters).
        end_peak = i == n + iters - 1
        peak_x = jnp.where(end_peak, x, c.peak_x)
        peak_v = jnp.where(end_peak, v, c.peak_v)
        peak_aux = jax.tree.map(lambda new, old: jnp.where(end_peak, new, old), aux, c.peak_aux)
        # The half-maximum crossings are bracketed only across solved samples: between the
        # peak and the nearest unsolved sample on each side.
        bad = ~jnp.isfinite(vals)
        last_bad = jnp.max(jnp.where(bad & (idx < i_peak), idx, -1))
        below = (vals < v / 2) & (idx < i_peak) & (idx > last_bad)
        half = jnp.where(end_peak, v / 2, c.half)
        has_lower = jnp.where(end_peak, jnp.any(below), c.has_lower)
        a = jnp.where(end_peak, grid[jnp.max(jnp.where(below, idx, 0))], a)
        b = jnp.where(end_peak, x, b)
        ca = jnp.where(end_peak, -1.0, ca)

        # End of the lower crossing: then bracket the upper one.
        end_lower = i == n + 2 * iters - 1
        first_bad = jnp.min(jnp.where(~jnp.isfinite(vals) & (idx > i_peak), idx, n))
        above = (vals < half) & (idx > i_peak) & (idx < first_bad)
        lower = jnp.where(end_lower, x, c.lower)
        has_upper = jnp.where(end_lower, jnp.any(above), c.has_upper)
        a = jnp.where(end_lower, peak_x, a)
        b = jnp.where(end_lower, grid[jnp.min(jnp.where(above, idx, n - 1))], b)
        ca = jnp.where(end_lower, 1.0, ca)
        upper = jnp.where(i == searched - 1, x, c.upper)
        also = jnp.where(also_idx == i, v, c.also)
        return _SearchState(vals=vals, ders=ders, a=a, b=b, ca=ca, half=half, peak_x=peak_x,
                            peak_v=peak_v, peak_aux=peak_aux, lower=lower, upper=upper, ok=ok,
                            has_lower=has_lower, has_upper=has_upper, i_peak=i_peak,
                            also=also)

    c = jax.lax.fori_loop(0, total, body, init)
    nan = jnp.full((), jnp.nan, grid.dtype)
    return Search(
        x=c.peak_x,
        value=c.peak_v,
        aux=c.peak_aux,
        lower=jnp.where(half_width & c.has_lower, c.lower, nan),
        upper=jnp.where(half_width & c.has_upper, c.upper, nan),
        ok=c.ok,
        has_lower=c.has_lower & half_width,
        has_upper=c.has_upper & half_width,
        also=c.also,
    )
