"""Engine vs baselines vs reference on one workload's points (shared by W1 and W2).

Every method is timed in this process and its accuracy is measured against the same reference
points, so each row of the table carries its speed, its accuracy and the engine's speed-up over it.
"""

import time

import numpy as np

from . import _baselines as B
from ._harness import compile_jit, max_or_none, rel_err, row, time_warm
from ._problems import point_list, take

SCIPY_METHODS = ("DOP853", "RK45")
FIXED_SCIPY_PERIODS = 60


def _errors(values, refs):
    g = rel_err(values["gain"], [r["gain"] for r in refs])
    e = rel_err(values["efficiency"], [r["efficiency"] for r in refs])
    return g, e


def compare(ctx, workload, *, series_fields, engine, engine_seconds, n_engine, ref_idx,
            hard_idx, scipy_idx, diffrax_idx):
    """Rows and details for one workload.

    **Arguments:**

    - `series_fields`: dimensional series fields (dict of 1-D arrays) of every point the
      baselines and the reference may use, indexed like `engine` (the engine's gain/efficiency).
    - `engine`: dict of arrays `gain`, `efficiency` (the engine's results at those points).
    - `engine_seconds`, `n_engine`: the engine's warm time for its whole batch of `n_engine`.
    - `ref_idx`: indices of the random reference points; `hard_idx`: lightly damped points.
    - `scipy_idx`: the random points the scipy loop is timed on (a subset of `ref_idx`).
    - `diffrax_idx`: the batch of points naive diffrax is timed on (contains `ref_idx`, `hard_idx`).
    """
    rows, details = [], {}
    acc_idx = list(ref_idx) + list(hard_idx)
    ctx.log(f"{workload}: reference at {len(acc_idx)} points "
            f"({len(hard_idx)} lightly damped) ...")
    t_ref = time.perf_counter()
    refs = ctx.references.many(point_list(take(series_fields, acc_idx)))
    t_ref = time.perf_counter() - t_ref
    ref_of = dict(zip(acc_idx, refs))
    details["reference"] = dict(
        points=len(acc_idx),
        max_energy_residual=max(abs(r["energy_residual"]) for r in refs),
        max_repeat_change=max(r["repeat_change"] for r in refs),
        methods=sorted({r["method"] for r in refs}),
        max_periods_to_1e9=max(r["periods_to_1e9"] for r in refs),
        seconds=t_ref,
    )

    eng_g, eng_e = _errors(take(engine, acc_idx), refs)
    engine_rate = n_engine / engine_seconds
    rows.append(row(workload, "engine (jit(vmap(solve_point)), steps=16)", points=n_engine,
                    seconds=engine_seconds, max_err_gain=max_or_none(eng_g),
                    max_err_eff=max_or_none(eng_e), ratio=1.0, accuracy_points=len(acc_idx)))
    per_point = {i: dict(engine=(float(g), float(e))) for i, g, e in zip(acc_idx, eng_g, eng_e)}

    # Naive diffrax: one compile for the batch shape, warm median.
    ctx.log(f"{workload}: naive diffrax on {len(diffrax_idx)} points ...")
    args = B.as_args(take(series_fields, diffrax_idx))
    compiled, ctime = compile_jit(B.naive_diffrax, args)
    out, timing = time_warm(compiled, args, repeats=max(1, min(ctx.repeats, 3)))
    out = {k: np.asarray(v) for k, v in out.items()}
    pos = {int(i): j for j, i in enumerate(diffrax_idx)}
    dvals = {k: out[k][[pos[i] for i in acc_idx]] for k in ("gain", "efficiency")}
    d_g, d_e = _errors(dvals, refs)
    rate = len(diffrax_idx) / timing["median_s"]
    rows.append(row(
        workload, f"naive diffrax (Tsit5+PID rtol {B.DIFFRAX_RTOL:g}, {B.DIFFRAX_PERIODS} cycles)",
        points=len(diffrax_idx), seconds=timing["median_s"], max_err_gain=max_or_none(d_g),
        max_err_eff=max_or_none(d_e), ratio=engine_rate / rate, accuracy_points=len(acc_idx),
        compile_s=ctime["total_s"], cores_busy=timing["cores_busy"],
        mean_steps=float(np.mean(out["steps"])), max_steps=int(np.max(out["steps"]))))
    for i, g, e in zip(acc_idx, d_g, d_e):
        per_point[i]["naive_diffrax"] = (float(g), float(e))

    # scipy loop, settle until periodic: timed on random points; lightly damped ones (DOP853)
    # are reported separately, since their cost is not typical of the grid.
    for method in SCIPY_METHODS:
        idx = list(scipy_idx) + (list(hard_idx) if method == "DOP853" else [])
        ctx.log(f"{workload}: scipy {method} settle loop on {len(idx)} points ...")
        res = {}
        for i in idx:
            res[i] = B.scipy_loop(take_point(series_fields, i), method)
        t_rand = sum(res[i]["seconds"] for i in scipy_idx)
        vals = {k: np.array([res[i][k] for i in idx]) for k in ("gain", "efficiency")}
        s_g, s_e = _errors(vals, [ref_of[i] for i in idx])
        rows.append(row(
            workload, f"scipy {method} loop (rtol {B.SCIPY_RTOL:g}, settle to "
                      f"{B.SCIPY_SETTLE_TOL:g})",
            points=len(scipy_idx), seconds=t_rand, max_err_gain=max_or_none(s_g),
            max_err_eff=max_or_none(s_e), ratio=engine_rate / (len(scipy_idx) / t_rand),
            accuracy_points=len(idx),
            mean_periods=float(np.mean([res[i]["periods"] for i in scipy_idx])),
            not_settled=int(sum(not res[i]["settled"] for i in idx))))
        for i, g, e in zip(idx, s_g, s_e):
            per_point[i][f"scipy_{method}"] = (float(g), float(e))
            per_point[i][f"scipy_{method}_periods"] = res[i]["periods"]
            per_point[i][f"scipy_{method}_seconds"] = res[i]["seconds"]

    # Fixed-cycle scipy (60 periods from rest): where a fixed settle is wrong.
    ctx.log(f"{workload}: scipy DOP853 fixed {FIXED_SCIPY_PERIODS} cycles on "
            f"{len(acc_idx)} points ...")
    res = {i: B.scipy_loop(take_point(series_fields, i), "DOP853",
                           fixed_periods=FIXED_SCIPY_PERIODS) for i in acc_idx}
    t_fixed = sum(res[i]["seconds"] for i in acc_idx)
    vals = {k: np.array([res[i][k] for i in acc_idx]) for k in ("gain", "efficiency")}
    f_g, f_e = _errors(vals, refs)
    rows.append(row(
        workload, f"scipy DOP853 fixed {FIXED_SCIPY_PERIODS} cycles (rtol {B.SCIPY_RTOL:g})",
        points=len(acc_idx), seconds=t_fixed, max_err_gain=max_or_none(f_g),
        max_err_eff=max_or_none(f_e), ratio=engine_rate / (len(acc_idx) / t_fixed),
        accuracy_points=len(acc_idx),
        note="timed on the reference points, lightly damped ones included"))
    for i, g, e in zip(acc_idx, f_g, f_e):
        per_point[i]["scipy_DOP853_fixed60"] = (float(g), float(e))

    # Per-point table of the lightly damped points, and the random points' worst errors.
    hard = []
    for i in hard_idx:
        p = take_point(series_fields, i)
        hard.append(dict(index=int(i), params=p, reference=_ref_summary(ref_of[i]),
                         rel_err_gain_efficiency=per_point[i]))
    details["hard_points"] = hard
    details["points"] = [
        dict(index=int(i), kind="hard" if i in hard_idx else "random",
             periods_to_1e9=ref_of[i]["periods_to_1e9"], rel_err=per_point[i])
        for i in acc_idx]
    details["random_points"] = dict(
        indices=[int(i) for i in ref_idx],
        worst={m: [max(per_point[i][m][0] for i in ref_idx if m in per_point[i]),
                   max(per_point[i][m][1] for i in ref_idx if m in per_point[i])]
               for m in ("engine", "naive_diffrax", "scipy_DOP853_fixed60")})
    return rows, details


def take_point(fields, i):
    return {k: float(np.asarray(v)[i]) for k, v in fields.items()}


def _ref_summary(r):
    return {k: r[k] for k in ("gain", "efficiency", "method", "newton_iters", "settle_periods",
                              "repeat_change", "energy_residual", "contraction",
                              "periods_to_1e9")}
