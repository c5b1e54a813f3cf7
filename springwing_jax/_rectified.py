"""The rectified motor work `integral max(P, 0) dtau` over a steady half period.

The integrand has a kink wherever the motor power `P` changes sign, so a quadrature across the
kinks would lose the integrator's order. Instead the work is integrated piecewise on the quintic
Hermite interpolant of the solution between Runge-Kutta nodes, split at the located roots of the
two factors of `P` (Newton on the interpolant), with Gauss-Legendre quadrature on each smooth
piece (docs/model.md, the numerical method). Its derivative is a `custom_jvp` of sensitivity
integrals, so that gradients and Hessians stay cheap.
"""

import jax
import jax.numpy as jnp
import numpy as np

from ._canonical import ANGLE, VELOCITY, WORK_MOTOR
from ._integrate import _pack, _unpack, rk_step
from ._tracing import anchor, carried_like

# Gauss-Legendre nodes per piece of the rectified work: 4 points change the efficiency by
# < 2e-12 against 5 at the default 16 steps (3 points: up to 5e-9), on W1 and W2 points.
_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(4)
# Newton steps per root of a power factor on an interval's interpolant: quadratic from a
# linear-interpolation start (1e-3 -> 1e-6 -> 1e-12 of the step), and the work's error is the
# square of the root's. 2 steps give the efficiency and the rectified work of 6 to 1e-14
# relative (`tests/test_rectified.py`: 20,000 random points of each model, in wide boxes and
# random units; that test fails with 1 step). 2 instead of round 9's 4 is less work, but the W2
# solve's time changed within the noise (W2R: x0.98-1.05 in round 10's runs;
# benchmarks/README.md, round 10).
_ROOT_NEWTON = 2


def _hermite5(h, p0, v0, a0, p1, v1, a1):
    """Coefficients (ascending powers of the local time) of the quintic Hermite interpolant."""
    d0 = p1 - (p0 + v0 * h + 0.5 * a0 * h**2)
    d1 = v1 - (v0 + a0 * h)
    d2 = a1 - a0
    c3 = (10 * d0 - 4 * d1 * h + 0.5 * d2 * h**2) / h**3
    c4 = (-15 * d0 + 7 * d1 * h - d2 * h**2) / h**4
    c5 = (6 * d0 - 3 * d1 * h + 0.5 * d2 * h**2) / h**5
    return (p0, v0, 0.5 * a0, c3, c4, c5)


def _poly(c, s):
    """Value and derivative of the polynomial with ascending coefficients `c` at `s`."""
    p = c[5]
    for k in (4, 3, 2, 1, 0):
        p = p * s + c[k]
    dp = 5 * c[5]
    for k in (4, 3, 2, 1):
        dp = dp * s + k * c[k]
    return p, dp


def _sincos_small(s):
    """`(sin s, cos s)` by Taylor polynomials to `s^17` / `s^18`: error below 1e-16 for
    `|s| <= pi / 4` (a step of at least 4 per half period). No transcendental calls."""
    s2 = s * s
    sin = cos = 1.0
    # Multiplications by reciprocals: a division costs some 30 multiplications on a CPU.
    for k in range(8, 0, -1):
        sin = 1 - (1.0 / (2 * k * (2 * k + 1))) * s2 * sin
    for k in range(9, 0, -1):
        cos = 1 - (1.0 / ((2 * k - 1) * 2 * k)) * s2 * cos
    return s * sin, cos


def _node_phases(tau0, steps):
    """`(sin, cos)` of the drive phase at the `steps + 1` nodes `tau0 + i pi / steps`."""
    offsets = np.pi / steps * np.arange(steps + 1)
    s0, c0 = jnp.sin(tau0), jnp.cos(tau0)
    sd, cd = np.sin(offsets), np.cos(offsets)
    return s0 * cd + c0 * sd, c0 * cd - s0 * sd


def _interval_parameters(osc, tau0, nodes):
    """Everything the rectified-work integrand of each RK interval depends on, as arrays of
    shape `(steps, 1)` per point: the quintic Hermite coefficients of the angle, the drive
    phase `(sin, cos)` at the interval start, and the oscillator's fields (broadcast).

    **Returns:** `(params, at_nodes)`, `at_nodes` the two power factors at the nodes.
    """
    p, v = nodes[ANGLE], nodes[VELOCITY]
    steps = p.shape[0] - 1
    sin_n, cos_n = _node_phases(tau0, steps)
    return _parameters_at(osc, sin_n, cos_n, p, v, np.pi / steps)


