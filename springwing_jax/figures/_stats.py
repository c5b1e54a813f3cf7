"""Least-squares line with t-distribution confidence intervals, and agreement scores.

The Student t quantile is found by bisection on its CDF, written with the regularised incomplete
beta function (`jax.scipy.special.betainc`), so no statistics package is needed.
"""

import math

import numpy as np


def t_cdf(t, dof):
    """Student t CDF: `1 - I_x(dof/2, 1/2) / 2` for `t > 0`, `x = dof / (dof + t^2)`."""
    from jax.scipy.special import betainc

    x = dof / (dof + t * t)
    tail = 0.5 * float(betainc(dof / 2.0, 0.5, x))
    return 1.0 - tail if t >= 0 else tail


def t_quantile(p, dof):
    """The `p` quantile of Student's t with `dof` degrees of freedom (`0.5 < p < 1`)."""
    lo, hi = 0.0, 1.0
    while t_cdf(hi, dof) < p:
        hi *= 2.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if t_cdf(mid, dof) < p:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def linear_fit(x, y, level=0.95):
    """Ordinary least squares `y = slope x + intercept` over the finite pairs.

    **Returns:** a dict: `slope`, `intercept`, `slope_ci95`, `intercept_ci95` (two-sided
    `level` intervals from the t distribution with `n - 2` degrees of freedom), `r2`,
    `n_points` (pairs used), `n_left_out` (pairs with a NaN), `residual_std`, and the
    pieces of the confidence band of the mean line (`x_mean`, `sxx`, `t`).
    """
    x = np.ravel(np.asarray(x, dtype=float))
    y = np.ravel(np.asarray(y, dtype=float))
    ok = np.isfinite(x) & np.isfinite(y)
    xs, ys = x[ok], y[ok]
    n = int(xs.size)
    out = dict(n_points=n, n_left_out=int(x.size - n))
    if n < 3:
        nan = float("nan")
        out.update(slope=nan, intercept=nan, slope_ci95=[nan, nan], intercept_ci95=[nan, nan],
                   r2=nan, residual_std=nan, x_mean=nan, sxx=nan, t=nan)
        return out
    xm = xs.mean()
    sxx = float(np.sum((xs - xm) ** 2))
    slope = float(np.sum((xs - xm) * (ys - ys.mean())) / sxx)
    intercept = float(ys.mean() - slope * xm)
    resid = ys - (slope * xs + intercept)
    s = math.sqrt(float(np.sum(resid**2)) / (n - 2))
    t = t_quantile(0.5 + level / 2, n - 2)
    se_slope = s / math.sqrt(sxx)
    se_int = s * math.sqrt(1.0 / n + xm**2 / sxx)
    out.update(
        slope=slope,
        intercept=intercept,
        slope_ci95=[slope - t * se_slope, slope + t * se_slope],
        intercept_ci95=[intercept - t * se_int, intercept + t * se_int],
        r2=float(1 - np.sum(resid**2) / np.sum((ys - ys.mean()) ** 2)),
        residual_std=s,
        x_mean=float(xm),
        sxx=sxx,
        t=t,
    )
    return out


def confidence_band(fit, x):
    """Half-width of the `level` confidence band of the fitted mean line at `x`."""
    x = np.asarray(x, dtype=float)
    return fit["t"] * fit["residual_std"] * np.sqrt(
        1.0 / fit["n_points"] + (x - fit["x_mean"]) ** 2 / fit["sxx"])


def agreement(observed, predicted):
    """`(rmse, r2, n)` of `observed` against a prediction over the finite pairs, with
    `r2 = 1 - sum (obs - pred)^2 / sum (obs - mean obs)^2` (the coefficient of determination
    of the prediction, not of a fit)."""
    o = np.ravel(np.asarray(observed, dtype=float))
    p = np.ravel(np.asarray(predicted, dtype=float))
    ok = np.isfinite(o) & np.isfinite(p)
    o, p = o[ok], p[ok]
    if o.size < 2:
        return float("nan"), float("nan"), int(o.size)
    rmse = float(np.sqrt(np.mean((o - p) ** 2)))
    r2 = float(1 - np.sum((o - p) ** 2) / np.sum((o - o.mean()) ** 2))
    return rmse, r2, int(o.size)
