"""Fixed-step explicit Runge-Kutta integration as a `jax.lax.scan`.

Why not `diffrax.diffeqsolve` on the hot path: the shooting Newton differentiates the one-period
flow in forward mode (its Jacobian) and the gradients of observables need reverse mode through
the same flow. `diffeqsolve`'s checkpointed while-loop supports only reverse mode, its
`ForwardMode` only forward mode, while a fixed-length `scan` supports both and, for a system of
seven scalars, runs several times faster (see `benchmarks/README.md`). Diffrax stays the tool for
the adaptive reference integrations (`springwing_jax.reference`).

The step count is a fixed Python integer, so a jitted solve never recompiles for new parameter
values. Steps are aligned with the wing's velocity reversals by the shooting section (see
`_steady.py`), which keeps the non-smooth drag `|v| v` from costing the method its order.
"""

import jax
import jax.numpy as jnp

# Butcher tableaux (a, b, c) as nested tuples of Python floats: static, hashable.
RK4 = (
    ((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0)),
    (1 / 6, 1 / 3, 1 / 3, 1 / 6),
    (0.0, 0.5, 0.5, 1.0),
)

def tableau_from_diffrax(solver_cls):
    """The explicit Butcher tableau of a diffrax Runge-Kutta solver class, in our format.

    Trailing stages that only serve diffrax's error estimate or FSAL (zero weight in the
    solution) are dropped, since the fixed-step solution never needs them.
    """
    tab = solver_cls.tableau
    b = [float(x) for x in tab.b_sol]
    c = [0.0] + [float(x) for x in tab.c]
    a = [()] + [tuple(float(x) for x in row) for row in tab.a_lower]
    while b and b[-1] == 0.0:
        b.pop()
    n = len(b)
    return tuple(a[:n]), tuple(b), tuple(c[:n])


def rk_step(f, t, y, h, tableau):
    """One explicit Runge-Kutta step of size `h` of `y' = f(t, y)`."""
    a, b, c = tableau
    ks = []
    for i, ai in enumerate(a):
        yi = y
        for aij, kj in zip(ai, ks):
            if aij != 0.0:
                yi = yi + (h * aij) * kj
        ks.append(f(t + c[i] * h, yi))
    out = y
    for bi, ki in zip(b, ks):
        if bi != 0.0:
            out = out + (h * bi) * ki
    return out


def integrate(f, t0, y0, t1, steps, tableau=RK4, save_nodes=False):
    """Integrate `y' = f(t, y)` from `t0` to `t1` in `steps` equal steps.

    **Returns:** the final state, and if `save_nodes` the states at all `steps + 1` nodes.
    """
    h = (t1 - t0) / steps

    def body(y, i):
        t = t0 + i * h
        y_next = rk_step(f, t, y, h, tableau)
        return y_next, (y_next if save_nodes else None)

    y1, ys = jax.lax.scan(body, y0, jnp.arange(steps))
    if save_nodes:
        return y1, jnp.concatenate([y0[None], ys], axis=0)
    return y1
