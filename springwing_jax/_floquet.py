"""Stability of the periodic orbit: Floquet multipliers from the half-period map.

The canonical equation is odd in the state and its forcing odd-harmonic, so with
`Phi(y)` the flow from drive phase `tau0` to `tau0 + pi`, the flow over the second half period is
`y -> -Phi(-y)` and the full-period map is `P = H o H` with the half map `H(y) = -Phi(y)`, whose
fixed point is the orbit's state `y*` at `tau0`. Hence the monodromy matrix is

    M = DP(y*) = DH(y*)^2 = (-J)^2 = J^2,   J = dPhi/dy at y*,

and the Floquet multipliers are the squares of the eigenvalues of `J` (computed here by forward
mode through the same fixed-step Dormand-Prince 8 half period the shooting solve integrates).
A perturbation of the orbit shrinks by `|rho|` per period, `rho` the multiplier of largest
modulus; `settling_periods = ln 100 / (-ln |rho|)` periods shrink it a hundredfold. Liouville's
formula gives `det M = exp(-integral (gamma K + 2 c |p'|) dtau)` over a period, a check used in
the tests.

A Coulomb friction makes the vector field jump at `p' = 0`, where the orbit starts and ends:
its torque `mu sign(p')` has a zero derivative on either side (the variational equation is
unchanged), and the crossing of the switching surface contributes the saltation matrix
`S = diag(1, a+ / a-)` (`a-`, `a+` the accelerations just before and after the reversal;
Aizerman and Gantmakher 1958, Leine and Nijmeijer 2004). With the half-wave symmetry the
monodromy matrix is `(J S)^2`, so `J` here is the product `J S`, and Liouville's formula gains
`(a+ / a-)^2` (docs/model.md §4.6).
"""

import jax
import jax.numpy as jnp
import numpy as np

from ._flow import tableau
from ._integrate import integrate


def with_variations(osc, rates):
    """`rates` of a state tuple that starts with `(p, p')`, extended by the variational equation
    of `(p, p')`: four more states, appended last, the columns `(dp, dp')` per unit `dp0` and
    per unit `dp0'` (start them at `VARIATIONS_START`).

    For both models the acceleration's partials are `-K` (angle; `-(K + 3 K3 d^2)` with a cubic
    spring, `d` its deflection) and `-(gamma K + 2 c |p'|)` (velocity). Integrating this with
    the orbit costs four states, where forward mode through the flow (`jax.jacfwd`) costs as
    much as the whole solve again under `vmap`; `solve_point` integrates it in the same pass
    as the observables (`_observables.period_observables`).
    """

    def augmented(sc, y):
        base, (a, b, c, d) = y[:-4], y[-4:]
        v = base[1]
        damping = osc.loss * osc.stiffness + 2 * osc.drag * jnp.abs(v)
        # With a cubic spring the angle's partial is `-(K + 3 K3 d^2)` (`spring_slope`).
        stiffness = osc.stiffness if osc.cubic is None else osc.spring_slope(sc, base[0])
        return tuple(rates(sc, base)) + (b, -stiffness * a - damping * b, d,
                                         -stiffness * c - damping * d)

    return augmented


def variations_start(like):
    """The start of the four variational states of `with_variations`: the identity."""
    zero, one = jnp.zeros_like(like), jnp.ones_like(like)
    return (one, zero, zero, one)


def jacobian_of(y_end):
    """The 2 x 2 `d(p, p')(end) / d(p, p')(start)` from a `with_variations` state."""
    a, b, c, d = y_end[-4:]
    return jnp.stack([jnp.stack([a, c]), jnp.stack([b, d])])


def half_period_jacobian(osc, tau0, p0, steps):
    """`J = d(p, p')(tau0 + pi) / d(p, p')(tau0)` along the orbit from the reversal `(p0, 0)`.

    Integrates the variational equation with the orbit (`with_variations`: 6 states, the same
    fixed-step Dormand-Prince 8 steps as the shooting); with a friction term, times the
    saltation at the start reversal.
    """

    o = osc.from_reversal(p0)

    def orbit(sc, y):
        return y[1], o.acceleration(sc, y[0], y[1])

    y0 = (p0, jnp.zeros_like(p0)) + variations_start(p0)
    y1 = integrate(with_variations(o, orbit), tau0, y0, float(np.pi), steps, tableau())
    jac = jacobian_of(y1)
    if o.friction is not None:
        jac = jac * jnp.stack([jnp.ones_like(p0), o.reversal_saltation(
            (jnp.sin(tau0), jnp.cos(tau0)), p0)])[None, :]
    return jac


def multipliers_from_half_jacobian(jac):
    """The two Floquet multipliers `eig(J)^2` (complex) of a real 2 x 2 half-period `J`."""
    tr = jac[0, 0] + jac[1, 1]
    det = jac[0, 0] * jac[1, 1] - jac[0, 1] * jac[1, 0]
    disc = jax.lax.complex(tr**2 - 4 * det, jnp.zeros_like(tr))
    root = jnp.sqrt(disc)
    trc = jax.lax.complex(tr, jnp.zeros_like(tr))
    lam1, lam2 = 0.5 * (trc + root), 0.5 * (trc - root)
    return lam1**2, lam2**2


def floquet_modulus(jac):
    """Largest Floquet modulus `|rho| = max |eig(J)|^2` from the half-period Jacobian, in real
    arithmetic (differentiable): `det J` for a complex pair, `((|tr| + sqrt(disc)) / 2)^2`
    for real eigenvalues, `disc = tr^2 - 4 det`."""
    tr = jac[..., 0, 0] + jac[..., 1, 1]
    det = jac[..., 0, 0] * jac[..., 1, 1] - jac[..., 0, 1] * jac[..., 1, 0]
    disc = tr**2 - 4 * det
    real = disc >= 0
    largest = 0.5 * (jnp.abs(tr) + jnp.sqrt(jnp.where(real, disc, 0.0)))
    return jnp.where(real, largest**2, jnp.abs(det))


def settling_periods(modulus):
    """Periods for a perturbation to shrink 100-fold, `ln 100 / (-ln |rho|)`; `inf` for
    `|rho| >= 1` (not a stable orbit)."""
    safe = jnp.where(modulus < 1, modulus, 0.5)
    return jnp.where(modulus < 1, np.log(100.0) / -jnp.log(safe), jnp.inf)


def floquet_multipliers(model, config=None):
    """Both Floquet multipliers (complex) of a model's periodic orbit, `eig(J)^2`.

    `solve_point` reports the largest modulus (`floquet_modulus`); this gives the pair, e.g.
    to check Liouville's `rho_1 rho_2 = exp(-integral (gamma K + 2 c |p'|) dtau)`.
    """
    from ._steady import SolverConfig, steady_state

    config = SolverConfig() if config is None else config
    ss = steady_state(model, config)
    jac = half_period_jacobian(ss.oscillator, ss.phase_start, ss.angle_start, config.steps)
    return multipliers_from_half_jacobian(jac)
