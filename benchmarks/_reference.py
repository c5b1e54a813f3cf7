"""Tight, independent reference for a series operating point (scipy only, no package code).

The DIMENSIONAL series equation of docs/model.md §2,

    I th'' + Gamma |th'| th' = k (ph - th) + (gamma k / w)(ph' - th'),   ph = ph0 sin(w t),

is integrated with `solve_ivp(DOP853, rtol=1e-13, atol=1e-15)`. Non-dimensional points enter with
`I = 1, w = 1, k = K_hat, Gamma = 1 / N` and the motor amplitude the engine solved for.

How it differs from the engine (so that agreement means something):

- Steady state: Newton on the FULL-period map `y(0) -> y(T)` (no half-wave symmetry assumed),
  with the Jacobian from the variational equations, started from a few periods of settling from
  rest, falling back to plain settling. It is accepted only when integrating on from the fixed
  point repeats the period-boundary state to `REPEAT_TOL` (1e-11, relative to each component's
  range) over two more periods: the "run until the state at period boundaries repeats"
  criterion of the issue, reached by Newton instead of by thousands of periods for lightly
  damped points. Where integration noise keeps the change above 1e-11 (small angle ranges),
  the best of 20 further periods is accepted if it repeats to 1e-10; `repeat_change` records
  what was reached.
- Measurement: one full period, split at every velocity reversal (`th' = 0`, where the drag is
  not smooth) and every zero of the motor torque and of the motor velocity (`P = T_motor ph'`
  changes sign there), located as solve_ivp events; each smooth piece is integrated with the
  Fourier and work integrals as extra states, `max(P, 0)` taken per piece by its sign at the
  midpoint. Nothing is sampled, so the integrals are as accurate as the integrator
  (about 1e-11 relative; checked by the energy balance it returns).
"""

import math

import numpy as np
from scipy.integrate import solve_ivp

RTOL, ATOL = 1e-13, 1e-15
REPEAT_TOL = 1e-11
NOISE_TOL, NOISE_PERIODS = 1e-10, 20


class ReferenceError(RuntimeError):
    pass


def _system(inertia, stiffness, drag, loss, motor_amplitude, frequency):
    w = 2 * math.pi * frequency
    cs = loss * stiffness / w
    ph0 = motor_amplitude

    def motor(t):
        return ph0 * math.sin(w * t), ph0 * w * math.cos(w * t)

    def torque(t, th, om):
        ph, phd = motor(t)
        return stiffness * (ph - th) + cs * (phd - om)

    def rhs(t, y):
        th, om = y[0], y[1]
        return [om, (torque(t, th, om) - drag * abs(om) * om) / inertia]

    def rhs_var(t, y):
        om = y[1]
        a_th = -stiffness / inertia
        a_om = (-cs - 2 * drag * abs(om)) / inertia
        m = y[2:].reshape(2, 2)
        dm = np.array([m[1], a_th * m[0] + a_om * m[1]])
        return np.concatenate([rhs(t, y), dm.ravel()])

    return w, motor, torque, rhs, rhs_var


def _period(rhs, y, t0, period, **kw):
    sol = solve_ivp(rhs, (t0, t0 + period), y, method="DOP853", rtol=RTOL, atol=ATOL, **kw)
    if sol.status != 0:
        raise ReferenceError(sol.message)
    return sol


def _relative_change(a, b, scale):
    return float(np.max(np.abs(a - b) / scale))


