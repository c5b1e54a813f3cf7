"""Where the undamped series efficiency reaches 1: a touch point in `K_hat`, not a band.

With `gamma = 0` the net motor work equals the aero work, so `eta = W_aero / W_motor+ = 1`
exactly when the motor power `P = T_motor ph'` never goes negative. The motor velocity changes
sign at the motor reversals (`tau = pi/2 + j pi`), the spring torque `K (ph - th)` where the
spring deflection crosses zero; `P >= 0` over the whole period needs the two sign changes to
coincide: the spring deflection at the motor reversal, `s(K_hat) = K_hat (A - q(pi/2))`, must
vanish (`A = ph0 / th0`). That is one equation in `K_hat` at each `N`: its root `K*` is the only
stiffness with `eta = 1`. Off it the negative lobe of `P` spans a time ~ `|K_hat - K*|` with a
height ~ `|K_hat - K*|`, so its work, and `1 - eta`, grow as `|K_hat - K*|^3`: flat enough to
look like a band on a coarse grid, but a touch point.

`K*` is found by bisection on the sign of `s`, from a scan of the steady-state time series
(`point_timeseries`, cubic Hermite interpolation of the wing angle at `tau = pi/2`). See
docs/model.md §4.3 (rectified efficiency) and §6.1 (Bennett's curve, the sinusoidal version of
the same condition).
"""

import numpy as np
import xarray as xr

import springwing_jax as sw

from .. import style
from ..closed_forms import bennett_reduced_stiffness
from ._common import save_figure, write_data
from ._engine import solve_points, timeseries

OFFSETS = np.geomspace(1e-3, 0.1, 11)
"""`|K_hat - K*|` at which `1 - eta` is measured on both sides of the root."""
USER_SCAN = (3.0, 0.9, 1.3, 401)
"""The grid a new user tried: N = 3, K_hat in [0.9, 1.3], 401 points."""


def _hermite(t, t0, t1, p0, p1, v0, v1):
    h = t1 - t0
    s = (t - t0) / h
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    return h00 * p0 + h10 * h * v0 + h01 * p1 + h11 * h * v1


def _angle_at_reversal(ts):
    """Wing angle at the motor reversal `tau = pi/2 (mod 2 pi)` of each time series."""
    tau, p, v = ts["time"], ts["angle"], ts["velocity"]
    target = tau[:, :1] + np.mod(np.pi / 2 - tau[:, :1], 2 * np.pi)
    i = np.clip(np.sum(tau <= target, axis=1) - 1, 0, tau.shape[1] - 2)
    r = np.arange(tau.shape[0])
    return _hermite(target[:, 0], tau[r, i], tau[r, i + 1], p[r, i], p[r, i + 1], v[r, i],
                    v[r, i + 1])


def spring_at_reversal(ctx, n, k):
    """`s = K_hat (A - q(pi/2))`, the spring torque at the motor reversal, `gamma = 0`."""
    n, k = np.broadcast_arrays(np.asarray(n, float), np.asarray(k, float))
    shape = n.shape
    n, k = n.ravel(), k.ravel()
    ts = timeseries(ctx, sw.NondimensionalSeries, weis_fogh=n, reduced_stiffness=k,
                    loss=np.zeros_like(n))
    drive = solve_points(ctx, sw.NondimensionalSeries, weis_fogh=n, reduced_stiffness=k,
                         loss=0.0).forcing_amplitude
    return (k * (drive - _angle_at_reversal(ts))).reshape(shape)


def touch_points(ctx, n, *, scan=(0.6, 3.0, 49), iterations=44):
    """`K*(N)`: the root of `spring_at_reversal` nearest the scan's most efficient point."""
    n = np.asarray(n, float)
    ks = np.geomspace(*scan)
    s = spring_at_reversal(ctx, n[:, None], ks[None, :])
    eta = solve_points(ctx, sw.NondimensionalSeries, weis_fogh=n[:, None],
                       reduced_stiffness=ks[None, :], loss=0.0).efficiency
    lo, hi = np.empty_like(n), np.empty_like(n)
    for i in range(n.size):
        change = np.nonzero(np.sign(s[i, :-1]) * np.sign(s[i, 1:]) < 0)[0]
        if change.size == 0:
            lo[i] = hi[i] = np.nan
            continue
        best = np.nanargmax(eta[i])
        j = change[np.argmin(np.abs(change + 0.5 - best))]
        lo[i], hi[i] = ks[j], ks[j + 1]
    s_lo = spring_at_reversal(ctx, n, lo)
    for _ in range(iterations):  # vectorised bisection: one batched solve per halving
        mid = 0.5 * (lo + hi)
        s_mid = spring_at_reversal(ctx, n, mid)
        same = np.sign(s_mid) == np.sign(s_lo)
        lo, s_lo = np.where(same, mid, lo), np.where(same, s_mid, s_lo)
        hi = np.where(same, hi, mid)
    return 0.5 * (lo + hi), ks, s


