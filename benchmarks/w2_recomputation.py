"""W2R: where XLA's fusion recomputes Runge-Kutta stage chains, and what removing it buys.

Every variant below is the W2 engine (`jit(vmap(solve_point))` on non-dimensional series points
of the W2 box) with ONE change, compiled in this process and timed INTERLEAVED with the
baseline (round 1: baseline, variant A, variant B, ...; round 2: the same ...), so that the
ratio of each round is measured under the same load; the median ratio and its range over the
rounds are reported (the range is the noise). Accuracy of each variant is its max relative
difference from the baseline in gain and efficiency on the converged points, and its Broyden
iteration counts.

- `baseline`: the engine with its start Jacobian by forward mode through the scan (as before).
- `difference start Jacobian`: the engine as it is now: Broyden's start Jacobian by forward
  differences (three extra residuals). Forward mode carries 3 tangents of 4 states through the
  scan; XLA computes each of the 16 carried arrays in its own fusion, and each fusion repeats
  the primal stage chain, so the exact Jacobian cost about 10 residuals.
- `complex-packed carry`: the scan carries `p + i v` and `F_sin + i F_cos` (2 complex arrays
  instead of 4 real ones), so each fusion computes two states from one stage chain.
- `scan unroll 2`: two Runge-Kutta steps per scan iteration.
- `barrier per step`: `lax.optimization_barrier` on every step's output state.
- `XLA multi-output fusion` (subprocess; the option is process-wide): the baseline compiled with
  `XLA_FLAGS=--xla_backend_extra_options=xla_cpu_use_multi_output_fusion`, timed in a child
  process alternately with a child without the flag.

Also reported: XLA's compiled flops of one residual evaluation (the scan body counted once) for
each variant, against the pre-optimisation count (what the program asks for).

`python -m benchmarks --only W2R` (or `python -m benchmarks.w2_recomputation` for this alone).
"""

import contextlib
import importlib
import json
import os
import subprocess
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

import springwing_jax as sw
from springwing_jax import _integrate, _steady

from ._harness import target
from ._problems import CONFIG, efficiency_map, nondimensional_model, on_accelerator

NAME = "W2R"
SHAPE = (20, 50, 20)  # 20,000 points of the W2 box
GPU_SHAPE = (50, 100, 20)
QUICK_SHAPE = (8, 8, 8)
ROUNDS = 7
MOF_FLAG = "--xla_backend_extra_options=xla_cpu_use_multi_output_fusion"


def _flow_module():
    """The module whose `integrate` the half-period flow calls."""
    for name in ("springwing_jax._flow", "springwing_jax._steady"):
        with contextlib.suppress(ImportError):
            mod = importlib.import_module(name)
            if hasattr(mod, "half_period"):
                return mod
    raise ImportError("no half_period")


def _exact_start_jacobian(fn, x0):
    """The previous start Jacobian: forward mode through the scan, value and Jacobian at once."""
    return jax.jacfwd(lambda z: (fn(z), fn(z)), has_aux=True)(x0)


def _pack(y):
    out = tuple(jax.lax.complex(y[k], y[k + 1]) for k in range(0, len(y) - 1, 2))
    return out + ((y[-1],) if len(y) % 2 else ())


def _unpack(z, n):
    out = []
    for u in z:
        out += [jnp.real(u), jnp.imag(u)] if jnp.iscomplexobj(u) else [u]
    return tuple(out[:n])


def _integrate_variant(*, packed=False, unroll=1, barrier=False):
    """`_integrate.integrate` with one change to the scan (same arithmetic per step)."""

    def integrate(rates, t0, y0, length, steps, tableau, save_nodes=False):
        h = length / steps
        stage_rot = tuple((float(np.sin(ci * h)), float(np.cos(ci * h))) for ci in tableau[2])
        offsets = h * np.arange(steps)
        s0, c0 = jnp.sin(t0), jnp.cos(t0)
        xs = (jnp.asarray(np.sin(offsets)), jnp.asarray(np.cos(offsets)))
        n = len(y0)
        enc, dec = (_pack, _unpack) if packed else ((lambda y: y), (lambda z, n: z))

        def body(z, x):
            sd, cd = x
            phase = (s0 * cd + c0 * sd, c0 * cd - s0 * sd)
            y = _integrate.rk_step(rates, phase, stage_rot, dec(z, n), h, tableau)
            if barrier:
                y = jax.lax.optimization_barrier(y)
            z = enc(y)
            return z, (z if save_nodes else None)

        z1, zs = jax.lax.scan(jax.checkpoint(body), enc(y0), xs, unroll=unroll)
        if save_nodes:
            ys = dec(zs, n)
            return dec(z1, n), tuple(jnp.concatenate([u[None], us]) for u, us in zip(y0, ys))
        return dec(z1, n)

    return integrate


