"""The validation report: every number the paper states beside the number the engine computes.

`build_report(out)` reads ONLY the netCDF files that `make_all` wrote into `out` (and the
closed-form physics helpers, for the wing's constants), so it can be rebuilt, and checked, from
the data alone. It writes `out/REPORT.md` (for a reader) and `out/report.json` (the same
numbers, for a program). Each entry has the paper's value, the engine's, their difference, a
verdict (`agrees`, `differs`, `not comparable`), why, and the simulated points it uses.

The paper is Lynch, Gau, Sponberg and Gravish, "Dimensional analysis of spring-wing systems
reveals performance metrics for resonant flapping-wing flight", J. R. Soc. Interface (2021);
its values appear here only in the `paper` column.
"""

import json
import math
from pathlib import Path

import numpy as np

from .. import physics
from ..closed_forms import (
    QUALITY_FIT_C1,
    QUALITY_FIT_C1_CI,
    QUALITY_FIT_C2,
    QUALITY_FIT_C2_CI,
    bennett_reduced_stiffness,
)
from ._common import MAP_LOSS, read_data
from ._stats import agreement, linear_fit

# The paper's stated values (its text), used only in the "paper" column.
PAPER = {
    "added_mass_inertia": 3.465e-4,  # kg m^2 (supplement, "Computing added mass inertia")
    "drag_coefficient_0": 3.4,  # C_D(0), taken from Sane & Dickinson
    "drag_torque": 1.07e-3,  # N m s^2, "Aerodynamic calculations"
    "q_fit_slope": (QUALITY_FIT_C1, QUALITY_FIT_C1_CI),
    "q_fit_intercept": (QUALITY_FIT_C2, QUALITY_FIT_C2_CI),
    "k_hat_r2": 0.868,  # experiment against Bennett
    "k_hat_rmse": 0.22,
    "eta_on_bennett_gamma0": 1.0,
    "insects_q": {"fruit_fly": 1.2, "hawkmoth": 1.7, "bumblebee": 1.6},
}
# The wing (paper: rectangular, 10 x 3.6 x 0.5 cm, in water of density 997 kg/m^3).
WING_SPAN, WING_CHORD = 0.10, 0.036

VERDICTS = ("agrees", "differs", "not comparable")


