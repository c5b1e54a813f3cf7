"""Accuracy everywhere in the domain: the corner grid, the error estimate against the truth.

`python -m benchmarks.corners [--points 400] [--rounds 3] [--out FILE] [--grid-only | --dynamics]`

1. **The 144-point corner grid** (`N` in {0.05, 0.2, 1, 100, 1e3, 1e4} x `K_hat` in {0.01, 0.1,
   0.5, 3, 10, 50} x `gamma` in {0, 0.5, 2, 5}), both non-dimensional models, one
   `jax.jit(jax.vmap(solve_point))` each: converged points and warm points per second with the
   refinement off (`SolverConfig(max_substeps=1)`: every point at the 16-step floor, the engine
   before the per-point resolution), on (the default) and on with the refinement gathered
   (`solve_gathered`, groups of the sweep's `REFINE_GROUP`), alternately in the same process; the
   resolutions chosen; the largest error of the converged points against the same engine at
   4096 steps (itself checked against 8192).
2. **The domain** (`--points` random points per model, log-uniform over `N` in [0.01, 1e5],
   `K_hat` in [0.001, 1000], `gamma` 0 or log-uniform in [0.01, 10]): with the default
   `SolverConfig()`, every converged point's error in gain (forcing for non-dimensional points),
   phase and efficiency against the 4096-step solve; and, at the fixed 16-step floor, how well
   `error_estimate` predicts the true error (the ratio true / estimate).

3. **The flow orbit and the step response** (`--dynamics`) at the dimensional corners of
   `tests/reference/corners.json`: converged points, errors against that scipy reference (the
   flow orbit at zero speed, the steady amplitude before the step) and the step's per-period
   amplitudes against the adaptive rtol-1e-10 transient.

The references of parts 1 and 2 are the engine's own at a fine resolution (the independent
scipy reference at the corners is `tests/reference/corners.json`, held by
`tests/test_corners.py`). Prints JSON.
"""

import argparse
import itertools
import json
import time

import jax
import jax.numpy as jnp
import numpy as np

import springwing_jax as sw
from springwing_jax._steady import status_message

KINDS = (sw.NondimensionalSeries, sw.NondimensionalParallel)
FINE, FINER = 4096, 8192


def corner_grid():
    """The issue's 144-point grid as flat `(N, K_hat, gamma)` arrays."""
    pts = np.array(list(itertools.product([0.05, 0.2, 1, 100, 1e3, 1e4],
                                          [0.01, 0.1, 0.5, 3, 10, 50], [0, 0.5, 2, 5])))
    return pts[:, 0], pts[:, 1], pts[:, 2]


def domain_points(n, seed=0):
    """`n` random points of the stated domain, log-uniform, a fifth of them with `gamma = 0`."""
    rng = np.random.default_rng(seed)
    g = np.where(rng.uniform(size=n) < 0.2, 0.0, 10 ** rng.uniform(-2, 1, n))
    return 10 ** rng.uniform(-2, 5, n), 10 ** rng.uniform(-3, 3, n), g


def solver(config):
    return jax.jit(jax.vmap(lambda m: sw.solve_point(m, config)))


def errors(result, ref):
    """Relative errors of forcing (the non-dimensional points' gain) and efficiency, absolute
    of the phase, per point."""
    def rel(a, b):
        return np.abs(np.asarray(a) / np.asarray(b) - 1)
    return dict(forcing=rel(result.forcing_amplitude, ref.forcing_amplitude),
                phase=np.abs(np.asarray(result.phase) - np.asarray(ref.phase)),
                efficiency=rel(result.efficiency, ref.efficiency))


def reference(model):
    fine = solver(sw.SolverConfig(steps=FINE, max_substeps=1))(model)
    finer = solver(sw.SolverConfig(steps=FINER, max_substeps=1))(model)
    own = errors(fine, finer)
    ok = np.asarray(fine.converged) & np.asarray(finer.converged)
    worst = max(float(np.nanmax(v[ok])) for v in own.values())
    return fine, ok, worst


def worst_errors(result, ref, ok):
    err = errors(result, ref)
    sel = np.asarray(result.converged) & ok
    return {k: float(np.nanmax(v[sel])) if sel.any() else None for k, v in err.items()}


def corners(rounds):
    from springwing_jax._point import solve_gathered
    from springwing_jax.sweep._chunks import REFINE_GROUP

    out = {}
    n_, k_, g_ = corner_grid()
    for cls in KINDS:
        model = cls(weis_fogh=jnp.asarray(n_), reduced_stiffness=jnp.asarray(k_),
                    loss=jnp.asarray(g_))
        off, on = solver(sw.SolverConfig(max_substeps=1)), solver(sw.SolverConfig())
        gathered = jax.jit(lambda m: solve_gathered(m, sw.SolverConfig(), group=REFINE_GROUP))
        r_off, r_on, r_g = jax.block_until_ready((off(model), on(model), gathered(model)))
        times = {"off": [], "on": [], "gathered": []}
        for _ in range(rounds):
            for name, f in (("off", off), ("on", on), ("gathered", gathered)):
                t = time.perf_counter()
                jax.block_until_ready(f(model))
                times[name].append(time.perf_counter() - t)
        ref, ok, ref_error = reference(model)
        steps, counts = np.unique(np.asarray(r_on.steps), return_counts=True)
        out[cls.__name__] = dict(
            points=len(n_),
            converged_off=int(np.sum(r_off.converged)),
            converged_on=int(np.sum(r_on.converged)),
            points_per_s_off=len(n_) / float(np.median(times["off"])),
            points_per_s_on=len(n_) / float(np.median(times["on"])),
            points_per_s_gathered=len(n_) / float(np.median(times["gathered"])),
            gathered_bitwise_equal=all(
                np.array_equal(np.asarray(a), np.asarray(b), equal_nan=a.dtype.kind == "f")
                for a, b in zip(jax.tree.leaves(r_on), jax.tree.leaves(r_g))),
            steps_chosen={int(s): int(c) for s, c in zip(steps, counts)},
            worst_error_on=worst_errors(r_on, ref, ok),
            worst_error_off=worst_errors(r_off, ref, ok),
            max_error_estimate_on=float(np.nanmax(np.asarray(r_on.error_estimate))),
            reference_own_error=ref_error,
        )
    return out


