"""W5: beyond the steady state. Three measurements, each against its baseline in this run:

1. Transients per second: a vmapped batch of dimensional series transients (20 drive periods
   from rest, the motor amplitude stepped up 30% after 10 periods; Dopri8 + PID at rtol 1e-10,
   `jump_ts` at the step) against a scipy `solve_ivp(DOP853)` loop over the same schedule at
   the same tolerances; the two agree to the reported difference. Step counts (accepted and
   rejected) show what the drag's velocity reversals cost the error control.
2. The step-response analysis over 1e4 non-dimensional points (`N` in [1, 10], `K_hat` in
   [0.8, 2], `gamma = 0.1`) with the sweeps' fixed steps (the engine's Dopri8 scan), timed cold
   as a sweep runs it, compile included (and reported apart): target under a minute on the
   2-core machine; its per-period amplitudes and rise periods against the adaptive rtol-1e-10
   transient on 32 of the points.
3. diffrax on the hot path: the shooting solve (same start, same Broyden iterations) with its
   half-period flow by `diffrax.diffeqsolve` (fixed steps, `ForwardMode`; the implicit-function
   gradient by `RecursiveCheckpointAdjoint`, `w5_hot_path.py`) against the engine's `lax.scan`,
   on points of the W2 map: throughput, compile time, gradient / forward.
(`--quick`: small batches.)
"""

import time

import jax
import jax.numpy as jnp
import numpy as np

import springwing_jax as sw
from springwing_jax import dynamics as dy

from . import w5_hot_path as hp
from ._harness import compile_jit, row, target, time_warm
from ._problems import MAP_QUICK_SHAPE, MAP_SHAPE, efficiency_map, nondimensional_model

NAME = "W5"
PERIODS, STEP_AT = 20, 10
RATIO = 1.3


def _wings(n, seed=5):
    rng = np.random.default_rng(seed)
    return dict(
        inertia=rng.choice([7.0e-3, 11.5e-3, 23.0e-3], n),
        stiffness=rng.choice([0.163, 0.416, 0.632], n),
        drag=np.full(n, 1.07e-3), loss=np.full(n, 0.1),
        motor_amplitude=np.deg2rad(rng.uniform(10, 65, n)),
        frequency=rng.uniform(0.5, 3.0, n),
    )


def _batch_fn(config):
    def one(fields):
        model = sw.SeriesSpringWing(**fields)
        period = 1 / model.frequency
        drive = dy.AmplitudeStep(time=STEP_AT * period, amplitude=RATIO * model.motor_amplitude)
        ts = period * jnp.arange(PERIODS + 1.0)
        return dy.transient(model, ts, drive=drive, config=config)

    return jax.jit(jax.vmap(one))


def _scipy_one(f, rtol, atol):
    from scipy.integrate import solve_ivp

    i, k, g, gam, a, fr = (f[n] for n in ("inertia", "stiffness", "drag", "loss",
                                          "motor_amplitude", "frequency"))
    w = 2 * np.pi * fr
    t_step = STEP_AT / fr

    def rhs_for(amp):
        def rhs(t, y):
            ph, phd = amp * np.sin(w * t), amp * w * np.cos(w * t)
            torque = k * (ph - y[0]) + gam * k / w * (phd - y[1])
            return [y[1], (torque - g * abs(y[1]) * y[1]) / i]
        return rhs

    ts = np.arange(PERIODS + 1.0) / fr
    first = solve_ivp(rhs_for(a), (0, t_step), [0.0, 0.0], method="DOP853", rtol=rtol,
                      atol=atol, t_eval=ts[: STEP_AT + 1])
    second = solve_ivp(rhs_for(RATIO * a), (t_step, ts[-1]), first.y[:, -1], method="DOP853",
                       rtol=rtol, atol=atol, t_eval=ts[STEP_AT:])
    return np.concatenate([first.y[0], second.y[0][1:]]), first.nfev + second.nfev