def _parameters_at(osc, sin_n, cos_n, p, v, h):
    """`_interval_parameters` from the nodes' drive phases `(sin_n, cos_n)`, angles `p` and
    velocities `v` (arrays of `steps + 1`), `h` the interval (a number or a traced scalar)."""
    steps = p.shape[0] - 1
    a = osc.acceleration((sin_n, cos_n), p, v)
    coeffs = tuple(c[:, None] for c in _hermite5(h, p[:-1], v[:-1], a[:-1], p[1:], v[1:], a[1:]))
    local = jax.tree.map(lambda x: jnp.broadcast_to(x, (steps, 1)), osc)
    params = (coeffs, sin_n[:-1, None], cos_n[:-1, None], local)
    return params, osc.motor_power_factors((sin_n, cos_n), p, v)


def _factors(params, s):
    """The two motor-power factors at local times `s` (shape `(steps, k)`) of every interval."""
    coeffs, s_start, c_start, osc = params
    q, dq = _poly(coeffs, s)
    ss, cs = _sincos_small(s)
    sc = (s_start * cs + c_start * ss, c_start * cs - s_start * ss)
    return osc.motor_power_factors(sc, q, dq)


def _split_points(params, at_nodes, h, factors=_factors):
    """`lo <= hi` (shape `(steps, 1)`): the sign changes of the two factors in each interval
    (`h` where a factor keeps its sign), so that `P` keeps one sign on each of `[0, lo]`,
    `[lo, hi]`, `[hi, h]`. Newton on the interpolant from linear interpolation. `factors`:
    the two factors at local times (default `_factors`; the stretch-activation feedback's
    are `_filtered_observables._factors`)."""

    def root(j):
        factor = lambda s: factors(params, s)[j]  # noqa: E731
        f0, f1 = at_nodes[j][:-1, None], at_nodes[j][1:, None]
        crossing = f0 * f1 < 0
        s = jnp.where(crossing, h * f0 / jnp.where(crossing, f0 - f1, 1.0), h)

        def newton_step(s):
            val, slope = jax.jvp(factor, (s,), (jnp.ones_like(s),))
            s = s - val / jnp.where(slope == 0, 1.0, slope)
            return jnp.clip(jnp.where(crossing, s, h), 0.0, h)

        s = jax.lax.stop_gradient(s)
        for _ in range(_ROOT_NEWTON - 1):
            s = jax.lax.stop_gradient(newton_step(s))
        # One last step with derivatives: the root's derivative by the implicit function
        # theorem, without differentiating the iterations (second derivatives of the work
        # need it; see `_rectified_jvp`).
        return newton_step(s)

    r1, r2 = root(0), root(1)
    return jnp.minimum(r1, r2), jnp.maximum(r1, r2)


def _gauss_nodes(lo, hi, h):
    """`(s, weight)` pairs of Gauss-Legendre on `[0, lo]`, `[lo, hi]`, `[hi, h]`."""
    out = []
    for left, right in ((jnp.zeros_like(lo), lo), (lo, hi), (hi, jnp.full_like(hi, h))):
        mid, half = 0.5 * (left + right), 0.5 * (right - left)
        out += [(mid + half * float(x), float(w) * half) for x, w in zip(_GAUSS_X, _GAUSS_W)]
    return out


def _sum_rows(total):
    """Sum of a `(steps, 1)` column as explicit adds: XLA:CPU hands a `reduce` fused with this
    much elementwise work to a single-threaded library kernel, several times slower."""
    out = total[0, 0]
    for i in range(1, total.shape[0]):
        out = out + total[i, 0]
    return out


def rectified_motor_work(osc, tau0, nodes):
    """`integral max(P, 0) dtau` over the half period, piecewise between the roots of `P`
    (`rectified_and_net_work`'s first value)."""
    return rectified_and_net_work(osc, tau0, nodes)[0]


