"""The half-period flow of the canonical equation: the map the shooting solve and the
observables integrate (docs/model.md §5).

From a velocity reversal `(p0, 0)` at drive phase `tau0`, integrate to `tau0 + pi` with a
fixed-step Dormand-Prince 8 method (`_integrate.py`), optionally with the work and Fourier
states and the solution saved at every node.
"""

import functools

import jax.numpy as jnp
import numpy as np

from ._canonical import FILTER_SIZE, FOURIER_COS, FOURIER_SIN
from ._integrate import integrate, tableau_from_diffrax


@functools.cache
def tableau():
    """Dormand-Prince 8(5,3), the tableau of `diffrax.Dopri8`, run at fixed steps: its 8th order
    makes 16 steps per half period enough for 1e-8 accuracy (tests/test_convergence.py).

    Imported lazily: a process that only calls an exported, pre-traced solver (the CLI's cold
    start) never needs diffrax.
    """
    import diffrax as dfx

    return tableau_from_diffrax(dfx.Dopri8)


def half_period(osc, tau0, p0, steps, *, observables=False, save_nodes=False,
                filter_start=None):
    """Integrate `osc` over `[tau0, tau0 + pi]` from `(p0, 0)`.

    **Arguments:**

    - `osc`: a `CanonicalOscillator`.
    - `tau0`, `p0`: drive phase and wing angle of the starting velocity reversal.
    - `steps`: Runge-Kutta steps over the half period.
    - `observables`: also integrate the work states (`osc.state_size` states instead of
      `SHOOTING_SIZE`).
    - `save_nodes`: also return the state at every node.
    - `filter_start`: with a stretch-activation feedback, the filter states `(q0, r0)` at the
      start (carried last in the state tuple; `_canonical.Feedback`).

    A friction term is integrated with the direction of travel from `(p0, 0)`
    (`CanonicalOscillator.from_reversal`).

    **Returns:** the final state (a tuple of scalars, layout of `_canonical.py`), and the nodes
    if `save_nodes`.
    """
    osc = osc.from_reversal(p0)
    size = osc.state_size if observables else osc.shooting_size
    zero = jnp.zeros_like(p0)
    y0 = (p0,) + (zero,) * (size - 1)
    if osc.feedback is not None:
        y0 = y0[:-FILTER_SIZE] + tuple(filter_start)
    return integrate(osc.rates, tau0, y0, float(np.pi), steps, tableau(), save_nodes=save_nodes)


def first_harmonic(y_end):
    """`(alpha, beta)` of `p ~ alpha sin tau + beta cos tau` from the half-period Fourier states."""
    return 2 / jnp.pi * y_end[FOURIER_SIN], 2 / jnp.pi * y_end[FOURIER_COS]