def _transients(ctx, rows, targets, details):
    n = 16 if ctx.quick else 512
    n_scipy = 2 if ctx.quick else 8
    config = dy.TransientConfig()
    fields = {k: jnp.asarray(v) for k, v in _wings(n).items()}
    ctx.log(f"W5: {n} transients (vmap), compiling ...")
    compiled, ctime = compile_jit(_batch_fn(config), fields)
    out, timing = time_warm(compiled, fields, repeats=ctx.repeats)
    rate = n / timing["median_s"]
    steps = np.asarray(out.num_steps)
    rejected = np.asarray(out.num_rejected)
    ctx.log(f"W5: {rate:,.1f} transients/s; scipy loop on {n_scipy} ...")
    t0 = time.perf_counter()
    ref = []
    for j in range(n_scipy):
        ref.append(_scipy_one({k: float(v[j]) for k, v in fields.items()}, config.rtol,
                              config.atol)[0])
    scipy_s = (time.perf_counter() - t0) / n_scipy
    ours = np.asarray(out.wing_angle[:n_scipy])
    diff = float(np.max(np.abs(ours - np.array(ref)) / np.max(np.abs(ref))))
    ratio = scipy_s * rate
    rows.append(row(NAME, f"transients, vmap batch ({PERIODS} periods, amplitude step)",
                    points=n, seconds=timing["median_s"], ratio=ratio, compile_s=ctime["total_s"],
                    note=f"{rate:.1f}/s; {steps.mean() / PERIODS:.0f} steps/period, "
                         f"{rejected.sum() / (steps.sum() + rejected.sum()):.0%} rejected; "
                         f"vs scipy max diff {diff:.1e}"))
    rows.append(row(NAME, "transients, scipy DOP853 loop (same schedule)", points=n_scipy,
                    seconds=scipy_s * n_scipy))
    targets.append(target("W5 transients/s, vmap batch vs scipy loop", "> 1x", ratio, ratio > 1))
    details["transients"] = dict(compile=ctime, timing=timing, points=n, scipy_s_each=scipy_s,
                                 max_diff_vs_scipy=diff, mean_steps=float(steps.mean()),
                                 mean_rejected=float(rejected.mean()))


def _step_sweep(ctx, rows, targets, details):
    """The `step_response` sweep analysis's function (fixed steps, `SWEEP_TRANSIENT`, 40
    periods, 20% step) over 1e4 points, compile apart; accuracy against the adaptive rtol-1e-10
    transient on a subset of the same points."""
    from springwing_jax.dynamics._step import SWEEP_TRANSIENT
    from springwing_jax.sweep._analyses import STEP_RATIO

    n_n, n_k = (10, 4) if ctx.quick else (250, 40)
    N, K = np.meshgrid(np.geomspace(1, 10, n_n), np.linspace(0.8, 2.0, n_k), indexing="ij")
    model = sw.NondimensionalSeries(jnp.asarray(N.ravel()), jnp.asarray(K.ravel()),
                                    jnp.full(N.size, 0.1))

    def batch(config):
        return jax.jit(jax.vmap(lambda m: dy.step_response(m, amplitude_ratio=STEP_RATIO,
                                                           transient_config=config)))

    spp = SWEEP_TRANSIENT.steps_per_period
    ctx.log(f"W5: step-response sweep over {N.size} points ({spp} steps/period), compiling ...")
    t0 = time.perf_counter()
    compiled, ctime = compile_jit(batch(SWEEP_TRANSIENT), model)
    out = jax.block_until_ready(compiled(model))
    wall = time.perf_counter() - t0
    run_s = wall - ctime["total_s"]
    ok = int(np.asarray(out.converged).sum())
    # Accuracy: a spread of the same points against the adaptive transient.
    pick = np.linspace(0, N.size - 1, 8 if ctx.quick else 32).astype(int)
    sub = jax.tree.map(lambda x: x[pick], model)
    ctx.log(f"W5: adaptive reference on {pick.size} of them ...")
    ref = jax.block_until_ready(batch(dy.TransientConfig())(sub))
    amps = np.asarray(out.amplitudes)[pick]
    rel = float(np.nanmax(np.abs(amps / np.asarray(ref.amplitudes) - 1)))
    same = int(np.sum((np.asarray(out.rise_periods_90)[pick] == np.asarray(ref.rise_periods_90))
                      & (np.asarray(out.rise_periods_63)[pick] == np.asarray(ref.rise_periods_63))))
    rows.append(row(NAME, f"step-response sweep (N x K_hat, 40 periods, {spp} fixed "
                          "steps/period)", points=N.size, seconds=run_s,
                    compile_s=ctime["total_s"],
                    note=f"{ok}/{N.size} converged; compile {ctime['total_s']:.0f} s; vs "
                         f"adaptive on {pick.size}: amplitudes {rel:.1e} rel, rise periods "
                         f"equal at {same}/{pick.size}"))
    targets.append(target(f"W5 step-response sweep over {N.size} points incl. compile (s)",
                          "< 60", wall, wall < 60))
    details["step_sweep"] = dict(points=int(N.size), compile=ctime, run_s=run_s, wall_s=wall,
                                 converged=ok, steps_per_period=spp, accuracy_points=int(pick.size),
                                 max_rel_amplitude_vs_adaptive=rel, rise_periods_equal=same)


