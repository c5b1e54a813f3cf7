"""The two baselines the engine is compared with, written the way a user would write them.

Both integrate the dimensional series equation of docs/model.md §2 from rest (non-dimensional
points with `I = 1, w = 1`, see `_reference.nondimensional_params`), let it settle, and measure
the last period with the first-harmonic Fourier integrals and the works accumulated as extra ODE
states, the rectified motor power `max(P, 0)` included (the adaptive step control is left to cope
with its kinks, as a user would).

- `scipy_loop`: `scipy.integrate.solve_ivp` point by point, period by period from rest until the
  period-boundary state changes by less than `settle_tol` (relative), then one measured period.
  Or, with `fixed_periods`, a fixed number of settling periods (the fixed-cycle variant).
- `naive_diffrax`: `jit(vmap(diffeqsolve))` with `Tsit5` + `PIDController`, a fixed 40 periods
  from rest, then one measured period: what a JAX user writes first.
"""

import math
import time

import diffrax as dfx
import jax
import jax.numpy as jnp
import numpy as np
from scipy.integrate import solve_ivp

# rtol 1e-9 leaves up to ~2e-6 error in the rectified work of the measured period (the step
# control steps over the kinks of max(P, 0)); 1e-10 reaches the engine's 1e-8 class. A settle
# tolerance of 1e-10 runs into the period map's integration noise (no settling in 20000 periods
# at some points), 1e-9 does not and leaves < 1e-7 error in the settled state.
SCIPY_RTOL, SCIPY_ATOL = 1e-10, 1e-12
SCIPY_SETTLE_TOL = 1e-9
SCIPY_MAX_PERIODS = 20_000
DIFFRAX_RTOL, DIFFRAX_ATOL = 1e-8, 1e-10
DIFFRAX_PERIODS = 40


def _scipy_rhs(p):
    inertia, k, drag, ph0 = p["inertia"], p["stiffness"], p["drag"], p["motor_amplitude"]
    w = 2 * math.pi * p["frequency"]
    cs = p["loss"] * k / w

    def rhs(t, y):
        th, om = y[0], y[1]
        ph, phd = ph0 * math.sin(w * t), ph0 * w * math.cos(w * t)
        tq = k * (ph - th) + cs * (phd - om)
        return [om, (tq - drag * abs(om) * om) / inertia]

    def augmented(t, y):
        th, om = y[0], y[1]
        s, c = math.sin(w * t), math.cos(w * t)
        ph, phd = ph0 * s, ph0 * w * c
        tq = k * (ph - th) + cs * (phd - om)
        p = tq * phd
        return [om, (tq - drag * abs(om) * om) / inertia, th * s, th * c,
                drag * abs(om) ** 3, p if p > 0 else 0.0]

    return w, rhs, augmented


def scipy_loop(params, method, *, rtol=SCIPY_RTOL, atol=SCIPY_ATOL, settle_tol=SCIPY_SETTLE_TOL,
               max_periods=SCIPY_MAX_PERIODS, fixed_periods=None):
    """One point with `solve_ivp(method)`: settle from rest, measure the last period.

    **Returns:** dict with `gain`, `efficiency`, `periods` (settling periods used), `settled`
    and `seconds` (wall time of this point).
    """
    t_start = time.perf_counter()
    p = {k: float(v) for k, v in params.items()}
    w, rhs, augmented = _scipy_rhs(p)
    period = 2 * math.pi / w
    y, t0 = np.zeros(2), 0.0
    settled = False
    n = 0
    limit = fixed_periods if fixed_periods is not None else max_periods
    while n < limit:
        sol = solve_ivp(rhs, (t0, t0 + period), y, method=method, rtol=rtol, atol=atol)
        y_new = sol.y[:, -1]
        n += 1
        t0 += period
        if fixed_periods is None:
            scale = np.maximum(np.max(np.abs(sol.y), axis=1), 1e-300)
            if np.max(np.abs(y_new - y) / scale) < settle_tol:
                y = y_new
                settled = True
                break
        y = y_new
    if fixed_periods is not None:
        settled = None
    sol = solve_ivp(augmented, (t0, t0 + period), np.concatenate([y, np.zeros(4)]),
                    method=method, rtol=rtol, atol=atol)
    fs, fc, w_aero, w_pos = sol.y[2:, -1]
    amp = math.hypot(2 / period * fs, 2 / period * fc)
    return dict(gain=amp / p["motor_amplitude"], efficiency=w_aero / w_pos, periods=n,
                settled=settled, seconds=time.perf_counter() - t_start)


def _diffrax_fields(args, t, th, om):
    inertia, k, drag, loss, ph0, freq = args
    w = 2 * jnp.pi * freq
    cs = loss * k / w
    s, c = jnp.sin(w * t), jnp.cos(w * t)
    ph, phd = ph0 * s, ph0 * w * c
    tq = k * (ph - th) + cs * (phd - om)
    return s, c, phd, tq, (tq - drag * jnp.abs(om) * om) / inertia


def _settle_field(t, y, args):
    _, _, _, _, acc = _diffrax_fields(args, t, y[0], y[1])
    return jnp.stack([y[1], acc])


def _measure_field(t, y, args):
    s, c, phd, tq, acc = _diffrax_fields(args, t, y[0], y[1])
    drag = args[2]
    return jnp.stack([y[1], acc, y[0] * s, y[0] * c, drag * jnp.abs(y[1]) ** 3,
                      jnp.maximum(tq * phd, 0.0)])


def naive_diffrax_point(args, *, periods=DIFFRAX_PERIODS, rtol=DIFFRAX_RTOL,
                        atol=DIFFRAX_ATOL, max_steps=200_000):
    """One point, `args = (I, k, Gamma, gamma, ph0 [rad], f [Hz])` as scalars: gain, efficiency."""
    period = 1 / args[5]
    solver = dfx.Tsit5()
    controller = dfx.PIDController(rtol=rtol, atol=atol)
    settle = dfx.diffeqsolve(
        dfx.ODETerm(_settle_field), solver, 0.0, periods * period, None, jnp.zeros(2),
        args=args, stepsize_controller=controller, max_steps=max_steps, throw=False)
    y0 = jnp.concatenate([settle.ys[-1], jnp.zeros(4)])
    meas = dfx.diffeqsolve(
        dfx.ODETerm(_measure_field), solver, periods * period, (periods + 1) * period, None, y0,
        args=args, stepsize_controller=controller, max_steps=max_steps, throw=False)
    y1 = meas.ys[-1]
    amp = jnp.hypot(2 / period * y1[2], 2 / period * y1[3])
    ok = (settle.result == dfx.RESULTS.successful) & (meas.result == dfx.RESULTS.successful)
    return dict(gain=jnp.where(ok, amp / args[4], jnp.nan),
                efficiency=jnp.where(ok, y1[4] / y1[5], jnp.nan),
                steps=settle.stats["num_steps"] + meas.stats["num_steps"])


naive_diffrax = jax.jit(jax.vmap(naive_diffrax_point))
"""`jit(vmap(naive_diffrax_point))` over a tuple of six 1-D float64 arrays."""


def as_args(fields):
    """The `(I, k, Gamma, gamma, ph0, f)` tuple of float64 arrays from a dict of fields."""
    names = ("inertia", "stiffness", "drag", "loss", "motor_amplitude", "frequency")
    return tuple(jnp.asarray(np.asarray(fields[n], dtype=np.float64)) for n in names)