@jax.custom_jvp
def rectified_and_net_work(osc, tau0, nodes):
    """`(integral max(P, 0), gap)` over the half period: the rectified work piecewise between
    the roots of `P`, and its check (`_piecewise_works`), in one pass over the same pieces and
    Gauss nodes. `nodes` holds the angle and the velocity at the nodes.

    Every interval at once, as arrays of shape `(steps, 1)` per point: the drive phase inside an
    interval is a rotation of the node's phase by `_sincos_small`, so the root searches and the
    quadrature evaluate no sines, and the 3 x 4 quadrature nodes are unrolled so that no temporary
    is larger than one value per interval.

    The second value compares, interval by interval, the NET motor work by this quadrature (the
    quintic Hermite interpolant of the nodes) with the same integral carried by the integrator
    as a state, to the order of the Runge-Kutta method (`_integrator_net_work`): each
    difference measures the interpolant's error on that interval, the rectified work's own
    (`docs/model.md` §5.10).
    Only the intervals where `P > 0` somewhere count: summed over all of them, the errors
    where `P < 0`, which the rectified work does not take, cancel those where it does. A part
    of `error_estimate`; not differentiated (an estimate: its tangent is zero).
    """
    h = np.pi / (nodes[ANGLE].shape[0] - 1)
    params, at_nodes = _interval_parameters(osc, tau0, nodes)
    return _piecewise_works(params, at_nodes, h, _integrator_net_work(osc, tau0, nodes))


def _integrator_net_work(osc, tau0, nodes):
    """The integrator's net motor work over each interval between the nodes, shape `(steps,)`:
    one Runge-Kutta step of the oscillator's rates from every node at once, with the step and
    tableau of the integration and the node's angle and velocity (the other states at zero:
    the angle, the velocity and the motor power depend on none of them). Its `W_MOTOR` is the
    integrator's increment over the interval, up to rounding. Recomputed rather than saved:
    one more state stacked at the nodes by the integration's scan cost W2 more than these
    steps (over every interval at once, outside the loop), which cost it 8%
    (`python -m benchmarks.studies.estimate_cost`)."""
    from ._flow import tableau  # (lazily: it imports diffrax)

    steps = nodes[ANGLE].shape[0] - 1
    h = np.pi / steps
    tab = tableau()
    stage_rot = tuple((float(np.sin(ci * h)), float(np.cos(ci * h))) for ci in np.asarray(tab[2]))
    sin_n, cos_n = _node_phases(tau0, steps)
    p, v = nodes[ANGLE][:-1], nodes[VELOCITY][:-1]
    y = (p, v) + (jnp.zeros_like(p),) * (osc.state_size - 2)
    return rk_step(osc.rates, (sin_n[:-1], cos_n[:-1]), stage_rot, y, h, tab)[WORK_MOTOR]


def _piecewise_works(params, at_nodes, h, integrator_net, factors=_factors):
    """`(integral max(P, 0), gap)` over the intervals `i` of `params`, on the same pieces and
    Gauss nodes (one evaluation of the power per node for both); `integrator_net` (shape
    `(steps,)`) the integrator's net work over each interval; `factors` as for
    `_split_points`. With `d_i` the Hermite net work of interval `i` minus the integrator's,
    `gap = |sum_{P > 0 on i} d_i| + sum_{P changes sign on i} |d_i|`: the rectified work's
    error where it is the interpolant's (signed: those errors cancel in the rectified work
    too), and a bound on it on the intervals that hold a root of `P` (where only a part of
    `d_i` belongs to it). The intervals where `P < 0` throughout do not count."""
    total, net = _interval_works(params, at_nodes, h, factors)
    d = net - jax.lax.stop_gradient(integrator_net)[:, None]
    # An interval where P > 0 throughout has `total == net` exactly (the same sums), one where
    # P < 0 throughout `total == 0`; the rest hold a root of P.
    positive = total == net
    mixed = (total > 0) & ~positive
    gap = (jnp.abs(_sum_rows(jnp.where(positive, d, 0.0)))
           + _sum_rows(jnp.where(mixed, jnp.abs(d), 0.0)))
    return _sum_rows(total), jax.lax.stop_gradient(gap)


def _interval_works(params, at_nodes, h, factors=_factors):
    """`(integral_i max(P, 0), integral_i P)` over each interval `i` of `params`, as arrays of
    shape `(steps, 1)`."""
    lo, hi = _split_points(params, at_nodes, h, factors)
    total = jnp.zeros_like(lo)
    net = jnp.zeros_like(lo)
    for s, w in _gauss_nodes(lo, hi, h):
        f1, f2 = factors(params, s)
        power = f1 * f2
        total = total + w * jnp.maximum(power, 0.0)
        net = net + w * power
    return total, net