def _f(x):
    """A JSON-safe float (NaN and inf become None)."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _clean(obj):
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return _f(obj)
    return obj


def _entry(key, quantity, paper, engine, difference, verdict, why, points):
    assert verdict in VERDICTS, verdict
    return dict(key=key, quantity=quantity, paper=paper, engine=engine, difference=difference,
                verdict=verdict, why=why, points=points)


def _g(x, digits=4):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    if isinstance(x, (list, tuple)):
        return "[" + ", ".join(_g(v, digits) for v in x) + "]"
    if isinstance(x, (bool, np.bool_)):
        return str(bool(x))
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    return f"{float(x):.{digits}g}"


def _systems(ds):
    i = ", ".join(f"{v * 1e3:g}e-3" for v in ds.inertia.values)
    k = ", ".join(f"{v:g}" for v in ds.stiffness.values)
    return f"the {ds.inertia.size * ds.stiffness.size} systems I = {i} kg m^2 x k = {k} N m/rad"


def _amplitudes(ds, name="motor_amplitude"):
    a = ds[name].values
    step = np.diff(a)
    if a.size > 2 and np.allclose(step, step[0]):
        return f"{a.size} motor amplitudes {a[0]:g} ... {a[-1]:g} deg in {step[0]:g} deg steps"
    return f"motor amplitudes {', '.join(f'{v:g}' for v in a)} deg"


# --------------------------------------------------------------------------------------------
# Entries, one function per source of data.


def _physics_entries():
    ia = float(physics.added_mass_inertia(WING_SPAN, WING_CHORD))
    ia_supp = float(physics.added_mass_inertia(WING_SPAN, 0.035, 977.0))
    cd0 = float(physics.drag_coefficient(0.0))
    gam = float(physics.drag_torque_coefficient(WING_SPAN, WING_CHORD, PAPER["drag_coefficient_0"]))
    ratio = PAPER["drag_torque"] / gam
    entries = [
        _entry("added_mass_inertia", "added-mass inertia I_A (kg m^2)",
               PAPER["added_mass_inertia"], ia, ia - PAPER["added_mass_inertia"],
               "agrees" if abs(ia / PAPER["added_mass_inertia"] - 1) < 1e-3 else "differs",
               f"Ellington's fluid cylinder with the main text's wing (R = {WING_SPAN} m, "
               f"c = {WING_CHORD} m, rho = 997 kg/m^3). The supplement's own numbers "
               f"(c = 3.5 cm, rho = 977) would give {ia_supp:.4g}: they are typos.",
               "closed form, no simulation"),
        _entry("drag_coefficient_0", "drag coefficient C_D(0) (-)",
               PAPER["drag_coefficient_0"], cd0, cd0 - PAPER["drag_coefficient_0"],
               "agrees" if abs(cd0 / PAPER["drag_coefficient_0"] - 1) < 0.02 else "differs",
               "Dickinson's 1.92 - 1.55 cos(2.04 alpha - 9.82) at alpha = 0 (radians). The "
               "paper takes 3.4 from Sane & Dickinson instead; the two agree to 1.5%.",
               "closed form, no simulation"),
        _entry("drag_torque_from_geometry",
               "drag torque coefficient Gamma from the geometry formula (N m s^2)",
               PAPER["drag_torque"], gam, gam - PAPER["drag_torque"], "differs",
               f"0.5 rho C_D R^5 / AR r3^3 with C_D = 3.4, r3^3 = 1/4 (rectangle) gives "
               f"{gam:.4g}, {1 / ratio:.3f}x the stated value; the stated value would need "
               f"R = {WING_SPAN * ratio ** 0.25:.4f} m or C_D = "
               f"{PAPER['drag_coefficient_0'] * ratio:.3g}. Every simulation here uses the "
               "stated 1.07e-3.", "closed form, no simulation"),
    ]
    values = dict(added_mass_inertia=ia, drag_coefficient_0=cd0, drag_torque_from_geometry=gam)
    return entries, values


def _q_entries(ds):
    q_fit, k_fit, entries = [], [], []
    pts = (f"exact resonance (maximum of G_K over frequency) of {_systems(ds)} x "
           f"{_amplitudes(ds)}, Gamma = 1.07e-3 N m s^2; Q = f_r / (full width at half the "
           "peak gain); N = I / (Gamma th0) at the resonant wing amplitude")
    c1, c1_ci = PAPER["q_fit_slope"]
    c2, c2_ci = PAPER["q_fit_intercept"]
    for loss in ds.loss.values:
        r = ds.sel(loss=loss)
        fit = linear_fit(r.weis_fogh.values, r.quality_factor.values)
        q_fit.append(dict(loss=float(loss), slope=fit["slope"], intercept=fit["intercept"],
                          slope_ci95=fit["slope_ci95"], intercept_ci95=fit["intercept_ci95"],
                          r2=fit["r2"], n_points=fit["n_points"], n_left_out=fit["n_left_out"]))
        overlap = (fit["slope_ci95"][0] <= c1 + c1_ci and fit["slope_ci95"][1] >= c1 - c1_ci
                   and fit["intercept_ci95"][0] <= c2 + c2_ci
                   and fit["intercept_ci95"][1] >= c2 - c2_ci)
        entries.append(_entry(
            f"q_fit[loss={loss:g}]", f"Q = c1 N + c2, loss factor {loss:g}",
            dict(c1=[c1, c1_ci], c2=[c2, c2_ci]),
            dict(c1=[fit["slope"], fit["slope_ci95"]], c2=[fit["intercept"],
                 fit["intercept_ci95"]], r2=fit["r2"]),
            dict(c1=fit["slope"] - c1, c2=fit["intercept"] - c2),
            "agrees" if overlap else "differs",
            f"Least squares over {fit['n_points']} points; {fit['n_left_out']} left out because "
            "the gain never falls to half its peak below resonance (peak gain < 2: Q "
            "undefined). 95% intervals from the t distribution with n - 2 degrees of freedom. "
            + ("The intervals overlap the paper's." if overlap else
               "The 95% intervals do not overlap the paper's."),
            pts))
        rmse, r2, n = agreement(r.reduced_stiffness.values,
                                bennett_reduced_stiffness(r.weis_fogh.values))
        k_fit.append(dict(loss=float(loss), rmse=rmse, r2=r2, n_points=n))
        entries.append(_entry(
            f"k_hat_vs_bennett[loss={loss:g}]",
            f"K_hat at resonance against Bennett's sqrt(1 + 4/N^2), loss factor {loss:g}",
            dict(r2=PAPER["k_hat_r2"], rmse=PAPER["k_hat_rmse"]), dict(r2=r2, rmse=rmse),
            dict(r2=r2 - PAPER["k_hat_r2"], rmse=rmse - PAPER["k_hat_rmse"]),
            "not comparable",
            "The paper's R^2 and RMSE are of its EXPERIMENT against Bennett's curve; these are "
            "the simulation's (R^2 = 1 - SS(K - Bennett) / SS(K - mean K)). The exact gain "
            "peak follows its own curve, close to 1 + (8 / 3 pi N)^2, not Bennett's; R^2 is "
            "negative when the points' offset from Bennett's curve exceeds their own spread "
            "about their mean.",
            pts + f"; {n} points"))
    if "quality_factor_half_power" in ds:
        for loss in ds.loss.values:
            r = ds.sel(loss=loss)
            hp = linear_fit(r.weis_fogh.values, r.quality_factor_half_power.values)
            fw = linear_fit(r.weis_fogh.values, r.quality_factor.values)
            ratio = np.nanmedian(r.quality_factor_half_power.values / r.quality_factor.values)
            entries.append(_entry(
                f"q_fit_half_power[loss={loss:g}]",
                f"Q = c1 N + c2 with Q from the half-POWER width, loss factor {loss:g}",
                dict(c1=c1, c2=c2),
                dict(c1=[hp["slope"], hp["slope_ci95"]], c2=[hp["intercept"],
                     hp["intercept_ci95"]], n_points=hp["n_points"],
                     median_ratio_to_half_maximum_q=ratio),
                dict(c1=hp["slope"] - c1, c2=hp["intercept"] - c2), "not comparable",
                "What the definition changes: the paper measures the full width at half the "
                "peak gain; the width at peak / sqrt(2) (half power, common for oscillators) "
                f"gives Q {ratio:.2f}x larger (median; sqrt(3) = 1.73 for a linear "
                f"oscillator) and a slope of {hp['slope']:.3g} instead of {fw['slope']:.3g}. "
                f"{hp['n_left_out']} points have no half-power point below resonance.",
                pts + "; gain scanned at 231 frequencies from 0.2 to 2.5 f_r, crossings "
                "interpolated linearly"))
    # Which loss factor reproduces the paper's fit best (distance in units of its CIs).
    dist = {row["loss"]: math.hypot((row["slope"] - c1) / c1_ci, (row["intercept"] - c2) / c2_ci)
            for row in q_fit if row["slope"] is not None and math.isfinite(row["slope"])}
    best = min(dist, key=dist.get) if dist else float("nan")
    row = next((r for r in q_fit if r["loss"] == best), None)
    detail = ""
    if row is not None:
        s_in = row["slope_ci95"][0] <= c1 + c1_ci and row["slope_ci95"][1] >= c1 - c1_ci
        i_in = (row["intercept_ci95"][0] <= c2 + c2_ci
                and row["intercept_ci95"][1] >= c2 - c2_ci)
        detail = (f" At gamma = {best:g} the slope {row['slope']:.3g} "
                  f"{'overlaps' if s_in else 'misses'} the paper's interval and the intercept "
                  f"{row['intercept']:.3g} {'overlaps' if i_in else 'misses'} it. The undamped "
                  "equations the paper's simulations are 'based off' give a slope "
                  f"{q_fit[0]['slope']:.3g} at gamma = {q_fit[0]['loss']:g}: the paper's fit "
                  "is not from undamped simulations; it is closest to gamma ~ "
                  f"{best:g}, and the paper's Q figure shows experiment.")
    entries.append(_entry(
        "plausible_loss", "the loss factor the paper's Q fit most plausibly came from",
        "not stated (simulations 'based off' the undamped equations)", best,
        {f"{k:g}": v for k, v in dist.items()}, "not comparable",
        "Distance of the engine's (c1, c2) from the paper's, in units of the paper's 95% "
        "half-widths, for each simulated loss factor (difference column); the smallest is "
        "the engine value." + detail, pts))
    return entries, q_fit, k_fit


def _resonance_entries(ds):
    fr = ds.resonant_frequency
    fn = ds.natural_frequency
    low = fr.isel(motor_amplitude=0)
    entries = []
    for loss in ds.loss.values:
        ratio = (low.sel(loss=loss) / fn.sel(loss=loss).isel(motor_amplitude=0)).values
        worst = float(np.nanmax(np.abs(ratio - 1)))
        entries.append(_entry(
            f"low_amplitude_resonance[loss={loss:g}]",
            f"resonant frequency at {float(ds.motor_amplitude[0]):g} deg over natural "
            f"frequency, loss factor {loss:g}",
            "extremely good agreement (experiment, no number)",
            dict(min=float(np.nanmin(ratio)), max=float(np.nanmax(ratio))),
            dict(max_relative=worst), "agrees" if worst < 0.05 else "differs",
            "Drag scales with amplitude, so at the lowest motor amplitude N is largest and the "
            "peak sits near f_n; the remaining shift is Bennett's (1 + 4/N^2)^(-1/4) and, with "
            "gamma > 0, the loss factor. Criterion: within 5%.",
            f"exact resonance of {_systems(ds)} at {float(ds.motor_amplitude[0]):g} deg"))
    f_poly = ds.polyfit_frequency.values
    loss = float(ds.polyfit_loss)
    exact = ds.resonant_frequency.sel(loss=loss).values
    g_exact = ds.peak_gain.sel(loss=loss).values
    d = f_poly - exact
    dg = ds.polyfit_gain.values / g_exact - 1
    grid = np.asarray(ds.attrs["paper_frequencies"], dtype=float)
    step = float(np.diff(grid)[0])
    worst = float(np.nanmax(np.abs(d)))
    outside = (exact < grid[0]) | (exact > grid[-1])
    inside = np.where(outside, np.nan, np.abs(d))
    systems = sorted({(float(ds.inertia[i]), float(ds.stiffness[j]))
                      for i, j, _ in zip(*np.nonzero(outside))})
    entries.append(_entry(
        "polyfit_vs_exact", "the paper's resonance estimator against the exact maximiser (Hz)",
        "5th-order polynomial through the 12 samples nearest the sampled peak",
        dict(mean_difference=float(np.nanmean(d)), max_abs_difference=worst,
             max_abs_difference_inside_grid=float(np.nanmax(inside)),
             peak_gain_max_relative=float(np.nanmax(np.abs(dg))),
             curves_with_resonance_outside_grid=int(outside.sum())),
        dict(mean=float(np.nanmean(d)), max_abs=worst),
        "agrees" if worst < step / 2 else "differs",
        f"Polyfit minus exact resonant frequency. 12 samples span {11 * step:g} Hz, far more "
        "than a sharp peak's half-maximum width, so the polynomial cannot follow the peak: its "
        "maximum is pulled toward the bulk of the samples, and the peak gain is misjudged "
        f"by up to {100 * float(np.nanmax(np.abs(dg))):.0f}%. "
        + (f"{int(outside.sum())} curves (systems I, k = "
           + "; ".join(f"{a * 1e3:g}e-3, {b:g}" for a, b in systems)
           + f") resonate outside the grid's {grid[0]:g} ... {grid[-1]:g} Hz, where the "
           "estimator can only return a grid edge. " if outside.any() else "")
        + f"Criterion: within half the {step:g} Hz grid step.",
        f"steady states of {_systems(ds)} x {_amplitudes(ds)} on the 0.5 ... 3.9 Hz grid in "
        f"{step:g} Hz steps, loss factor {loss:g}; against the exact resonance of the same"))
    return entries


def _series_entries(ds):
    check = ds.check_efficiency.values
    n = ds.check_n.values
    eta0 = [dict(weis_fogh=float(a), reduced_stiffness=float(b), efficiency=float(c))
            for a, b, c in zip(n, ds.check_reduced_stiffness.values, check)]
    worst = float(np.nanmax(np.abs(check - 1)))
    entries = [_entry(
        "eta_on_bennett_gamma0", "series efficiency on Bennett's curve, gamma = 0",
        PAPER["eta_on_bennett_gamma0"], {f"N={a:g}": float(c) for a, c in zip(n, check)},
        dict(max_abs=worst), "agrees" if worst < 1e-3 else "differs",
        "The paper finds eta = 1 'along the series resonance curve' (Bennett's). Exactly, "
        "eta = 1 only at the touch point K*(N) (entry gamma0_touch); Bennett's curve lies "
        "off it at small N, so eta < 1 there. Criterion: within 1e-3.",
        f"non-dimensional series points N = {', '.join(f'{v:g}' for v in n)}, "
        "K_hat = sqrt(1 + 4/N^2), gamma = 0")]
    eff = ds.curve_efficiency
    pos = eff.sel(curve_loss=eff.curve_loss > 0)
    diffs = np.diff(pos.values, axis=1)
    worst_inc = float(np.nanmax(diffs))
    all_dec = bool(np.all(diffs[np.isfinite(diffs)] < 0))
    nc = ds.curve_n.values
    entries.append(_entry(
        "eta_decreasing_in_n", "series efficiency decreases with N on the resonance curve, "
        "gamma > 0", "monotonic decrease", dict(all_decreasing=all_dec,
                                                worst_increase=worst_inc),
        dict(worst_increase=worst_inc), "agrees" if all_dec else "differs",
        "Checked point by point: the largest step of eta from one N to the next, over every "
        "gamma > 0 (negative: decreasing everywhere).",
        f"non-dimensional series points on K_hat = sqrt(1 + 4/N^2), {nc.size} N from "
        f"{nc[0]:g} to {nc[-1]:g} (geometric) x gamma = "
        f"{', '.join(f'{v:g}' for v in pos.curve_loss.values)}"))
    ssd = ds.curve_ssd.values
    gap = (eff - ds.curve_parallel).isel(curve_loss=-1).values
    where = "above" if np.nanmean(gap) > 0 else "below"
    entries.append(_entry(
        "series_vs_parallel_ssd", "sum of squared differences, series on Bennett's curve vs "
        "the parallel closed form", "grows with gamma (figure, no number)",
        {f"gamma={g:g}": float(v) for g, v in zip(ds.curve_loss.values, ssd)},
        None, "agrees" if bool(np.all(np.diff(ssd[1:]) > 0)) else "differs",
        f"On Bennett's curve the series efficiency lies {where} 1 / (1 + (3 pi/8) gamma N) "
        f"(by {np.nanmean(np.abs(gap)):.3g} on average at gamma = "
        f"{float(ds.curve_loss[-1]):g}); the gap grows with gamma. Verdict on the trend "
        "(increasing in gamma for gamma > 0).",
        f"the same {nc.size} N x {ds.curve_loss.size} gamma points"))
    if "gradient_reduced_stiffness" in ds:
        gk = ds.gradient_reduced_stiffness
        gn = ds.gradient_n.values
        off = gk.values - np.asarray(bennett_reduced_stiffness(gn))[None, :]
        conv = ds.gradient_converged.values.astype(bool)
        per = {f"gamma={g:g}": dict(converged=f"{int(c.sum())}/{c.size}",
                                    max_abs_offset=float(np.nanmax(np.abs(o)))
                                    if np.isfinite(o).any() else None)
               for g, c, o in zip(ds.gradient_loss.values, conv, off)}
        worst = float(np.nanmax(np.abs(off))) if np.isfinite(off).any() else float("nan")
        entries.append(_entry(
            "minimum_gradient", "the curve of minimum |grad eta| against Bennett's curve, "
            "gamma > 0", "differs from the undamped resonance curve (dashed guides drawn by "
            "eye, no numbers)", per, dict(max_abs_offset=worst),
            "agrees" if worst > 0.05 else "differs",
            "The K_hat minimising |grad eta| over (N, K_hat), from exact second derivatives, "
            "lies off Bennett's curve as the paper's guides suggest (criterion: off by more "
            "than 0.05 somewhere). Where no minimum lies inside K_hat in [0.2, 5] the search "
            "reports no convergence and the curve has a gap.",
            f"{gn.size} N from {gn[0]:g} to {gn[-1]:g} (geometric) x gamma = "
            f"{', '.join(f'{v:g}' for v in ds.gradient_loss.values)}"))
    return entries, eta0, dict(loss=[float(v) for v in pos.curve_loss.values],
                               all_decreasing=all_dec, worst_increase=worst_inc)


def _parallel_entry(ds):
    d = ds.engine_efficiency.values - ds.engine_closed_form.values
    worst = float(np.nanmax(np.abs(d)))
    return _entry(
        "parallel_efficiency", "parallel efficiency at K_hat = 1 against 1/(1 + (3 pi/8) gamma N)",
        "closed form (sinusoidal wing motion)", dict(max_abs_difference=worst),
        dict(max_abs=worst), "agrees" if worst < 0.02 else "differs",
        "The closed form assumes sinusoidal motion; the exact orbit has harmonics from the "
        "quadratic drag, so the two differ slightly, most at small N. Criterion: 0.02.",
        f"non-dimensional parallel points N = {', '.join(f'{v:g}' for v in ds.weis_fogh.values)}"
        f" x gamma = {', '.join(f'{v:g}' for v in ds.loss.values)}, K_hat = 1")


def _insect_entries(ds, q_ds):
    fits = {float(loss): linear_fit(q_ds.weis_fogh.sel(loss=loss).values,
                                    q_ds.quality_factor.sel(loss=loss).values)
            for loss in q_ds.loss.values}
    # The reference is the loss factor of the package's paper sweeps (not chosen to match).
    ref = MAP_LOSS if MAP_LOSS in fits else min(fits)
    out, entries = {}, []
    for name, n in zip(ds.flyer.values, ds.weis_fogh.values):
        name = str(name)
        by_loss = {f"{g:g}": f["slope"] * n + f["intercept"] for g, f in fits.items()}
        q_eng = fits[ref]["slope"] * n + fits[ref]["intercept"]
        q_pap = PAPER["insects_q"].get(name, float("nan"))
        out[name] = dict(weis_fogh=float(n), q_engine=q_eng, q_paper=q_pap,
                         q_paper_formula=QUALITY_FIT_C1 * n + QUALITY_FIT_C2,
                         q_engine_by_loss=by_loss)
        entries.append(_entry(
            f"insects[{name}]", f"predicted Q of the {name.replace('_', ' ')} (N = {n:g})",
            q_pap, dict(q=q_eng, by_loss=by_loss), q_eng - q_pap,
            "agrees" if abs(q_eng - q_pap) < 0.1 else "differs",
            f"Engine: its own fit at gamma = {ref:g} evaluated at N = {n:g}; paper: its text "
            f"(its formula gives {QUALITY_FIT_C1 * n + QUALITY_FIT_C2:.3f}); against the "
            f"formula, {(fits[ref]['slope'] - QUALITY_FIT_C1) * n:+.3f} comes from the slopes "
            f"and {fits[ref]['intercept'] - QUALITY_FIT_C2:+.3f} from the intercepts. "
            "Criterion: within 0.1.",
            "the q_fit points"))
    return entries, out


def _touch_entry(ds):
    n = ds.weis_fogh.values
    ks, kb, kg = ds.k_star.values, ds.k_bennett.values, ds.k_gain_max.values
    eta = ds.efficiency_at_k_star.values
    om = ds.one_minus_efficiency.values
    off = ds.offset.values
    # Exponent of 1 - eta against |K - K*| on both sides, fitted where 1 - eta is well above
    # the efficiency's accuracy (1e-9) and small (1e-3: the touch's local regime).
    expo = []
    for i in range(n.size):
        for s in range(2):
            y = om[i, s]
            ok = (y > 1e-8) & (y < 1e-3)
            if ok.sum() >= 3:
                expo.append(np.polyfit(np.log(off[ok]), np.log(y[ok]), 1)[0])
    user = ds.user_efficiency.values
    user_k = ds.user_k.values
    at_one = int(np.sum(1 - user < 1e-9))
    band6 = user_k[1 - user < 1e-6]
    finding = dict(
        weis_fogh=n.tolist(), k_star=ks.tolist(), k_gain_max=kg.tolist(),
        k_bennett=kb.tolist(), one_minus_efficiency_at_k_star=(1 - eta).tolist(),
        exponent_min=float(np.min(expo)) if expo else None,
        exponent_max=float(np.max(expo)) if expo else None,
        user_scan=dict(weis_fogh=float(ds.attrs["user_scan_weis_fogh"]),
                       k_range=[float(user_k[0]), float(user_k[-1])], points=int(user_k.size),
                       points_within_1e9=at_one,
                       width_within_1e6=float(np.ptp(band6)) if band6.size else 0.0))
    e = _entry(
        "gamma0_touch", "where the gamma = 0 series efficiency equals 1",
        "README: 'eta = 1 on a whole band of K_hat'; paper: 'eta = 1 along the resonance curve'",
        dict(k_star={f"N={a:g}": float(b) for a, b in zip(n, ks)},
             one_minus_eta_at_k_star=float(np.nanmax(1 - eta)),
             exponent=[finding["exponent_min"], finding["exponent_max"]]),
        dict(k_star_minus_bennett={f"N={a:g}": float(b - c) for a, b, c in zip(n, ks, kb)},
             k_star_minus_gain_max={f"N={a:g}": float(b - c) for a, b, c in zip(n, ks, kg)}),
        "differs",
        "eta = 1 exactly only at one K* per N: the root of the spring torque at the motor "
        "reversal (the negative lobe of the motor power vanishes only there); there "
        f"|1 - eta| <= {float(np.nanmax(np.abs(1 - eta))):.1g}, the engine's accuracy. "
        "On both sides "
        f"1 - eta grows as |K - K*|^p with p = {_g(finding['exponent_min'], 3)} ... "
        f"{_g(finding['exponent_max'], 3)} (a cubic touch), which is why a grid looks flat: on "
        f"the N = {finding['user_scan']['weis_fogh']:g}, {user_k.size}-point scan "
        f"{at_one} point(s) reach 1 - 1e-9 and 1 - eta < 1e-6 over a width of "
        f"{finding['user_scan']['width_within_1e6']:.3g} in K_hat. K* lies next to the gain "
        "maximiser, not on Bennett's curve at small N.",
        f"non-dimensional series points, gamma = 0: a scan of K_hat at N = "
        f"{', '.join(f'{v:g}' for v in n)}, bisection on the spring torque at the motor "
        f"reversal, {off.size} offsets {off[0]:g} ... {off[-1]:g} on each side")
    return e, finding


# --------------------------------------------------------------------------------------------


def build_report(out):
    """Build `out/REPORT.md` and `out/report.json` from the netCDF files in `out`.

    **Returns:** `[REPORT.md, report.json]` paths.
    """
    out = Path(out)
    entries, missing = [], []
    phys_entries, phys = _physics_entries()
    entries += phys_entries
    result = dict(phys)
    result.update(q_fit=None, k_hat_vs_bennett=None, eta_on_bennett_gamma0=None,
                  eta_decreasing_in_n=None, insects=None, gamma0_touch=None)
    quick = set()

    def load(name):
        ds = read_data(out, name)
        if ds is None:
            missing.append(name)
        elif ds.attrs.get("quick"):
            quick.add(name)
        return ds

    q = load("quality_factor")
    if q is not None:
        e, result["q_fit"], result["k_hat_vs_bennett"] = _q_entries(q)
        entries += e
    r = load("resonance_vs_natural")
    if r is not None:
        entries += _resonance_entries(r)
    s = load("series_efficiency_maps")
    if s is not None:
        e, result["eta_on_bennett_gamma0"], result["eta_decreasing_in_n"] = _series_entries(s)
        entries += e
    p = load("parallel_efficiency")
    if p is not None:
        entries.append(_parallel_entry(p))
    ins = load("insects")
    if ins is not None and q is not None:
        e, result["insects"] = _insect_entries(ins, q)
        entries += e
    t = load("efficiency_touch")
    if t is not None:
        e, result["gamma0_touch"] = _touch_entry(t)
        entries.append(e)
    result["entries"] = entries
    result["missing"] = missing
    result["quick"] = sorted(quick)
    result["verdict_counts"] = {v: sum(e["verdict"] == v for e in entries) for v in VERDICTS}
    result = _clean(result)
    json_path = out / "report.json"
    json_path.write_text(json.dumps(result, indent=2))
    md_path = out / "REPORT.md"
    md_path.write_text(_markdown(result))
    return [md_path, json_path]


def _cell(x):
    if isinstance(x, dict):
        return "; ".join(f"{k} {_cell(v)}" for k, v in x.items())
    if isinstance(x, str):
        return x
    return _g(x)


def _markdown(result):
    lines = [
        "# Does the engine reproduce the paper?",
        "",
        "Generated by `springwing figures` from the netCDF files beside this report: each "
        "entry sets the value stated in Lynch, Gau, Sponberg and Gravish, *Dimensional "
        "analysis of spring-wing systems reveals performance metrics for resonant "
        "flapping-wing flight*, J. R. Soc. Interface (2021), beside the value springwing-jax "
        "computes, with a verdict (`agrees`, `differs`, `not comparable`: the paper's number "
        "is of another kind, e.g. experimental, or not a number) and why. Nothing is tuned "
        "to the paper.",
        "",
        "Verdicts: " + ", ".join(f"{v} {n}" for v, n in result["verdict_counts"].items()) + ".",
        "",
    ]
    if result["quick"]:
        lines += [f"**Quick run** (small grids) for: {', '.join(result['quick'])}; the "
                  "numbers are not the paper-grid ones.", ""]
    if result["missing"]:
        lines += [f"Not computed in this folder: {', '.join(result['missing'])}.", ""]
    for e in result["entries"]:
        lines += [
            f"## {e['key']}: {e['quantity']}",
            "",
            "| paper | engine | difference | verdict |",
            "|---|---|---|---|",
            f"| {_cell(e['paper'])} | {_cell(e['engine'])} | {_cell(e['difference'])} | "
            f"**{e['verdict']}** |",
            "",
            e["why"],
            "",
            f"*Points:* {e['points']}.",
            "",
        ]
    return "\n".join(lines)