@contextlib.contextmanager
def _patched(start_jacobian=None, integrate=None):
    flow = _flow_module()
    saved = (_steady._start_jacobian, flow.integrate)
    try:
        if start_jacobian is not None:
            _steady._start_jacobian = start_jacobian
        if integrate is not None:
            flow.integrate = integrate
        yield
    finally:
        _steady._start_jacobian, flow.integrate = saved


VARIANTS = {
    "baseline (forward-mode start Jacobian)": dict(start_jacobian=_exact_start_jacobian),
    "difference start Jacobian (the engine now)": dict(),
    "complex-packed carry (+ forward-mode Jacobian)": dict(
        start_jacobian=_exact_start_jacobian, integrate=_integrate_variant(packed=True)),
    "scan unroll 2 (+ forward-mode Jacobian)": dict(
        start_jacobian=_exact_start_jacobian, integrate=_integrate_variant(unroll=2)),
    "barrier per step (+ forward-mode Jacobian)": dict(
        start_jacobian=_exact_start_jacobian, integrate=_integrate_variant(barrier=True)),
}


def _fresh_solve():
    """A new `jit(vmap(solve_point))`: jax caches traces by function identity, so every
    variant needs its own function object to be traced under its patch."""
    return jax.jit(lambda model: jax.vmap(lambda m: sw.solve_point(m, CONFIG))(model))


def _residual_flops(model, n):
    """(compiled, pre-optimisation) flops of one vmapped residual evaluation per point, the
    scan body counted once (XLA's convention; see `_flops.py`)."""
    x = jnp.stack([jnp.full(n, 0.3), jnp.full(n, 0.9), jnp.full(n, 1.0)], -1)
    fn = jax.jit(jax.vmap(lambda m, z: _steady._residual(m.canonical(), z, CONFIG.steps,
                                                          m.solve_drive)))
    lowered = fn.lower(model, x)
    pre = lowered.cost_analysis()["flops"] / n
    return lowered.compile().cost_analysis()["flops"] / n, pre


def _model(quick):
    shape = QUICK_SHAPE if quick else (GPU_SHAPE if on_accelerator() else SHAPE)
    return nondimensional_model(efficiency_map(shape))


def _time_rounds(compiled, model, rounds):
    """Interleaved wall and CPU times: `times[name] = [(wall, cpu), ...]` per round."""
    times = {k: [] for k in compiled}
    for _ in range(rounds):
        for k, c in compiled.items():
            t0, c0 = time.perf_counter(), time.process_time()
            jax.block_until_ready(c(model))
            times[k].append((time.perf_counter() - t0, time.process_time() - c0))
    return times


def _child(quick, rounds):
    """Baseline only, in a fresh process (for process-wide XLA options); JSON on stdout."""
    model = _model(quick)
    n = model.loss.shape[0]
    with _patched(**VARIANTS["baseline (forward-mode start Jacobian)"]):
        c = _fresh_solve().lower(model).compile()
        flops = _residual_flops(model, n)
    jax.block_until_ready(c(model))
    times = _time_rounds({"b": c}, model, rounds)["b"]
    print(json.dumps(dict(points=n, times=times, residual_flops=flops)))


def _run_child(ctx, flag, rounds):
    env = dict(os.environ)
    env["XLA_FLAGS"] = (env.get("XLA_FLAGS", "") + " " + flag).strip()
    cmd = [sys.executable, "-m", "benchmarks.w2_recomputation", "--child", str(rounds)]
    if ctx.quick:
        cmd.append("--quick")
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True,
                         cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    return json.loads(out.stdout.strip().splitlines()[-1])