def substep_works(osc, phase, y_start, y_end, h):
    """`rectified_and_net_work` over one Runge-Kutta (sub)step from `y_start` at drive phase
    `phase = (sin, cos)` to `y_end`, `h` long, on the step's quintic Hermite interpolant: the
    rectified work and its check accumulated step by step at a refined resolution
    (`_integrate.Refined`), where the nodes are not stored. Differentiated by plain autodiff
    (the integrand vanishes at the moving split points, so they add no boundary term); the
    check, an estimate, not at all."""
    sin0, cos0 = phase
    sh, ch = jnp.sin(h), jnp.cos(h)
    sin_n = jnp.stack([sin0, sin0 * ch + cos0 * sh])
    cos_n = jnp.stack([cos0, cos0 * ch - sin0 * sh])
    p = jnp.stack([y_start[ANGLE], y_end[ANGLE]])
    v = jnp.stack([y_start[VELOCITY], y_end[VELOCITY]])
    params, at_nodes = _parameters_at(osc, sin_n, cos_n, p, v, h)
    step_net = (y_end[WORK_MOTOR] - y_start[WORK_MOTOR])[None]
    return _piecewise_works(params, at_nodes, h, step_net)


@rectified_and_net_work.defjvp
def _rectified_jvp(primals, tangents):
    """`d W+ = integral over {P > 0} of dP` (Leibniz: `max(P, 0)` vanishes at the moving split
    points, so they add no boundary term), as `sum_k S_k d theta_k` over the per-interval
    parameters `theta` (`_interval_parameters`), with the sensitivities
    `S_k = integral over {P > 0} of dP / d theta_k` computed by the same pieces and Gauss nodes.

    `S` depends on the primal only, so the tangent is a dot product: cheap to transpose (reverse
    mode) and with no reduction inside a loop. `S` is a `lax.scan` over the quadrature nodes,
    which keeps the twice-differentiated program (Hessians) small; its nodes move with the split
    points, whose derivatives give the second derivative's boundary terms. The primal is
    `rectified_and_net_work` itself, so a second derivative applies this rule again. The net
    work's check has tangent zero (an estimate).
    """
    out = rectified_and_net_work(*primals)
    h = np.pi / (primals[2][ANGLE].shape[0] - 1)
    params, at_nodes = _interval_parameters(*primals)
    _, dparams = jax.jvp(lambda *a: _interval_parameters(*a)[0], primals, tangents)
    lo, hi = _split_points(params, at_nodes, h)
    one_hot = np.array([[0, 0, 1, 0, 0], [1, 0, 0, 1, 0], [0, 1, 0, 0, 1]], dtype=float)
    xs = (jnp.asarray(np.repeat(one_hot, len(_GAUSS_X), axis=0)),
          jnp.asarray(np.tile(_GAUSS_X, 3)), jnp.asarray(np.tile(_GAUSS_W, 3)))

    def power(theta, s):
        f1, f2 = _factors(theta, s)
        return f1 * f2

    def node(sums, x):
        e, xg, wg = x  # piece ends as one-hot combinations of (lo, hi, h): no dynamic indexing
        left = e[0] * lo + e[1] * hi
        right = e[2] * lo + e[3] * hi + e[4] * h
        mid, half = 0.5 * (left + right), 0.5 * (right - left)
        value, pullback = jax.vjp(lambda th: power(th, mid + half * xg), params)
        # Every interval's power depends on its own row of `params` only: one pullback gives
        # all the elementwise derivatives.
        (grads,) = pullback((wg * half) * (value > 0).astype(value.dtype))
        return tuple(a + b for a, b in zip(sums, _pack(tuple(jax.tree.leaves(grads))))), None

    # The sums are carried in complex pairs, as the integrator's states are (`_integrate.py`):
    # XLA:CPU computes each carried array in its own loop fusion, and each repeats the chain of
    # the node's power and its pullback, so pairs halve that repetition. With real sums W4's
    # gradient was x1.01-1.09 slower (medians of four W4 runs, `python -m benchmarks` and
    # `--only W4`; benchmarks/README.md, round 10); the results differ in the last digits (1.4e-14).
    ref = anchor(params, xs)  # sums start traced like the terms (`_tracing.py`)
    leaves, treedef = jax.tree.flatten(params)
    zeros = _pack(tuple(carried_like(jnp.zeros_like(u), ref) for u in leaves))
    sums, _ = jax.lax.scan(node, zeros, xs)
    sens = jax.tree.unflatten(treedef, _unpack(sums, len(leaves)))
    rows = sum(jax.tree.leaves(jax.tree.map(jnp.multiply, sens, dparams)))
    return out, (_sum_rows(rows), jnp.zeros_like(out[1]))
