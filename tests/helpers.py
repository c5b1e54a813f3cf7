"""Shared test helpers: an independent scipy reference and tolerance helpers."""

import jax
import numpy as np
from scipy.integrate import solve_ivp


def tree_allclose(x, y, *, rtol=1e-10, atol=1e-12):
    leaves_x, tree_x = jax.tree.flatten(x)
    leaves_y, tree_y = jax.tree.flatten(y)
    if tree_x != tree_y:
        return False
    return all(
        np.allclose(np.asarray(a), np.asarray(b), rtol=rtol, atol=atol, equal_nan=True)
        for a, b in zip(leaves_x, leaves_y)
    )


def scipy_reference(series, inertia, stiffness, drag, loss, drive, frequency, *,
                    settle_tol=1e-11, max_periods=20000, samples=20000):
    """Independent reference: `solve_ivp(DOP853, rtol=1e-10, atol=1e-12)` of the DIMENSIONAL
    equations of spec section 1, integrated period by period from rest until the state at the
    period boundary repeats to `settle_tol` (relative), then measured on the last period with
    dense output. Written from the spec, sharing no code with the package.

    Returns a dict: amplitude, phase, gain (series), efficiency, work_aero, work_struct,
    work_net, work_pos, periods.
    """
    w = 2 * np.pi * frequency
    period = 1 / frequency
    c_struct = loss * stiffness / w

    def motor(t):
        return drive * np.sin(w * t), drive * w * np.cos(w * t)

    def rhs(t, y):
        th, om = y
        if series:
            ph, phd = motor(t)
            torque = stiffness * (ph - th) + c_struct * (phd - om)
            acc = (torque - drag * abs(om) * om) / inertia
        else:
            acc = (drive * np.sin(w * t) - stiffness * th - c_struct * om
                   - drag * abs(om) * om) / inertia
        return [om, acc]

    y = np.zeros(2)
    t0 = 0.0
    scale = None
    for n in range(max_periods):
        sol = solve_ivp(rhs, (t0, t0 + period), y, method="DOP853", rtol=1e-10, atol=1e-12)
        y_new = sol.y[:, -1]
        scale = np.max(np.abs(sol.y), axis=1)
        change = np.max(np.abs(y_new - y) / scale)
        y, t0 = y_new, t0 + period
        if change < settle_tol and n > 3:
            break
    else:
        raise RuntimeError("reference did not settle")
    sol = solve_ivp(rhs, (t0, t0 + period), y, method="DOP853", rtol=1e-10, atol=1e-12,
                    dense_output=True)
    # Fine uniform sampling of the last period, periodic trapezoid (spectrally accurate for the
    # smooth Fourier integrals; kinks resolved by the sheer sample count).
    t = t0 + np.arange(samples) * period / samples
    th, om = sol.sol(t)
    dt = period / samples
    s, c = np.sin(w * t), np.cos(w * t)
    a = 2 / samples * np.sum(th * s)
    b = 2 / samples * np.sum(th * c)
    amp, phase = np.hypot(a, b), np.arctan2(b, a)
    if series:
        ph, phd = motor(t)
        torque = stiffness * (ph - th) + c_struct * (phd - om)
        power = torque * phd
        struct = c_struct * (phd - om) ** 2
    else:
        power = drive * np.sin(w * t) * om
        struct = c_struct * om**2
    aero = drag * np.abs(om) ** 3
    out = dict(
        amplitude=amp,
        phase=phase,
        work_aero=np.sum(aero) * dt,
        work_struct=np.sum(struct) * dt,
        work_net=np.sum(power) * dt,
        work_pos=_rectified(t, power, dt),
        periods=n + 1,
    )
    out["efficiency"] = out["work_aero"] / out["work_pos"]
    if series:
        out["gain"] = amp / drive
    return out


def _rectified(t, power, dt):
    """Integral of max(P, 0) with the zero crossings located by linear interpolation."""
    p = np.append(power, power[0])
    total = 0.0
    for p0, p1 in zip(p[:-1], p[1:]):
        if p0 >= 0 and p1 >= 0:
            total += 0.5 * (p0 + p1) * dt
        elif p0 > 0 > p1 or p1 > 0 > p0:
            frac = p0 / (p0 - p1) if p0 > 0 else p1 / (p1 - p0)
            total += 0.5 * max(p0, p1) * frac * dt
    return total
