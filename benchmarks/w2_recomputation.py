"""W2R: what bounds the W2 solve, and the engine with one change each, timed interleaved.

Every variant below is the W2 engine (`jit(vmap(solve_point))` on non-dimensional series points
of the W2 box) with ONE change, compiled in this process and timed INTERLEAVED with the
baseline (round 1: baseline, variant A, variant B, ...; round 2: the same ...), so that the
ratio of each round is measured under the same load; the median ratio and its range over the
rounds are reported (the range is the noise). Accuracy of each variant is its max relative
difference from the baseline in gain, efficiency, Floquet modulus and rectified motor work on
the converged points, and its Broyden iteration counts.

- `baseline`: the engine before this round's third change: the scan carries its states as real
  arrays (one XLA loop fusion per state, each repeating the Runge-Kutta stage chain), compiled
  with XLA's default options (256-bit vectors).
- `complex-packed carry`: the engine now: the scan carries complex pairs (`p + i v`, ...), two
  fusions for the four shooting states; the arithmetic stays real.
- `512-bit vectors`: the baseline compiled with `compiler_options={"xla_cpu_prefer_vector_width":
  512}` (`springwing_jax._integrate.compiler_options()`), which the W2 benchmark now passes.
- both together: the W2 benchmark's engine now.

Round 9's changes, each undone in the W2 engine (`UNDONE`), in the same interleaved rounds: the
start Jacobian's residuals as one `vmap` (round 8) instead of a `lax.map`; Broyden's start
inverse by `jnp.linalg.inv` (a LAPACK call per point) instead of the elementwise adjugate; its
products as batched `dot`s instead of explicit sums; the observables pass stacking all its states
at the nodes instead of the two that the rectified work needs; and all four at once (round 8's
engine). Each is reported as the variant's time over the engine's: what the change bought.
Round 10's change to the forward solve is undone in the same rounds: the rectified work's roots
by 4 Newton steps instead of 2.

Then the measurements of what bounds the scan (`profile`): the CPU time per point per
Runge-Kutta step of one vmapped residual (the shooting half period) against the batch size,
the same scan with a trivial body (the loop's own cost), the stacked-state form with the stage
sums as matrix products against the tableau, two steps per iteration; and the CPU time of the
solve's parts (Broyden solve, observables pass, Floquet scan, one residual) with the iterations
that `vmap` runs beyond each point's own convergence.

Also reported: XLA's compiled flops of one residual evaluation (the scan body counted once) for
each variant, against the pre-optimisation count (what the program asks for).

`python -m benchmarks --only W2R` (or `python -m benchmarks.w2_recomputation` for this alone).
"""

import contextlib
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

import springwing_jax as sw
from springwing_jax import (
    _floquet,
    _flow,
    _integrate,
    _observables,
    _rectified,
    _residual,
    _steady,
)

from ._harness import target, time_rounds
from ._problems import CONFIG, efficiency_map, nondimensional_model, on_accelerator

NAME = "W2R"
SHAPE = (20, 50, 20)  # 20,000 points of the W2 box
GPU_SHAPE = (50, 100, 20)
QUICK_SHAPE = (8, 8, 8)
ROUNDS = 7
VECTOR_512 = {"xla_cpu_prefer_vector_width": 512}
PROFILE_BATCHES = (1024, 8192, 65536)
PROFILE_QUICK_BATCHES = (256, 512)


def _stage_rotations(tableau, h):
    return tuple((float(np.sin(ci * h)), float(np.cos(ci * h))) for ci in tableau[2])


def _integrate_variant(*, packed=False, unroll=1, barrier=False):
    """`_integrate.integrate` with one change to the scan (same arithmetic per step);
    `packed=False` is the carry of real arrays the engine had before."""

    def integrate(rates, t0, y0, length, steps, tableau, save_nodes=False):
        h = length / steps
        stage_rot = _stage_rotations(tableau, h)
        offsets = h * np.arange(steps)
        s0, c0 = jnp.sin(t0), jnp.cos(t0)
        xs = (jnp.asarray(np.sin(offsets)), jnp.asarray(np.cos(offsets)))
        n = len(y0)
        enc, dec = ((_integrate._pack, _integrate._unpack) if packed
                    else ((lambda y: y), (lambda z, n: z)))

        def body(z, x):
            sd, cd = x
            phase = (s0 * cd + c0 * sd, c0 * cd - s0 * sd)
            y = _integrate.rk_step(rates, phase, stage_rot, dec(z, n), h, tableau)
            if barrier:
                y = jax.lax.optimization_barrier(y)
            z = enc(y)
            return z, (z if save_nodes else None)

        z1, zs = jax.lax.scan(jax.checkpoint(body), enc(tuple(y0)), xs, unroll=unroll)
        if save_nodes:
            ys = dec(zs, n)
            return dec(z1, n), tuple(jnp.concatenate([u[None], us]) for u, us in zip(y0, ys))
        return dec(z1, n)

    return integrate