def _hot_path(ctx, rows, targets, details):
    shape = MAP_QUICK_SHAPE if ctx.quick else MAP_SHAPE
    fields = efficiency_map(shape)
    stride = 1 if ctx.quick else 50  # 2,000 of the 1e5 W2 points: diffeqsolve is slow
    model = nondimensional_model({k: v[::stride] for k, v in fields.items()})
    n = int(model.weis_fogh.shape[0])
    cfg = sw.SolverConfig()
    res = {}
    for label, fn in (("scan", hp.scan_shoot), ("diffeqsolve", hp.shoot)):
        fwd = jax.jit(jax.vmap(lambda m, fn=fn: fn(m.canonical(), cfg, True)))
        grad = jax.jit(jax.vmap(jax.grad(lambda m, fn=fn: hp.objective(fn, cfg, m))))
        ctx.log(f"W5: shooting with {label} on {n} W2 points, compiling ...")
        cf, ct_f = compile_jit(fwd, model)
        x, t_f = time_warm(cf, model, repeats=ctx.repeats)
        cg, ct_g = compile_jit(grad, model)
        g, t_g = time_warm(cg, model, repeats=ctx.repeats)
        res[label] = dict(x=np.asarray(x), g=np.asarray(g.weis_fogh), fwd=t_f, grad=t_g,
                          compile_fwd=ct_f, compile_grad=ct_g)
    scan, dfx_ = res["scan"], res["diffeqsolve"]
    agree = float(np.nanmax(np.abs(scan["x"] - dfx_["x"])))
    slow = dfx_["fwd"]["median_s"] / scan["fwd"]["median_s"]
    for label, r in res.items():
        gf = r["grad"]["median_s"] / r["fwd"]["median_s"]
        rows.append(row(NAME, f"shooting solve, {label} flow (W2 points)", points=n,
                        seconds=r["fwd"]["median_s"],
                        compile_s=r["compile_fwd"]["total_s"],
                        note=f"grad/fwd {gf:.2f}x; compile fwd {r['compile_fwd']['total_s']:.0f}"
                             f" s, grad {r['compile_grad']['total_s']:.0f} s"))
        r["grad_over_forward"] = gf
    targets.append(target("W5 diffeqsolve shooting time / scan (adopt if <= 1.25)", "<= 1.25",
                          slow, slow <= 1.25,
                          f"unknowns agree to {agree:.1e}; grad/fwd diffeqsolve "
                          f"{dfx_['grad_over_forward']:.2f}x, "
                          f"scan {scan['grad_over_forward']:.2f}x"))
    details["hot_path"] = {k: {kk: vv for kk, vv in v.items() if kk not in ("x", "g")}
                           for k, v in res.items()}
    details["hot_path"].update(points=n, diffeqsolve_over_scan=slow, unknowns_max_diff=agree)


def run(ctx):
    rows, targets, details = [], [], {}
    _transients(ctx, rows, targets, details)
    _step_sweep(ctx, rows, targets, details)
    _hot_path(ctx, rows, targets, details)
    return dict(rows=rows, targets=targets, details=details)
