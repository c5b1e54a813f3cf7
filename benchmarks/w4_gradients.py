"""W4: cost of derivatives, compile time and cold start.

- `jax.grad` and `jax.jvp` of the dynamic efficiency with respect to the stiffness, per point,
  relative to the forward solve, each as `jit(vmap(...))` over a batch: non-dimensional series
  points (d eta / d K_hat; the W2 box) and the dimensional W1 grid (d eta / d k). The three
  are timed interleaved, round by round (at least `ROUNDS`), and each ratio to the forward
  solve is the median of the rounds' ratios: a host whose speed drifts shifts them alike. Their
  accuracy is checked against central finite differences of the engine's forward solve.
- Compile time of the point function (`solve_point` for one scalar point under `jax.jit`).
- Cold start of `springwing point` as a subprocess, twice, with a fresh temporary
  `SPRINGWING_CACHE_DIR`: the first run compiles (cold cache), the second loads the compilation
  from the persistent cache the CLI enables (warm cache).

Targets: gradient <= 3x forward; cold `springwing point` < 3 s with a warm cache.

Also, on the non-dimensional family: round 10's changes to the derivatives undone one at a
time (`UNDONE`), each `jax.grad` compiled beside the engine's and timed interleaved with it:
the shooting solve's derivative rule as round 9 had it (`round9_rule`: the Jacobian at the root
by `jax.jacfwd` of the residual, the parameters' tangent by `jax.jvp` through the integration,
which reverse mode transposes), and the rectified work's sensitivity sums carried as real
arrays instead of complex pairs (`real_sensitivity_sums`).
"""

import contextlib
import os
import subprocess
import sys
import time
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

import springwing_jax as sw
from springwing_jax import _rectified, _residual, _steady

from ._harness import compile_jit, max_or_none, row, target, time_interleaved, time_rounds
from ._problems import (
    CONFIG,
    batch_size,
    efficiency_map,
    nondimensional_model,
    paper_grid,
    series_model,
    solve_batch,
    take,
)

NAME = "W4"
BATCH = 4096
GPU_BATCH = 65536
QUICK_BATCH = 512  # = the W2 --quick map, so its forward solve is compiled already
FD_POINTS = 16
FD_STEP = 1e-5
UNDONE_ROUNDS = 7
ROUNDS = 9  # interleaved rounds of forward, grad and jvp (at least; `--repeats` more)


def _field(model):
    return "stiffness" if model.dimensional else "reduced_stiffness"


def _efficiency_of(model):
    name = _field(model)

    def eta(k):
        m = eqx.tree_at(lambda x: getattr(x, name), model, k)
        return sw.solve_point(m, CONFIG).efficiency

    return eta, getattr(model, name)


def gradient(model):
    eta, k = _efficiency_of(model)
    return jax.grad(eta)(k)


def tangent(model):
    eta, k = _efficiency_of(model)
    return jax.jvp(eta, (k,), (jnp.ones_like(k),))


def _with_field(model, values):
    name = _field(model)
    return eqx.tree_at(lambda x: getattr(x, name), model, jnp.asarray(values))


def _bench_family(ctx, label, model, n):
    # The forward solve is the workloads' `solve_batch` (all observables): for a batch shape
    # W1 or W2 already compiled, its compile time here is the in-memory cache's.
    fns = dict(forward=solve_batch, grad=jax.jit(jax.vmap(gradient)),
               jvp=jax.jit(jax.vmap(tangent)))
    compiled_fns, ctimes = {}, {}
    for name, fn in fns.items():
        ctx.log(f"W4: {label}: {name} over {n} points: compiling ...")
        compiled_fns[name], ctimes[name] = compile_jit(fn, model)
    # Interleaved, so that the ratios to the forward solve hold on a host whose speed drifts.
    timed = time_interleaved(compiled_fns, model, repeats=max(ctx.repeats, ROUNDS))
    out = {name: dict(value=timed[name][0], compile=ctimes[name], timing=timed[name][1])
           for name in fns}
    # Central finite differences of the forward solve (relative step), every point, reusing
    # the compiled forward function.
    k = np.asarray(getattr(model, _field(model)))
    up = np.asarray(compiled_fns["forward"](_with_field(model, k * (1 + FD_STEP))).efficiency)
    dn = np.asarray(compiled_fns["forward"](_with_field(model, k * (1 - FD_STEP))).efficiency)
    fd = (up - dn) / (2 * k * FD_STEP)
    g = np.asarray(out["grad"]["value"])
    t = np.asarray(out["jvp"]["value"][1])
    # Relative to the derivative's size, floored where it passes through zero.
    scale = np.maximum(np.abs(fd), 1e-2 * np.nanmax(np.abs(fd)))
    ok = np.isfinite(fd) & np.isfinite(g)
    return out, dict(
        fd_points=int(ok.sum()),
        non_finite_grad=int(np.sum(~np.isfinite(g))),
        grad_vs_fd=max_or_none(np.abs(g - fd)[ok] / scale[ok]),
        jvp_vs_fd=max_or_none(np.abs(t - fd)[ok] / scale[ok]),
        grad_vs_jvp=max_or_none((np.abs(g - t) / scale)[ok]),
        fd_step=FD_STEP,
    )