def _stacked_integrate(rates, t0, y0, length, steps, tableau, save_nodes=False):
    """The state stacked as one `(n_states,)` array (`(n_states, batch)` under `vmap`), the
    stage sums as matrix products of the stacked stage rates with the tableau's rows."""
    if save_nodes:
        raise NotImplementedError("profiled on the residual only")
    a, b, _ = tableau
    h = length / steps
    stage_rot = _stage_rotations(tableau, h)
    offsets = h * np.arange(steps)
    s0, c0 = jnp.sin(t0), jnp.cos(t0)
    xs = (jnp.asarray(np.sin(offsets)), jnp.asarray(np.cos(offsets)))
    n = len(y0)

    def body(y, x):
        sd, cd = x
        s, c = s0 * cd + c0 * sd, c0 * cd - s0 * sd
        ks = []
        for i, ai in enumerate(a):
            yi = y if i == 0 else y + jnp.asarray(np.array(ai[:i]) * h) @ jnp.stack(ks)
            sdi, cdi = stage_rot[i]
            k = rates((s * cdi + c * sdi, c * cdi - s * sdi), tuple(yi[j] for j in range(n)))
            ks.append(jnp.stack(k))
        return y + jnp.asarray(np.array(b) * h) @ jnp.stack(ks), None

    y1, _ = jax.lax.scan(jax.checkpoint(body), jnp.stack(y0), xs)
    return tuple(y1[j] for j in range(n))


@contextlib.contextmanager
def _patched(integrate=None, attrs=()):
    """The engine with its integrator (in the shooting flow and the Floquet scan) replaced
    while tracing, and each `(module, name, value)` of `attrs` set."""
    saved = (_flow.integrate, _floquet.integrate)
    saved_attrs = [(m, k, getattr(m, k)) for m, k, _ in attrs]
    try:
        if integrate is not None:
            _flow.integrate = _floquet.integrate = integrate
        for m, k, v in attrs:
            setattr(m, k, v)
        yield
    finally:
        _flow.integrate, _floquet.integrate = saved
        for m, k, v in saved_attrs:
            setattr(m, k, v)


def _vmapped_map(fn, xs):
    """`lax.map` as round 8 had it in the start Jacobian: one `vmap` over the mapped axis."""
    return jax.vmap(fn)(xs)


_REAL = _integrate_variant()
VARIANTS = {
    "baseline (real carry, XLA's default options)": dict(integrate=_REAL),
    "complex-packed carry (the engine now)": dict(),
    "512-bit vectors (real carry; compile option)": dict(integrate=_REAL, options=VECTOR_512),
    "complex-packed carry + 512-bit vectors (the W2 benchmark now)": dict(options=VECTOR_512),
}
ENGINE = "complex-packed carry + 512-bit vectors (the W2 benchmark now)"
# Round 9: the W2 engine with one of that round's changes undone each (and all of them: round
# 8's engine), timed in the same interleaved rounds; "x" is the variant's time over the
# engine's, what the change bought.
UNDONE = {
    "undone: the start Jacobian's residuals as a vmap (round 8), not a lax.map": dict(
        attrs=((jax.lax, "map", _vmapped_map),)),  # the solve's only lax.map
    "undone: Broyden's start inverse by jnp.linalg.inv (LAPACK per point)": dict(
        attrs=((_steady, "_small_inverse", jnp.linalg.inv),)),
    "undone: Broyden's products as batched dots": dict(
        attrs=((_steady, "_matvec", lambda m, v: m @ v), (_steady, "_dot", lambda a, b: a @ b))),
    "undone: the observables pass saves every state at the nodes": dict(
        attrs=((_observables, "_SAVED_NODES", True),)),
}
UNDONE["all four undone (round 8's engine)"] = dict(
    attrs=sum((v["attrs"] for v in UNDONE.values()), ()))
# Round 10's change to the forward solve, undone the same way (not part of round 8's engine).
UNDONE["undone (round 10): the rectified work's roots by 4 Newton steps, not 2"] = dict(
    attrs=((_rectified, "_ROOT_NEWTON", 4),))
for _v in UNDONE.values():
    _v["options"] = VECTOR_512


