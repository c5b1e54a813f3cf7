"""The onset of self-excitation: where the rest state of the asynchronous drive loses its
stability (a Hopf bifurcation; docs/model.md §5.13, eq. (M38)).

At rest the quadratic drag vanishes to first order, so the linearisation of eq. (M36) without
the synchronous drive is

    (I s^2 + (gamma k / w) s + k)(s + r3)(s + r4) + g' r3 r4 s = 0,    g' = (1 - K_r) g,

its characteristic polynomial. The structural term's `gamma k / w` is taken at the frequency
`w` of the mode itself, so at a crossing `s = i w` it is `gamma k` whatever `w`: the two real
equations of `P(i w) = 0` are

    k - I w^2 + g' Re(i w H(i w)) = 0     (the frequency),
    gamma k + g' Im(i w H(i w)) = 0       (zero net damping),

`H(s) = r3 r4 / ((s + r3)(s + r4))`, solved together: for a time to peak `t0` the first gives
`w(t0)` (`_autonomous.rest_damping`, bisection) and the second's left side, the net damping
`d(t0)` at that `w`, changes sign at the onset. `onset_time_to_peak` finds the smallest `t0`
where `d` turns negative: a scan in `log t0` brackets it and bisection pins it down. With
`gamma = 0` it has the closed form
`1 / t0 = (b + sqrt(b^2 + 4 a k)) / (2 a)`, `a = I rho L^2`, `b = g' rho L / (1 + rho)`,
`L = ln(1 / rho) / (1 - rho)`, at `w^2 = r3 r4` (`onset_closed_form`, a check).
"""

import jax
import jax.numpy as jnp
import numpy as np

from ._autonomous import rest_damping
from ._canonical import CanonicalOscillator, Feedback

# The scan brackets the onset over t0 / T_n in [1e-5, 1e3] (a gain g / (I w_n) up to ~1e4
# puts the onset near 1e-5 T_n).
_SCAN = np.geomspace(1e-5, 1e3, 129)
_BISECTIONS = 60


def _damping(model, t0):
    """The net linear damping `d` (canonical, on the natural frequency's clock) of the rest
    state at time to peak `t0` (s), and the mode's frequency `w / w_n`."""
    sa = model.stretch_activation
    rho = jnp.asarray(sa.rate_ratio, float)
    span = jnp.log(1 / rho) / (1 - rho)
    wn = model.natural_omega
    r3 = span / (t0 * wn)
    k_hat = model.stiffness / (model.inertia * wn**2)
    gain = (1 - model.blend) * sa.gain / (model.inertia * wn)
    osc = CanonicalOscillator(k_hat, jnp.asarray(model.loss, float) + 0 * r3,
                              model.drag / model.inertia + 0 * r3, 0 * r3, series=False,
                              feedback=Feedback(gain + 0 * r3, r3, rho * r3))
    nu, d = rest_damping(osc)
    return d, nu


def onset(model):
    """`(t0, f)`: the onset time to peak (s) of self-excitation for `model`'s gain
    `(1 - K_r) g`, rate ratio and mechanics, and the frequency (Hz) at which it sets in; NaN
    where the rest state is stable at every time to peak in the scan (no onset; a loss
    `gamma > 0` also ends the unstable window at a larger `t0`, not reported)."""
    wn = model.natural_omega
    tn = 2 * jnp.pi / wn
    grid = jnp.asarray(_SCAN)
    d, _ = _damping(model, grid * tn)
    unstable = d < 0
    first = jnp.argmax(unstable)
    found = jnp.any(unstable) & (first > 0)
    lo = jnp.log(grid[jnp.maximum(first - 1, 0)] * tn)
    hi = jnp.log(grid[first] * tn)
    def halve(_, bracket):
        lo, hi = bracket
        mid = 0.5 * (lo + hi)
        below = _damping(model, jnp.exp(mid))[0] >= 0
        return jnp.where(below, mid, lo), jnp.where(below, hi, mid)

    lo, hi = jax.lax.fori_loop(0, _BISECTIONS, halve,
                               jax.lax.stop_gradient((lo, hi)))
    log_t0 = 0.5 * (lo + hi)
    # one implicit-function step: the onset's derivative by the parameters
    value, slope = jax.jvp(lambda x: _damping(model, jnp.exp(x))[0], (log_t0,),
                           (jnp.ones_like(log_t0),))
    slope = jax.lax.stop_gradient(slope)
    log_t0 = log_t0 - jnp.where(slope != 0, value / jnp.where(slope != 0, slope, 1.0), 0.0)
    t0 = jnp.exp(log_t0)
    _, nu = _damping(model, t0)
    nan = jnp.full_like(t0, jnp.nan)
    return jnp.where(found, t0, nan), jnp.where(found, nu * wn / (2 * jnp.pi), nan)


def onset_time_to_peak(model):
    """The time to peak (s) at which the rest state of `model`'s asynchronous drive (gain
    `(1 - K_r) g`) loses its stability: the Hopf point of the characteristic polynomial
    (docs/model.md eq. (M38)); NaN where there is none. `model` is a `ParallelSpringWing` with a
    `stretch_activation` (its own `time_to_peak` is not used)."""
    return onset(model)[0]


def onset_closed_form(model):
    """The onset time to peak (s) without structural loss (`gamma = 0`), in closed form (the
    module docstring): a check of the root solve."""
    sa = model.stretch_activation
    rho = jnp.asarray(sa.rate_ratio, float)
    span = jnp.log(1 / rho) / (1 - rho)
    g = (1 - model.blend) * sa.gain
    a = model.inertia * rho * span**2
    b = g * rho * span / (1 + rho)
    return 2 * a / (b + jnp.sqrt(b**2 + 4 * a * model.stiffness))