def efficiency_touch(ctx):
    """`1 - eta` against `|K_hat - K*|` at `gamma = 0` (a cubic touch), and the spring torque
    at the motor reversal whose root is `K*`, for several N."""
    n = np.array([3.0, 10.0, 30.0] if ctx.quick else [1.0, 2.0, 3.0, 5.0, 10.0, 30.0])
    k_star, ks, s_scan = ctx.step(f"gamma = 0 touch points K*(N) for N = {n.tolist()} "
                                  "(root solve on the spring torque at motor reversal)",
                                  touch_points, ctx, n)
    side = np.array([-1.0, 1.0])
    kk = k_star[:, None, None] + side[None, :, None] * OFFSETS[None, None, :]
    off = solve_points(ctx, sw.NondimensionalSeries, weis_fogh=n[:, None, None],
                       reduced_stiffness=kk, loss=0.0)
    at = solve_points(ctx, sw.NondimensionalSeries, weis_fogh=n, reduced_stiffness=k_star,
                      loss=0.0)
    # The gain maximiser, from a fine scan around K* refined by a parabola (for comparison).
    dk = np.linspace(-0.25, 0.25, 501)
    scan = solve_points(ctx, sw.NondimensionalSeries, weis_fogh=n[:, None],
                        reduced_stiffness=k_star[:, None] * (1 + dk[None, :]), loss=0.0)
    k_gain = np.empty_like(n)
    for i in range(n.size):
        j = int(np.clip(np.nanargmax(scan.gain[i]), 1, dk.size - 2))
        y0, y1, y2 = scan.gain[i, j - 1:j + 2]
        shift = 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)
        k_gain[i] = k_star[i] * (1 + dk[j] + shift * (dk[1] - dk[0]))
    n_u, k_lo, k_hi, count = USER_SCAN
    user_k = np.linspace(k_lo, k_hi, count)
    user = solve_points(ctx, sw.NondimensionalSeries, weis_fogh=n_u, reduced_stiffness=user_k,
                        loss=0.0)
    one_minus = 1 - off.efficiency
    with style.styled():
        fig, axes = style.figure(1, 2, width=style.PAGE_WIDTH, aspect=0.75)
        ax = axes[0, 0]
        for i, ni in enumerate(n):
            col = style.OKABE_ITO[i % 8]
            ax.loglog(OFFSETS, one_minus[i, 1], "o-", color=col, ms=2.5, label=f"N = {ni:g}")
            ax.loglog(OFFSETS, one_minus[i, 0], "s--", color=col, ms=2.5, mfc="none")
        ref = one_minus[:, 1, 4]
        ax.loglog(OFFSETS, np.nanmedian(ref) * (OFFSETS / OFFSETS[4]) ** 3, "k:",
                  label="slope 3")
        ax.set_xlabel(style.label("$|\\hat K - K^*|$"))
        ax.set_ylabel(style.label("$1 - \\eta$ (gamma = 0)"))
        ax.set_title("a) above K* (solid), below (dashed)")
        ax.legend(fontsize=5.5)
        ax = axes[0, 1]
        for i, ni in enumerate(n):
            ax.plot(ks, s_scan[i], color=style.OKABE_ITO[i % 8], label=f"N = {ni:g}")
            ax.plot(k_star[i], 0, "k|", ms=6)
        ax.axhline(0, color="0.6", lw=0.5)
        ax.set_xscale("log")
        ax.set_xlabel(style.label("reduced stiffness $\\hat K$"))
        ax.set_ylabel(style.label("spring torque at motor reversal", "$I\\omega^2\\theta_0$"))
        ax.set_title("b) its root is K* (ticks)")
        ax.legend(fontsize=5.5)
        paths = save_figure(ctx, "efficiency_touch", fig)
    data = xr.Dataset(
        {
            "k_star": (("weis_fogh",), k_star, {"units": "1", "long_name":
                       "root of the spring torque at motor reversal: the eta = 1 stiffness"}),
            "efficiency_at_k_star": (("weis_fogh",), at.efficiency, {"units": "1"}),
            "k_bennett": (("weis_fogh",), np.asarray(bennett_reduced_stiffness(n))),
            "k_gain_max": (("weis_fogh",), k_gain, {"long_name": "gain maximiser (scan)"}),
            "one_minus_efficiency": (("weis_fogh", "side", "offset"), one_minus,
                                     {"units": "1"}),
            "scan_spring_torque": (("weis_fogh", "scan_k"), s_scan, {"units": "1"}),
            "user_efficiency": (("user_k",), user.efficiency, {"units": "1", "long_name":
                                f"N = {n_u:g}, gamma = 0, {count} points"}),
        },
        coords=dict(weis_fogh=n, side=side, offset=OFFSETS, scan_k=ks, user_k=user_k),
        attrs={"user_scan_weis_fogh": n_u},
    )
    return paths + [write_data(ctx, "efficiency_touch", data)]
