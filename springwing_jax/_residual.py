"""The shooting residual of the half-period map, and its exact Jacobians at a point.

The unknowns are `x = (tau0, p0[, drive])` (`_steady.py`): the drive phase of a velocity reversal,
the wing angle there and, for non-dimensional points, the drive. The residual is the half-wave
periodicity `(p(tau0 + pi) + p0, p'(tau0 + pi))`, with `amplitude - 1` appended when the drive is
unknown (docs/model.md §5).

`residual_jacobians` gives `dr/dx` and `dr/d(field)` for the oscillator's fields by integrating,
with the orbit, one tangent of the Runge-Kutta half period per column (the variational equation
of the DISCRETE map: every stage of the tangent is the linearisation of the orbit's stage, so
the result is the map's exact derivative, equal to forward mode to rounding). One scan carries
them all, so the orbit's stage chain is traced once for all columns.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._canonical import ANGLE, SHOOTING_SIZE, VELOCITY
from ._flow import first_harmonic, half_period, tableau
from ._integrate import integrate

# The oscillator's inexact fields, in the order a tangent may carry them; then its optional
# ones, present only where the oscillator has the term (`present_fields`).
FIELDS = ("stiffness", "loss", "drag", "drive")
OPTIONAL_FIELDS = ("friction", "cubic")
ALL_FIELDS = FIELDS + OPTIONAL_FIELDS


def present_fields(osc, fields=ALL_FIELDS):
    """The `fields` that `osc` has (an optional term's is `None` where it is absent)."""
    return tuple(f for f in fields if getattr(osc, f) is not None)


def residual_of_end(x, y_end, solve_drive):
    """The residual at the unknowns `x` from the half period's end state `y_end`."""
    r = [y_end[ANGLE] + x[1], y_end[VELOCITY]]
    if solve_drive:
        alpha, beta = first_harmonic(y_end)
        r.append(jnp.sqrt(alpha**2 + beta**2) - 1)
    return jnp.stack(r)


def _with_unknowns(osc, x, solve_drive):
    return osc.with_drive(x[2]) if solve_drive else osc


def residual(osc, x, steps, solve_drive):
    """Half-wave periodicity residual of the shooting unknowns `x = (tau0, p0[, drive])`."""
    o = _with_unknowns(osc, x, solve_drive)
    return residual_of_end(x, half_period(o, x[0], x[1], steps), solve_drive)


def filtered_residual(osc, tau0, p0, filter_start, steps):
    """The half-wave residual of an oscillator with the stretch-activation feedback
    (`_canonical.Feedback`), relative to the start angle: the orbit's state at `tau0 + pi` is
    minus its state at `tau0` (the system is odd, its drive odd-harmonic), so from the reversal
    `(p0, 0)` with the filter at `filter_start = (q0, r0)` it is
    `(p + p0, p', q + q0, r + r0) / p0` at `tau0 + pi`. The division leaves the roots of a
    moving orbit unchanged and removes the rest state (`p0 = 0`, a root of the undivided
    residual of an autonomous system) from among them. Shared by the forced
    (`tau0` unknown) and the autonomous (frequency unknown) shooting (`_autonomous.py`)."""
    y_end = half_period(osc, tau0, p0, steps, filter_start=filter_start)
    q0, r0 = filter_start
    return jnp.stack([y_end[ANGLE] + p0, y_end[VELOCITY], y_end[-2] + q0,
                      y_end[-1] + r0]) / p0


def residual_jacobians(osc, x, steps, solve_drive, fields=ALL_FIELDS):
    """`(dr/dx, {field: dr/d field})` of `residual(osc, x, ...)`, each to rounding.

    **Arguments:**

    - `osc`, `x`, `steps`, `solve_drive`: as for `residual`.
    - `fields`: the oscillator fields to differentiate by (a subset of `ALL_FIELDS`; an
      optional one the oscillator does not have is left out). With
      `solve_drive`, `drive` is an unknown, not a field (the residual does not depend on
      `osc.drive`), and is left out.

    One integration of `SHOOTING_SIZE` states per column on top of the orbit's: the columns are
    `tau0` (the drive phase enters the stages through `(sin, cos)`, whose tangent is
    `(cos, -sin)`), `p0` (the start state `(1, 0)`), then the drive if solved for, then `fields`.
    `jax.jacfwd` of `residual` gives the same numbers, but under `vmap` its tangents form a
    small batch axis of their own, and W4's gradient was 1.2x slower with it
    (benchmarks/README.md, round 10).
    """
    # The friction's direction is `-sign(p0)`, constant where the derivative is taken.
    o = _with_unknowns(osc, x, solve_drive).from_reversal(x[1])
    fields = tuple(f for f in present_fields(o, fields) if not (solve_drive and f == "drive"))
    columns = ("tau0", "p0") + (("drive",) if solve_drive else ()) + fields
    m = SHOOTING_SIZE

    def tangent_rates(column, sc, base, dy):
        if column == "tau0":
            return jax.jvp(o.rates, (sc, base), ((sc[1], -sc[0]), dy))[1]
        if column == "p0":
            return jax.jvp(lambda b: o.rates(sc, b), (base,), (dy,))[1]
        value = getattr(o, column)

        def rates(b, v):
            return eqx.tree_at(lambda q: getattr(q, column), o, v).rates(sc, b)

        return jax.jvp(rates, (base, value), (dy, jnp.ones_like(value)))[1]

    def rates(sc, y):
        base = y[:m]
        out = tuple(o.rates(sc, base))
        for k, column in enumerate(columns):
            out += tuple(tangent_rates(column, sc, base, y[m * (k + 1):m * (k + 2)]))
        return out

    zero, one = jnp.zeros_like(x[1]), jnp.ones_like(x[1])
    y0 = (x[1],) + (zero,) * (m - 1)
    for column in columns:
        y0 += ((one if column == "p0" else zero),) + (zero,) * (m - 1)
    y1 = integrate(rates, x[0], y0, float(np.pi), steps, tableau())
    unknowns = ("tau0", "p0", "drive")[: x.shape[0]]
    derivatives = []
    for k, column in enumerate(columns):
        dx = jnp.stack([one if column == u else zero for u in unknowns])
        dy = y1[m * (k + 1):m * (k + 2)]
        derivatives.append(jax.jvp(lambda xx, yy: residual_of_end(xx, yy, solve_drive),
                                   (x, y1[:m]), (dx, dy))[1])
    n = x.shape[0]
    return jnp.stack(derivatives[:n], axis=1), dict(zip(fields, derivatives[n:]))
