"""W1: the paper's experimental grid, 9 dimensional series systems x 12 motor amplitudes x
18 frequencies = 1944 points (`--quick`: one system, 216 points).

Target: the whole grid in under 0.5 s warm, rel. error <= 1e-6 in gain and efficiency.
"""

import numpy as np

from ._compare import compare
from ._harness import compile_jit, target, time_warm
from ._problems import paper_grid, series_model, solve_batch, take

NAME = "W1"
N_REFERENCE = 24
N_SCIPY = 6
N_HARD = 3


def run(ctx):
    fields = paper_grid()
    if ctx.quick:
        fields = take(fields, np.arange(12 * 18))  # I = 7e-3, k = 0.163
    n = len(fields["inertia"])
    ctx.log(f"W1: engine on the paper grid, {n} points: compiling ...")
    model = series_model(fields)
    compiled, ctime = compile_jit(solve_batch, model)
    result, timing = time_warm(compiled, model, repeats=ctx.repeats)
    engine = dict(gain=np.asarray(result.gain), efficiency=np.asarray(result.efficiency))
    converged = int(np.sum(np.asarray(result.converged)))

    rng = np.random.default_rng(1)
    n_ref, n_scipy, n_hard = (3, 2, 1) if ctx.quick else (N_REFERENCE, N_SCIPY, N_HARD)
    # Slowest to settle on this grid (gamma = 0.1 everywhere): far above resonance, where the
    # wing barely moves, the drag does almost nothing and a transient decays only through the
    # structural loss, over thousands of periods. The lowest gains pick them out (the
    # reference's Floquet multipliers, reported per point, confirm it).
    hard = [int(i) for i in np.argsort(np.nan_to_num(engine["gain"], nan=np.inf))[:n_hard]]
    pool = np.setdiff1d(np.arange(n), hard)
    ref_idx = [int(i) for i in rng.choice(pool, n_ref, replace=False)]
    rows, details = compare(
        ctx, NAME, series_fields=fields, engine=engine, engine_seconds=timing["median_s"],
        n_engine=n, ref_idx=ref_idx, hard_idx=hard, scipy_idx=ref_idx[:n_scipy],
        diffrax_idx=np.arange(n))
    rows[0].update(compile_s=ctime["total_s"], cores_busy=timing["cores_busy"],
                   converged=converged, times_s=timing["times_s"],
                   mean_newton=float(np.mean(np.asarray(result.iterations))),
                   max_newton=int(np.max(np.asarray(result.iterations))))
    details["engine"] = dict(compile=ctime, timing=timing, converged=converged, points=n)
    eng = rows[0]
    err = max(eng["max_rel_err_gain"], eng["max_rel_err_efficiency"])
    targets = [
        target("W1 whole paper grid warm (s)", "< 0.5 (1944 points)", timing["median_s"],
               timing["median_s"] < 0.5 and n == 1944,
               "quick run: not the full grid" if ctx.quick else ""),
        target("W1 engine max rel err (gain, efficiency)", "<= 1e-6", err, err <= 1e-6),
    ]
    return dict(rows=rows, details=details, targets=targets)
