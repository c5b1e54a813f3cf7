"""Fixed-step explicit Runge-Kutta integration as a `jax.lax.scan`.

Why not `diffrax.diffeqsolve` on the hot path: the shooting solve differentiates the one-period
flow in forward mode (its Jacobian) and the gradients of observables need reverse mode through
the same flow. `diffeqsolve`'s checkpointed while-loop supports only reverse mode, its
`ForwardMode` only forward mode, while a fixed-length `scan` supports both; for a system this
small it also avoids `diffeqsolve`'s per-step overhead (the two are compared on the shooting
problem by `benchmarks/w5_hot_path.py`; results in benchmarks/README.md). Diffrax's adaptive
solvers remain the tool for the naive baseline in `benchmarks/`, and its Dopri8 tableau is the
method used here.

The step count is a fixed Python integer, so a jitted solve never recompiles for new parameter
values. Steps are aligned with the wing's velocity reversals by the shooting section (see
`_steady.py`), which keeps the non-smooth drag `|v| v` from costing the method its order.

XLA:CPU computes every carried state of the scan in its own loop fusion, and each fusion repeats
the stage chain it depends on (about 3x the flops as written for four states). Carrying the
states as complex pairs, unrolling two steps, an optimisation barrier per step and XLA's
multi-output fusion were measured against this form and none was faster (`benchmarks/README.md`,
W2R): the repeated arithmetic is vectorised and costs little time; the forward-mode tangents
were the expensive case (`_steady._start_jacobian`).
"""

import jax
import jax.numpy as jnp
import numpy as np


def tableau_from_diffrax(solver_cls):
    """The explicit Butcher tableau of a diffrax Runge-Kutta solver class as `(a, b, c)`:
    nested tuples of Python floats (static, hashable).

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


def rk_step(rates, phase, stage_rotations, y, h, tableau):
    """One explicit Runge-Kutta step of `y' = rates(sc, y)` for a state tuple `y`.

    `phase = (sin t, cos t)` at the step start; `stage_rotations[i] = (sin, cos)` of the stage
    offsets `c_i h`, so each stage's phase is a rotation, not a new sine evaluation.
    """
    a, b, _ = tableau
    s0, c0 = phase
    ks = []
    for i, ai in enumerate(a):
        yi = y
        for aij, kj in zip(ai, ks):
            if aij != 0.0:
                yi = tuple(u + (h * aij) * k for u, k in zip(yi, kj))
        sd, cd = stage_rotations[i]
        ks.append(rates((s0 * cd + c0 * sd, c0 * cd - s0 * sd), yi))
    out = y
    for bi, ki in zip(b, ks):
        if bi != 0.0:
            out = tuple(u + (h * bi) * k for u, k in zip(out, ki))
    return out


def integrate(rates, t0, y0, t1_minus_t0, steps, tableau, save_nodes=False):
    """Integrate `y' = rates((sin t, cos t), y)` over `[t0, t0 + length]` in `steps` equal steps.

    `length` (`t1_minus_t0`) must be a Python float, so that every step's phase offset is a
    constant. The state is a tuple of arrays.

    **Returns:** the final state, and if `save_nodes` the states at all `steps + 1` nodes
    (a tuple of arrays of shape `(steps + 1,)`).
    """
    h = t1_minus_t0 / steps
    c = np.asarray(tableau[2])
    stage_rot = tuple((float(np.sin(ci * h)), float(np.cos(ci * h))) for ci in c)
    offsets = h * np.arange(steps)
    s0, c0 = jnp.sin(t0), jnp.cos(t0)
    xs = (jnp.asarray(np.sin(offsets)), jnp.asarray(np.cos(offsets)))

    def body(y, x):
        sd, cd = x
        phase = (s0 * cd + c0 * sd, c0 * cd - s0 * sd)
        y_next = rk_step(rates, phase, stage_rot, y, h, tableau)
        return y_next, (y_next if save_nodes else None)

    # Reverse mode recomputes each step from its start state instead of storing every stage:
    # on a CPU the stored stages' memory traffic costs more than the flops (a W4 gradient went
    # from 46 to 27 us per point). Forward mode (the shooting Jacobian) is unaffected.
    y1, ys = jax.lax.scan(jax.checkpoint(body), y0, xs)
    if save_nodes:
        return y1, tuple(jnp.concatenate([u[None], us]) for u, us in zip(y0, ys))
    return y1