def _round9_rule(config, solve_drive, primals, tangents):
    """The shooting solve's derivative rule of round 9: `dx = -J^-1 dr`, `J` by `jax.jacfwd`
    of the residual at the root, `dr` by `jax.jvp` through the half period (its tangents
    instantiated: registered without symbolic zeros)."""
    (osc,), (dosc,) = primals, tangents
    x, aux = _steady._shoot(osc, config, solve_drive)
    jac = jax.jacfwd(lambda z: _residual.residual(osc, z, config.steps, solve_drive))(x)
    _, dr = jax.jvp(lambda o: _residual.residual(o, x, config.steps, solve_drive),
                    (osc,), (dosc,))
    dx = -_steady._small_inverse(jac) @ dr
    return (x, aux), (dx, jax.tree.map(_steady._zero_tangent, aux))


@contextlib.contextmanager
def round9_rule():
    """Trace (and so compile) under the round-9 rule; the engine's rule is restored after."""
    saved = _steady._shoot.jvp, _steady._shoot.symbolic_zeros
    _steady._shoot.defjvp(_round9_rule)
    try:
        yield
    finally:
        _steady._shoot.jvp, _steady._shoot.symbolic_zeros = saved


@contextlib.contextmanager
def real_sensitivity_sums():
    """Trace with the rectified work's sensitivity sums carried as real arrays (round 9), not
    in complex pairs."""
    saved = _rectified._pack, _rectified._unpack
    _rectified._pack, _rectified._unpack = tuple, lambda z, n: tuple(z)[:n]
    try:
        yield
    finally:
        _rectified._pack, _rectified._unpack = saved


# Round 10's changes to the derivatives, each undone: `(name, context to trace under)`.
UNDONE = (
    ("round 9's derivative rule of the shooting solve", round9_rule),
    ("the rectified work's sensitivity sums as real arrays", real_sensitivity_sums),
)


def _undone(ctx, model, n):
    """The engine's `jax.grad` against each of `UNDONE`, compiled in this process and timed
    interleaved with it: `variant / engine` per round (what the change bought)."""
    ctx.log(f"W4: round 10's changes undone, {n} points: compiling ...")
    fns = [compile_jit(jax.jit(jax.vmap(gradient)), model)[0]]
    for _, undone in UNDONE:
        with undone():  # a new function object: traced under the change undone
            fns.append(compile_jit(jax.jit(jax.vmap(lambda m: gradient(m))), model)[0])
    values = [np.asarray(jax.block_until_ready(f(model))) for f in fns]
    rounds = ctx.repeats if ctx.quick else UNDONE_ROUNDS
    timed = time_rounds(dict(enumerate(fns)), {i: (model,) for i in range(len(fns))}, rounds)
    times = [[w for w, _ in timed[i]] for i in range(len(fns))]
    scale = np.maximum(np.abs(values[0]), 1e-2 * np.nanmax(np.abs(values[0])))
    out = {}
    for (name, _), v, t in zip(UNDONE, values[1:], times[1:]):
        ratios = np.array(t) / np.array(times[0])
        ok = np.isfinite(values[0]) & np.isfinite(v)
        out[name] = d = dict(rounds=rounds, ratio_median=float(np.median(ratios)),
                             ratio_min=float(np.min(ratios)), ratio_max=float(np.max(ratios)),
                             max_rel_diff=max_or_none(np.abs(v - values[0])[ok] / scale[ok]))
        ctx.log(f"W4: {name}: its grad x{d['ratio_median']:.2f} the engine's "
                f"[{d['ratio_min']:.2f}-{d['ratio_max']:.2f}], diff {d['max_rel_diff']:.1e}")
    return out


def _point_compile_time():
    m = sw.NondimensionalSeries(jnp.asarray(3.0), jnp.asarray(1.1), jnp.asarray(0.1))
    fn = jax.jit(lambda x: sw.solve_point(x, CONFIG))  # a new function: nothing cached
    _, ctime = compile_jit(fn, m)
    return ctime