def domain(n):
    out = {}
    n_, k_, g_ = domain_points(n)
    for cls in KINDS:
        model = cls(weis_fogh=jnp.asarray(n_), reduced_stiffness=jnp.asarray(k_),
                    loss=jnp.asarray(g_))
        on = solver(sw.SolverConfig())(model)
        floor = solver(sw.SolverConfig(max_substeps=1, accuracy=1.0))(model)
        ref, ok, ref_error = reference(model)
        err = errors(floor, ref)
        true = np.maximum.reduce([err["forcing"], err["phase"], err["efficiency"]])
        est = np.asarray(floor.error_estimate)
        sel = ok & np.asarray(floor.converged) & (true > 1e-10)
        ratio = true[sel] / np.maximum(est[sel], 1e-300)
        statuses = np.asarray(on.status._value)
        out[cls.__name__] = dict(
            points=n,
            converged=int(np.sum(on.converged)),
            flagged={status_message(s).split(":")[0][:60]: int(np.sum(statuses == s))
                     for s in np.unique(statuses) if s != 0},
            worst_error_converged=worst_errors(on, ref, ok),
            steps_chosen_max=int(np.max(np.asarray(on.steps))),
            estimate_at_floor=dict(
                compared=int(sel.sum()),
                true_over_estimate_median=float(np.median(ratio)),
                true_over_estimate_max=float(np.max(ratio)),
                wrong_beyond_5e_8_with_estimate_within_accuracy=int(np.sum(
                    ok & np.asarray(floor.converged) & (true > 5e-8)
                    & (est <= sw.SolverConfig().accuracy))),
            ),
            reference_own_error=ref_error,
        )
    return out


def dynamics_corners(periods=6):
    """The external-flow orbit (zero speed) and the step response (20% step) at the dimensional
    corners of `tests/reference/corners.json` against its scipy reference (steady states) and
    the adaptive rtol-1e-10 transient (per-period amplitudes)."""
    from pathlib import Path

    from springwing_jax import dynamics as dy
    from springwing_jax.dynamics._step import STEP_TRANSIENT

    path = Path(__file__).parents[1] / "tests" / "reference" / "corners.json"
    points = [p for p in json.loads(path.read_text())["points"] if p["form"] == "dimensional"]
    out = {}
    for kind, cls in (("series", sw.SeriesSpringWing), ("parallel", sw.ParallelSpringWing)):
        pts = [p for p in points if p["kind"] == kind]
        model = cls(**{k: jnp.asarray([p["params"][k] for p in pts]) for k in pts[0]["params"]})
        ref = {k: np.array([p["reference"][k] for p in pts])
               for k in ("amplitude", "phase", "efficiency")}
        flow = jax.jit(jax.vmap(lambda m: dy.flow_steady_state(
            m, dy.Flow(jnp.zeros_like(m.inertia), jnp.ones_like(m.inertia)))))(model)

        def step(config):
            return jax.jit(jax.vmap(lambda m: dy.step_response(
                m, amplitude_ratio=1.2, periods=periods, transient_config=config)))(model)

        fixed, adaptive = step(STEP_TRANSIENT), step(dy.TransientConfig())
        rel = lambda a, b: float(np.max(np.abs(np.asarray(a) / b - 1)))  # noqa: E731
        out[kind] = dict(
            points=len(pts),
            flow_converged=int(np.sum(flow.converged)),
            flow_amplitude=rel(flow.wing_amplitude, ref["amplitude"]),
            flow_phase=float(np.max(np.abs(np.asarray(flow.phase) - ref["phase"]))),
            flow_efficiency=rel(flow.efficiency, ref["efficiency"]),
            # (absent from a `FlowSteadyState` older than the estimate)
            flow_error_estimate_max=float(np.max(np.asarray(
                getattr(flow, "error_estimate", np.nan)))),
            step_converged=int(np.sum(fixed.converged)),
            step_amplitude_before=rel(fixed.amplitude_before, ref["amplitude"]),
            step_amplitudes_vs_adaptive=rel(fixed.amplitudes, np.asarray(adaptive.amplitudes)),
            rise_periods_equal=bool(
                np.array_equal(fixed.rise_periods_63, adaptive.rise_periods_63)
                and np.array_equal(fixed.rise_periods_90, adaptive.rise_periods_90)),
        )
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=400)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--out", default=None)
    parser.add_argument("--grid-only", action="store_true",
                        help="the corner grid (part 1) alone")
    parser.add_argument("--dynamics", action="store_true",
                        help="the flow orbit and the step response at the dimensional corners "
                             "(part 3) alone")
    args = parser.parse_args(argv)
    if args.points <= 0 or args.rounds <= 0:
        parser.error("--points and --rounds must be positive")
    if args.dynamics:
        print(json.dumps(dict(dynamics=dynamics_corners()), indent=1))
        return
    grid = corners(args.rounds)
    print(json.dumps(dict(corner_grid=grid), indent=1), flush=True)
    if args.grid_only:
        return
    result = dict(corner_grid=grid, domain=domain(args.points))
    text = json.dumps(result, indent=1)
    print(text)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text + "\n")


if __name__ == "__main__":
    main()