def _fresh_solve(options):
    """A new `jit(vmap(solve_point))`: jax caches traces by function identity, so every
    variant needs its own function object to be traced under its patch."""
    return jax.jit(lambda model: jax.vmap(lambda m: sw.solve_point(m, CONFIG))(model),
                   compiler_options=options or None)


def _residual_fn():
    return jax.vmap(lambda m, z: _residual.residual(m.canonical(), z, CONFIG.steps,
                                                     m.solve_drive))


def _start(n):
    return jnp.stack([jnp.full(n, 0.3), jnp.full(n, 0.9), jnp.full(n, 1.0)], -1)


def _residual_flops(model, n, options=None):
    """(compiled, pre-optimisation) flops of one vmapped residual evaluation per point, the
    scan body counted once (XLA's convention; see `_flops.py`)."""
    lowered = jax.jit(_residual_fn(), compiler_options=options or None).lower(model, _start(n))
    pre = lowered.cost_analysis()["flops"] / n
    return lowered.compile().cost_analysis()["flops"] / n, pre


def _model(quick, n=None):
    shape = QUICK_SHAPE if quick else (GPU_SHAPE if on_accelerator() else SHAPE)
    fields = efficiency_map(shape)
    if n is not None:  # a batch of n points spread over the box (repeated if n > its size)
        idx = np.random.default_rng(0).permutation(np.resize(np.arange(fields["loss"].size), n))
        fields = {k: v[idx] for k, v in fields.items()}
    return nondimensional_model(fields)


def _trivial_scan(m, z):
    """The residual's scan shape (4 carried states, 16 steps) with a trivial body."""
    o = m.canonical()
    y0 = (z[1], jnp.zeros_like(z[1]), jnp.zeros_like(z[1]), jnp.zeros_like(z[1]))
    y1, _ = jax.lax.scan(lambda y, x: (tuple(u * x + o.stiffness for u in y), None), y0,
                         jnp.linspace(0.9, 1.0, CONFIG.steps))
    return jnp.stack(y1[:3])