def run(ctx):
    model = _model(ctx.quick)
    n = int(model.loss.shape[0])
    rounds = 2 if ctx.quick else ROUNDS
    compiled, results, flops, compile_s = {}, {}, {}, {}
    for name, patch in VARIANTS.items():
        ctx.log(f"W2R: compiling {name} ...")
        with _patched(**patch):
            t0 = time.perf_counter()
            compiled[name] = _fresh_solve().lower(model).compile()
            compile_s[name] = time.perf_counter() - t0
            flops[name] = _residual_flops(model, n)
        results[name] = jax.block_until_ready(compiled[name](model))
    base_name = next(iter(VARIANTS))
    base = results[base_name]
    ok = np.asarray(base.converged)
    ctx.log(f"W2R: timing {len(VARIANTS)} variants x {rounds} rounds, interleaved ...")
    times = _time_rounds(compiled, model, rounds)
    rows, details = [], dict(points=n, rounds=rounds, variants={})
    bw = np.array([t[0] for t in times[base_name]])
    bc = np.array([t[1] for t in times[base_name]])
    for name in VARIANTS:
        r = results[name]
        w = np.array([t[0] for t in times[name]])
        c = np.array([t[1] for t in times[name]])
        diff = max(float(np.max(np.abs(np.asarray(getattr(r, f))[ok] / np.asarray(
            getattr(base, f))[ok] - 1))) for f in ("gain", "efficiency"))
        it = np.asarray(r.iterations)
        d = dict(
            wall_s=w.tolist(), cpu_s=c.tolist(), points_per_s=n / float(np.median(w)),
            speedup_wall_median=float(np.median(bw / w)), speedup_wall_min=float(np.min(bw / w)),
            speedup_wall_max=float(np.max(bw / w)), speedup_cpu_median=float(np.median(bc / c)),
            max_rel_diff_from_baseline=diff,
            converged=int(np.sum(np.asarray(r.converged))),
            iterations_mean=float(it.mean()), iterations_max=int(it.max()),
            residual_flops_compiled=flops[name][0], residual_flops_preoptimisation=flops[name][1],
            compile_s=compile_s[name])
        details["variants"][name] = d
        rows.append(_row(name, n, d))
        ctx.log(f"W2R: {name}: x{d['speedup_wall_median']:.2f} wall "
                f"[{d['speedup_wall_min']:.2f}-{d['speedup_wall_max']:.2f}], "
                f"x{d['speedup_cpu_median']:.2f} CPU, diff {diff:.1e}")
    if not ctx.quick:
        ctx.log("W2R: XLA multi-output fusion, in child processes ...")
        children = {"with": [], "without": []}
        for _ in range(2):
            children["without"].append(_run_child(ctx, "", 3))
            children["with"].append(_run_child(ctx, MOF_FLAG, 3))
        wo = np.array([t for ch in children["without"] for t in ch["times"]])
        wi = np.array([t for ch in children["with"] for t in ch["times"]])
        d = dict(
            flag=MOF_FLAG, points_per_s=n / float(np.median(wi[:, 0])),
            speedup_wall_median=float(np.median(wo[:, 0]) / np.median(wi[:, 0])),
            speedup_cpu_median=float(np.median(wo[:, 1]) / np.median(wi[:, 1])),
            cores_busy_with=float(np.sum(wi[:, 1]) / np.sum(wi[:, 0])),
            cores_busy_without=float(np.sum(wo[:, 1]) / np.sum(wo[:, 0])),
            residual_flops_compiled=children["with"][0]["residual_flops"][0],
            residual_flops_preoptimisation=children["with"][0]["residual_flops"][1],
            note="separate processes, alternately: not the same-process ratio of the rest")
        details["multi_output_fusion"] = d
        rows.append(_row("XLA multi-output fusion (child processes, baseline engine)", n, d))
    eng = details["variants"]["difference start Jacobian (the engine now)"]
    rate = eng["points_per_s"]
    targets = [target("W2R engine vs the forward-mode-Jacobian baseline, same run (median "
                      "of interleaved rounds)", "> 1x", eng["speedup_wall_median"],
                      eng["speedup_wall_median"] > 1,
                      note=f"range {eng['speedup_wall_min']:.2f}-{eng['speedup_wall_max']:.2f}; "
                           f"{rate:,.0f} points/s on {n} points")]
    return dict(rows=rows, details=details, targets=targets)


def _row(name, n, d):
    from ._harness import row

    sec = n / d["points_per_s"]
    note = (f"x{d['speedup_wall_median']:.2f} wall vs baseline"
            + (f" [{d['speedup_wall_min']:.2f}-{d['speedup_wall_max']:.2f}]"
               if "speedup_wall_min" in d else "")
            + f", x{d['speedup_cpu_median']:.2f} CPU; residual flops "
              f"{d['residual_flops_compiled']:.0f} compiled / "
              f"{d['residual_flops_preoptimisation']:.0f} as written")
    if "max_rel_diff_from_baseline" in d:
        note += (f"; diff {d['max_rel_diff_from_baseline']:.1e}, iterations "
                 f"{d['iterations_mean']:.2f} (max {d['iterations_max']})")
    return row(NAME, name, points=n, seconds=sec, note=note, **{
        k: v for k, v in d.items() if not isinstance(v, list) and k != "note"})


if __name__ == "__main__":
    if "--child" in sys.argv:
        _child("--quick" in sys.argv, int(sys.argv[sys.argv.index("--child") + 1]))
    else:
        from . import __main__ as entry

        sys.exit(entry.main(["--only", NAME, *sys.argv[1:]]))