def _springwing():
    exe = Path(sys.executable).with_name("springwing")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "springwing_jax.cli"]


def _cold_starts(tmpdir, runs=2):
    cache = Path(tmpdir) / "w4_cache"
    env = dict(os.environ, SPRINGWING_CACHE_DIR=str(cache))
    cmd = _springwing() + ["point", "--weis-fogh", "3.0", "--reduced-stiffness", "1.1",
                           "--loss", "0.1", "--json"]
    out = []
    for i in range(runs):
        t0 = time.perf_counter()
        p = subprocess.run(cmd, capture_output=True, text=True, env=env)
        wall = time.perf_counter() - t0
        if p.returncode != 0:
            raise RuntimeError(f"springwing point failed: {p.stderr[-2000:]}")
        out.append(dict(run=i + 1, cache="cold" if i == 0 else "warm", wall_s=wall))
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import springwing_jax"], check=True, env=env)
    import_s = time.perf_counter() - t0
    return out, import_s


def run(ctx):
    n = batch_size(BATCH, GPU_BATCH, QUICK_BATCH, ctx.quick)
    rng = np.random.default_rng(4)
    fields = efficiency_map()
    nd = nondimensional_model(take(fields, rng.choice(len(fields["weis_fogh"]), n,
                                                      replace=False)))
    families = [("non-dimensional series d eta/d K_hat", nd, n)]
    if not ctx.quick:  # --quick: one family, to keep the compilations few
        grid = paper_grid()
        families.append(("W1 grid d eta/d k", series_model(grid), len(grid["inertia"])))
    rows, details, targets = [], {}, []
    results = {}
    for label, model, count in families:
        results[label] = res, acc = _bench_family(ctx, label, model, count)
        for name in ("forward", "grad", "jvp"):
            t = res[name]["timing"]["median_s"]
            x = res[name]["timing"]["ratio_to_first"]
            rows.append(row(NAME, f"{label}: {name}", points=count, seconds=t,
                            ratio=None, note=f"{x:.2f}x forward (interleaved)",
                            cost_vs_forward=x, compile_s=res[name]["compile"]["total_s"],
                            cores_busy=res[name]["timing"]["cores_busy"]))
        details[label] = dict(
            accuracy=acc,
            compile={k: v["compile"] for k, v in res.items()},
            timing={k: v["timing"] for k, v in res.items()},
        )
        g = res["grad"]["timing"]["ratio_to_first"]
        targets.append(target(f"W4 gradient cost / forward ({label})", "<= 3x", g, g <= 3))
        targets.append(target(f"W4 gradient vs finite differences ({label}), max rel",
                              "<= 1e-5", acc["grad_vs_fd"],
                              acc["grad_vs_fd"] is not None and acc["grad_vs_fd"] <= 1e-5,
                              f"a check of our own, not the issue's: central FD of the engine, "
                              f"relative step {FD_STEP:g}"))

    details["round10_undone"] = undone = _undone(ctx, nd, n)
    engine_grad_s = results[families[0][0]][0]["grad"]["timing"]["median_s"]
    for name, u in undone.items():
        rows.append(row(NAME, f"non-dimensional series d eta/d K_hat: grad, undone: {name}",
                        points=n, seconds=u["ratio_median"] * engine_grad_s,
                        note=f"x{u['ratio_median']:.2f} [{u['ratio_min']:.2f}-"
                             f"{u['ratio_max']:.2f}] the engine's grad, interleaved; diff "
                             f"{u['max_rel_diff']:.1e}", **u))

    ctx.log("W4: compile time of the point function ...")
    details["point_compile"] = _point_compile_time()
    rows.append(row(NAME, "compile jit(solve_point), one scalar point", points=1,
                    seconds=details["point_compile"]["total_s"],
                    note="trace+lower {:.1f} s, XLA compile {:.1f} s".format(
                        details["point_compile"]["trace_lower_s"],
                        details["point_compile"]["compile_s"])))
    ctx.log("W4: cold starts of `springwing point` ...")
    starts, import_s = _cold_starts(ctx.tmpdir)
    details["cold_start"] = dict(runs=starts, import_springwing_jax_s=import_s)
    for s in starts:
        rows.append(row(NAME, f"`springwing point` subprocess, run {s['run']} "
                              f"({s['cache']} persistent cache)", points=1, seconds=s["wall_s"]))
    warm = starts[-1]["wall_s"]
    targets.append(target("W4 `springwing point` with a warm cache (s)", "< 3", warm, warm < 3))
    return dict(rows=rows, details=details, targets=targets)