def profile(ctx, rounds):
    """CPU ns per point per Runge-Kutta step of one vmapped residual, against the batch size,
    for the baseline, the engine with 512-bit vectors and a trivial scan body; at the middle
    batch also the stacked-matmul form and two steps per iteration."""
    quick = ctx.quick
    batches = PROFILE_QUICK_BATCHES if quick else PROFILE_BATCHES
    forms = {
        "baseline residual (real carry, default options)": (dict(integrate=_REAL), None),
        "engine residual (packed carry, 512-bit vectors)": ({}, VECTOR_512),
        "trivial scan body (same carry, 16 steps)": (None, None),
    }
    extra = {
        "stacked state, stage sums as matmul (default options)": (
            dict(integrate=_stacked_integrate), None),
        "stacked state, stage sums as matmul (512-bit vectors)": (
            dict(integrate=_stacked_integrate), VECTOR_512),
        "packed carry, 2 steps per iteration (512-bit vectors)": (
            dict(integrate=_integrate_variant(packed=True, unroll=2)), VECTOR_512),
        "packed carry, barrier per step (512-bit vectors)": (
            dict(integrate=_integrate_variant(packed=True, barrier=True)), VECTOR_512),
    }
    compiled, args, ref = {}, {}, {}
    mid = batches[len(batches) // 2]
    for b in batches:
        model = _model(quick, b)
        x = _start(b)
        todo = dict(forms, **(extra if b == mid else {}))
        for name, (patch, options) in todo.items():
            key = (name, b)
            if patch is None:
                fn = jax.jit(jax.vmap(_trivial_scan)).lower(model, x).compile()
            else:
                with _patched(**patch):
                    fn = jax.jit(_residual_fn(), compiler_options=options)
                    fn = fn.lower(model, x).compile()
            compiled[key], args[key] = fn, (model, x)
            if patch is not None:
                out = np.asarray(fn(model, x))
                ref.setdefault(b, out)
                ctx.log(f"W2R profile: {name}, batch {b}: max abs diff from baseline "
                        f"{float(np.max(np.abs(out - ref[b]))):.1e}")
    ctx.log(f"W2R profile: timing {len(compiled)} residual forms x {rounds} rounds ...")
    times = time_rounds(compiled, args, rounds, calls=3)
    out = {}
    for (name, b), t in times.items():
        cpu = float(np.median([c for _, c in t]))
        out.setdefault(name, {})[b] = cpu / b / CONFIG.steps * 1e9
    return out


def parts(ctx, model, rounds, whole):
    """CPU microseconds per point of the solve's parts (the engine, 512-bit vectors; `whole`
    is its compiled solve)."""
    n = int(model.loss.shape[0])
    opt = VECTOR_512
    steady = jax.jit(jax.vmap(lambda m: _steady.steady_state(m, CONFIG)), compiler_options=opt)
    ss = steady(model)
    obs = jax.jit(jax.vmap(lambda s: _observables.period_observables(s, CONFIG.steps)),
                  compiler_options=opt)
    flq = jax.jit(jax.vmap(lambda s: _floquet.half_period_jacobian(
        s.oscillator, s.phase_start, s.angle_start, CONFIG.steps)), compiler_options=opt)
    res = jax.jit(_residual_fn(), compiler_options=opt)
    x = jnp.stack([ss.phase_start, ss.angle_start, ss.oscillator.drive], -1)
    fns = {"Broyden solve (steady_state)": (steady, (model,)),
           "observables pass": (obs, (ss,)), "Floquet scan": (flq, (ss,)),
           "one residual": (res, (model, x))}
    compiled = {k: f.lower(*a).compile() for k, (f, a) in fns.items()}
    compiled["whole solve"], fns["whole solve"] = whole, (None, (model,))
    for k, c in compiled.items():
        jax.block_until_ready(c(*fns[k][1]))
    ctx.log(f"W2R parts: timing {len(compiled)} parts x {rounds} rounds ...")
    times = time_rounds(compiled, {k: a for k, (_, a) in fns.items()}, rounds)
    it = np.asarray(ss.iterations)
    return dict(cpu_us_per_point={k: float(np.median([c for _, c in t])) / n * 1e6
                                  for k, t in times.items()},
                iterations_mean=float(it.mean()), iterations_max=int(it.max()),
                residuals_needed=float(4 + it.mean()), residuals_executed=int(4 + it.max()))


def run(ctx):
    model = _model(ctx.quick)
    n = int(model.loss.shape[0])
    rounds = 2 if ctx.quick else ROUNDS
    compiled, results, flops, compile_s = {}, {}, {}, {}
    for name, v in dict(VARIANTS, **UNDONE).items():
        ctx.log(f"W2R: compiling {name} ...")
        patch = {k: x for k, x in v.items() if k != "options"}
        with _patched(**patch):
            t0 = time.perf_counter()
            compiled[name] = _fresh_solve(v.get("options")).lower(model).compile()
            compile_s[name] = time.perf_counter() - t0
            if name in VARIANTS:  # the undone changes leave the residual as it is
                flops[name] = _residual_flops(model, n, v.get("options"))
        results[name] = jax.block_until_ready(compiled[name](model))
    base_name = next(iter(VARIANTS))
    base = results[base_name]
    ok = np.asarray(base.converged)
    ctx.log(f"W2R: timing {len(compiled)} variants x {rounds} rounds, interleaved ...")
    times = time_rounds(compiled, {k: (model,) for k in compiled}, rounds)
    rows, details = [], dict(points=n, rounds=rounds, variants={})
    for name in VARIANTS:
        d = _measured(name, base_name, times, results, ok, n)
        d["max_rel_diff_from_baseline"] = diff = d.pop("diff")
        d.update(residual_flops_compiled=flops[name][0],
                 residual_flops_preoptimisation=flops[name][1], compile_s=compile_s[name])
        details["variants"][name] = d
        rows.append(_row(name, n, d))
        ctx.log(f"W2R: {name}: x{d['speedup_wall_median']:.2f} wall "
                f"[{d['speedup_wall_min']:.2f}-{d['speedup_wall_max']:.2f}], "
                f"x{d['speedup_cpu_median']:.2f} CPU, diff {diff:.1e}")
    details["undone"] = _undone(ctx, times, results, ok, n)
    rows += [_row(name, n, d, against="the engine") for name, d in details["undone"].items()]
    ctx.log("W2R: the residual scan per step against the batch size ...")
    details["profile_ns_per_point_step"] = prof = profile(ctx, 3 if ctx.quick else 5)
    for name, by_batch in prof.items():
        ctx.log("W2R profile: " + name + ": " + ", ".join(
            f"{b}: {v:.1f}" for b, v in by_batch.items()) + " ns CPU per point per step")
    ctx.log("W2R: the parts of the solve ...")
    details["parts"] = pt = parts(
        ctx, model, rounds,
        compiled[ENGINE])
    ctx.log(f"W2R parts: {pt}")
    eng = details["variants"][ENGINE]
    rate = eng["points_per_s"]
    targets = [target("W2R packed carry + 512-bit vectors vs the round-2 engine, same run "
                      "(median of interleaved rounds)", ">= 1.15x", eng["speedup_wall_median"],
                      eng["speedup_wall_median"] >= 1.15,
                      note=f"range {eng['speedup_wall_min']:.2f}-{eng['speedup_wall_max']:.2f}, "
                           f"CPU x{eng['speedup_cpu_median']:.2f}; {rate:,.0f} points/s on "
                           f"{n} points")]
    return dict(rows=rows, details=details, targets=targets)


_FIELDS = ("gain", "efficiency", "floquet_modulus", "work_motor_positive")


def _measured(name, ref, times, results, ok, n, *, undone=False):
    """Variant `name` against `ref`, round by round: `ref / variant` of the wall and CPU times
    (how much faster the variant is), or with `undone`, `variant / ref` (what the change that
    the variant undoes bought); its max relative difference from `ref` (`diff`) in `_FIELDS`
    on the converged points, and its iteration counts."""
    w, c = (np.array([t[k] for t in times[name]]) for k in (0, 1))
    rw, rc = (np.array([t[k] for t in times[ref]]) for k in (0, 1))
    xw, xc = (w / rw, c / rc) if undone else (rw / w, rc / c)
    r, base = results[name], results[ref]
    diff = max(float(np.max(np.abs(np.asarray(getattr(r, f))[ok] / np.asarray(
        getattr(base, f))[ok] - 1))) for f in _FIELDS)
    it = np.asarray(r.iterations)
    return dict(
        wall_s=w.tolist(), cpu_s=c.tolist(), points_per_s=n / float(np.median(w)),
        speedup_wall_median=float(np.median(xw)), speedup_wall_min=float(np.min(xw)),
        speedup_wall_max=float(np.max(xw)), speedup_cpu_median=float(np.median(xc)),
        cpu_us_per_point=float(np.median(c)) / n * 1e6, diff=diff,
        converged=int(np.sum(np.asarray(r.converged))), iterations_mean=float(it.mean()),
        iterations_max=int(it.max()))


def _undone(ctx, times, results, ok, n):
    """Rounds 9 and 10: each change undone, against the engine (`_measured` with `undone`)."""
    out = {}
    for name in UNDONE:
        out[name] = d = _measured(name, ENGINE, times, results, ok, n, undone=True)
        d["max_rel_diff_from_engine"] = d.pop("diff")
        ctx.log(f"W2R: {name}: the change buys x{d['speedup_wall_median']:.2f} wall "
                f"[{d['speedup_wall_min']:.2f}-{d['speedup_wall_max']:.2f}], "
                f"x{d['speedup_cpu_median']:.2f} CPU; diff {d['max_rel_diff_from_engine']:.1e}")
    return out


def _row(name, n, d, against="baseline"):
    from ._harness import row

    sec = n / d["points_per_s"]
    if against != "baseline":
        note = (f"the engine is x{d['speedup_wall_median']:.2f} wall "
                f"[{d['speedup_wall_min']:.2f}-{d['speedup_wall_max']:.2f}], "
                f"x{d['speedup_cpu_median']:.2f} CPU faster ({d['cpu_us_per_point']:.1f} us CPU "
                f"per point); diff from the engine {d['max_rel_diff_from_engine']:.1e}, "
                f"iterations {d['iterations_mean']:.2f} (max {d['iterations_max']})")
        return row(NAME, name, points=n, seconds=sec, note=note, **{
            k: v for k, v in d.items() if not isinstance(v, list)})
    note = (f"x{d['speedup_wall_median']:.2f} wall vs baseline"
            + (f" [{d['speedup_wall_min']:.2f}-{d['speedup_wall_max']:.2f}]"
               if "speedup_wall_min" in d else "")
            + f", x{d['speedup_cpu_median']:.2f} CPU ({d['cpu_us_per_point']:.1f} us CPU per "
              f"point); residual flops {d['residual_flops_compiled']:.0f} compiled / "
              f"{d['residual_flops_preoptimisation']:.0f} as written")
    if "max_rel_diff_from_baseline" in d:
        note += (f"; diff {d['max_rel_diff_from_baseline']:.1e}, iterations "
                 f"{d['iterations_mean']:.2f} (max {d['iterations_max']})")
    return row(NAME, name, points=n, seconds=sec, note=note, **{
        k: v for k, v in d.items() if not isinstance(v, list) and k != "note"})


if __name__ == "__main__":
    from . import __main__ as entry

    sys.exit(entry.main(["--only", NAME, *sys.argv[1:]]))