def steady_state(params, *, max_newton=40, max_settle=100_000):
    """Period-boundary state `(th, om)` at `t = 0 mod T` of the periodic orbit, and diagnostics."""
    w, motor, torque, rhs, rhs_var = _system(**params)
    period = 2 * math.pi / w
    y = np.zeros(2)
    for _ in range(3):
        y = _period(rhs, y, 0.0, period).y[:, -1]
    scale = None
    method = "newton"
    for it in range(max_newton):
        sol = _period(rhs_var, np.concatenate([y, np.eye(2).ravel()]), 0.0, period)
        scale = np.maximum(np.max(np.abs(sol.y[:2]), axis=1), 1e-300)
        f = sol.y[:2, -1] - y
        jac = sol.y[2:, -1].reshape(2, 2) - np.eye(2)
        dy = np.linalg.solve(jac, f)
        # Backtracking keeps Newton inside the basin on strongly nonlinear points.
        lam, fnorm = 1.0, np.max(np.abs(f) / scale)
        while lam > 1e-3:
            y_try = y - lam * dy
            f_try = _period(rhs, y_try, 0.0, period).y[:, -1] - y_try
            if np.max(np.abs(f_try) / scale) < fnorm or fnorm < 1e-13:
                break
            lam *= 0.5
        monodromy = jac + np.eye(2)
        y = y_try
        # Integration noise (rtol 1e-12) floors the step near 1e-13; the repeat test below is
        # the real acceptance criterion.
        if lam * np.max(np.abs(dy) / scale) < 1e-12 or fnorm < 1e-13:
            break
    else:
        method = "settle"
    newton_iters = it + 1
    # The acceptance test: the period-boundary state repeats over further periods. The
    # adaptive step sequence changes with the state, so the period map carries integration noise
    # near rtol; below REPEAT_TOL the orbit is accepted at once, otherwise it is settled further
    # and accepted at `NOISE_TOL` (its `repeat_change` is reported either way).
    settle_periods = 0
    best = (math.inf, y)
    while True:
        y1 = _period(rhs, y, 0.0, period).y[:, -1]
        y2 = _period(rhs, y1, 0.0, period).y[:, -1]
        change = max(_relative_change(y1, y, scale), _relative_change(y2, y1, scale))
        best = min(best, (change, y), key=lambda b: b[0])
        if change < REPEAT_TOL:
            break
        method = "newton+settle" if method == "newton" else method
        y = y2
        settle_periods += 2
        if settle_periods >= NOISE_PERIODS and best[0] < NOISE_TOL:
            change, y = best
            break
        if settle_periods > max_settle:
            raise ReferenceError(f"did not settle: change {change:.2e} after {settle_periods}")
    # Floquet multipliers of the orbit: a transient shrinks by `rho` per period, so settling
    # from rest to a relative 1e-9 takes about log(1e-9) / log(rho) periods.
    rho = float(np.max(np.abs(np.linalg.eigvals(monodromy))))
    return y, dict(method=method, newton_iters=newton_iters, settle_periods=settle_periods,
                   repeat_change=change, contraction=rho,
                   periods_to_1e9=math.log(1e-9) / math.log(rho) if 0 < rho < 1 else math.inf)


def measure(params, y0):
    """Observables of the period starting at `t = 0` from the periodic state `y0`."""
    w, motor, torque, rhs, _ = _system(**params)
    period = 2 * math.pi / w
    drag = params["drag"]
    cs = params["loss"] * params["stiffness"] / w

    def ev_velocity(t, y):
        return y[1]

    def ev_torque(t, y):
        return torque(t, y[0], y[1])

    sol = _period(rhs, y0, 0.0, period, events=(ev_velocity, ev_torque), dense_output=True)
    breaks = [0.0, period, period / 4, 3 * period / 4]  # zeros of the motor velocity
    for te in sol.t_events:
        breaks.extend(float(t) for t in te)
    breaks = np.unique(np.clip(np.asarray(breaks), 0.0, period))
    breaks = breaks[np.concatenate([[True], np.diff(breaks) > 1e-14 * period])]
    if breaks[-1] != period:
        breaks[-1] = period

    def augmented(sign):
        def f(t, y):
            th, om = y[0], y[1]
            ph, phd = motor(t)
            tq = torque(t, th, om)
            p = tq * phd
            return [om, (tq - drag * abs(om) * om) / params["inertia"],
                    th * math.sin(w * t), th * math.cos(w * t),
                    drag * abs(om) ** 3, cs * (phd - om) ** 2, p, sign * p]
        return f

    y = np.concatenate([y0, np.zeros(6)])
    for a, b in zip(breaks[:-1], breaks[1:]):
        mid = 0.5 * (a + b)
        th, om = sol.sol(mid)
        sign = 1.0 if torque(mid, th, om) * motor(mid)[1] > 0 else 0.0
        seg = solve_ivp(augmented(sign), (a, b), y, method="DOP853", rtol=RTOL, atol=ATOL)
        if seg.status != 0:
            raise ReferenceError(seg.message)
        y = seg.y[:, -1]
    fs, fc, w_aero, w_struct, w_net, w_pos = y[2:]
    amp = math.hypot(2 / period * fs, 2 / period * fc)
    return dict(
        amplitude=amp,
        gain=amp / params["motor_amplitude"],
        efficiency=w_aero / w_pos,
        work_aero=w_aero,
        work_structural=w_struct,
        work_motor_net=w_net,
        work_motor_positive=w_pos,
        energy_residual=(w_net - w_aero - w_struct) / w_net,
        pieces=len(breaks) - 1,
    )


def reference(params):
    """Gain, efficiency, works and diagnostics of one dimensional series point.

    **Arguments:** `params`: dict with `inertia, stiffness, drag, loss, motor_amplitude` (rad),
    `frequency` (Hz), as Python floats.
    """
    params = {k: float(v) for k, v in params.items()}
    y0, diag = steady_state(params)
    out = measure(params, y0)
    out.update(diag)
    return out


def nondimensional_params(weis_fogh, reduced_stiffness, loss, forcing_amplitude):
    """Dimensional series parameters (I = 1, w = 1) of the non-dimensional point `(N, K, gamma)`
    driven at motor amplitude `A` (the engine's solved forcing amplitude): th0 = 1 at the orbit."""
    return dict(inertia=1.0, stiffness=float(reduced_stiffness), drag=1.0 / float(weis_fogh),
                loss=float(loss), motor_amplitude=float(forcing_amplitude),
                frequency=1.0 / (2 * math.pi))
