"""W2: the non-dimensional series efficiency map, 1e5 points: `N` geometric in [0.5, 10] (50),
`K_hat` in [0.3, 3] (100), `gamma` in [0, 0.5] (20, gamma = 0 included). Every point includes the
unit-wing-amplitude root solve for the forcing amplitude `A` (`NondimensionalSeries`).
(`--quick`: 8 x 8 x 8 = 512 points.) The engine is `jax.jit(jax.vmap(solve_point),
compiler_options=springwing_jax._integrate.compiler_options())`: on a CPU, 512-bit vectors
(results bitwise the same as without; W2R times both).

The baselines solve the FORWARD problem at the motor amplitude `A` the engine found (a drive
given, wing amplitude emergent): the cost of the spec's root-free scaling, and the reference and
baselines then check `gain = 1 / A` and the efficiency. A baseline that also did the root solve
would cost several forward solves per point, so the engine's speed-ups here are lower bounds.

Targets: >= 50,000 points/s warm, >= 1000x the scipy loop and >= 30x naive diffrax in the same
run, rel. error <= 1e-6; the FLOPs per point and the fraction of the machine's peak; the second
round's >= 200,000 points/s.
"""

import numpy as np

from . import _flops
from ._compare import compare
from ._harness import compile_jit, peak_flops, target, time_warm
from ._problems import (
    CONFIG,
    efficiency_map,
    map_hard_points,
    map_shape,
    nondimensional_as_series,
    nondimensional_model,
    solve_batch_tuned,
)

NAME = "W2"
N_REFERENCE = 24
N_SCIPY = 8
DIFFRAX_BATCH = 1944  # the W1 grid's size: naive diffrax compiles once for both workloads


def run(ctx, diffrax_batch=None):
    shape = map_shape(ctx.quick)
    fields = efficiency_map(shape)
    n = len(fields["weis_fogh"])
    ctx.log(f"W2: engine on the efficiency map, {n} points: compiling ...")
    model = nondimensional_model(fields)
    compiled, ctime = compile_jit(solve_batch_tuned, model)
    result, timing = time_warm(compiled, model, repeats=ctx.repeats)
    forcing = np.asarray(result.forcing_amplitude)
    engine = dict(gain=np.asarray(result.gain), efficiency=np.asarray(result.efficiency))
    converged = np.asarray(result.converged)
    newton = np.asarray(result.iterations)
    rate = n / timing["median_s"]
    ctx.log(f"W2: engine {rate:,.0f} points/s; {int(converged.sum())}/{n} converged")

    series_fields = nondimensional_as_series(fields, forcing)
    rng = np.random.default_rng(2)
    hard = map_hard_points(shape)
    if ctx.quick:
        hard = hard[:1]
    ok = np.flatnonzero(converged)
    pool = np.setdiff1d(ok, hard)
    n_ref, n_scipy = (3, 2) if ctx.quick else (N_REFERENCE, N_SCIPY)
    ref_idx = [int(i) for i in rng.choice(pool, n_ref, replace=False)]
    batch = diffrax_batch or (216 if ctx.quick else DIFFRAX_BATCH)
    rest = rng.choice(np.setdiff1d(pool, ref_idx), batch - len(ref_idx) - len(hard),
                      replace=False)
    diffrax_idx = np.concatenate([ref_idx, hard, rest]).astype(int)
    rows, details = compare(
        ctx, NAME, series_fields=series_fields, engine=engine,
        engine_seconds=timing["median_s"], n_engine=n, ref_idx=ref_idx, hard_idx=hard,
        scipy_idx=ref_idx[:n_scipy], diffrax_idx=diffrax_idx)
    rows[0].update(compile_s=ctime["total_s"], cores_busy=timing["cores_busy"],
                   converged=int(converged.sum()), times_s=timing["times_s"],
                   mean_newton=float(newton.mean()), max_newton=int(newton.max()))
    details["engine"] = dict(compile=ctime, timing=timing, converged=int(converged.sum()),
                             points=n, shape=list(shape))
    for h in details["hard_points"]:
        i = h["index"]
        h["nondimensional"] = dict(weis_fogh=float(fields["weis_fogh"][i]),
                                   reduced_stiffness=float(fields["reduced_stiffness"][i]),
                                   loss=float(fields["loss"][i]),
                                   forcing_amplitude=float(forcing[i]))

    ctx.log("W2: FLOPs per point from XLA cost analysis ...")
    peaks = peak_flops()
    flops = _flops.flops_per_point(model, newton.mean(), newton.max(), CONFIG,
                                   compiled=not ctx.quick)
    details["flops"] = _flops.summarise(flops, rate, peaks)
    details["flops"]["loop_counting_check"] = _flops.loop_counting_check()
    details["peak"] = peaks

    eng = rows[0]
    by = {r["method"]: r for r in rows}
    scipy_ratios = [r["speedup_of_engine"] for m, r in by.items()
                    if m.startswith("scipy") and "loop" in m]
    diffrax_ratio = next(r["speedup_of_engine"] for m, r in by.items() if "diffrax" in m)
    err = max(eng["max_rel_err_gain"], eng["max_rel_err_efficiency"])
    targets = [
        target("W2 engine warm throughput (points/s)", ">= 50,000", rate, rate >= 50_000),
        target("W2 engine warm throughput, round 2 (points/s)", ">= 200,000", rate,
               rate >= 200_000, note="benchmarks/README.md, W2R: what bounds it"),
        target("W2 speed-up over the scipy loop (fastest scipy method)", ">= 1000x",
               min(scipy_ratios), min(scipy_ratios) >= 1000),
        target("W2 speed-up over naive diffrax", ">= 30x", diffrax_ratio, diffrax_ratio >= 30),
        target("W2 engine max rel err (gain, efficiency)", "<= 1e-6", err, err <= 1e-6),
    ]
    return dict(rows=rows, details=details, targets=targets)
