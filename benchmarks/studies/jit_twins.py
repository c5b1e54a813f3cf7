"""A Python loop over points with a `_jit` twin, against plain `equinox.filter_jit`.

`python -m benchmarks.studies.jit_twins [--points 4] [--analysis point|resonance]` solves the same
`--points` dimensional series wings, each built from Python floats with a new stiffness, in one
process: first through `equinox.filter_jit` of the un-jitted function (the baseline: it holds the
Python floats static, so it compiles once per value), then through the package's twin
(`solve_point_jit` or `resonance_jit`, which traces them). Printed per variant: the JAX traces,
the XLA compilations (no persistent cache is used, so each is a real one), the first call and
the median of the later calls in seconds, and the largest relative difference between the two
variants' results (the same programs up to constant folding, so round-off).
"""

import argparse
import statistics
import time

import equinox as eqx
import jax
import numpy as np

import springwing_jax as sw

EVENTS = {"/jax/core/compile/jaxpr_trace_duration": "traces",
          "/jax/core/compile/backend_compile_duration": "compiles"}
COUNT = dict.fromkeys(EVENTS.values(), 0)


def _listen(name, seconds, **_):
    if name in EVENTS:
        COUNT[EVENTS[name]] += 1


def _wing(k):
    return sw.SeriesSpringWing(inertia=11.5e-3, stiffness=float(k), drag=1.07e-3, loss=0.1,
                               motor_amplitude=float(np.deg2rad(30.0)), frequency=1.0)


def _loop(fn, stiffnesses, field):
    before = dict(COUNT)
    times, values = [], []
    for k in stiffnesses:
        t0 = time.perf_counter()
        values.append(float(getattr(fn(_wing(k)), field)))
        times.append(time.perf_counter() - t0)
    counts = {key: COUNT[key] - before[key] for key in COUNT}
    return dict(first_s=times[0], later_s=statistics.median(times[1:]), values=values, **counts)


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m benchmarks.studies.jit_twins", description=__doc__)
    p.add_argument("--points", type=int, default=4)
    p.add_argument("--analysis", choices=("point", "resonance"), default="point")
    args = p.parse_args(argv)
    if args.points < 2:
        p.error("--points must be at least 2")
    jax.monitoring.register_event_duration_secs_listener(_listen)
    plain, twin, field = {"point": (sw.solve_point, sw.solve_point_jit, "efficiency"),
                          "resonance": (sw.resonance, sw.resonance_jit, "peak_gain")}[
                              args.analysis]
    stiffnesses = np.linspace(0.40, 0.44, args.points)
    rows = {"filter_jit (baseline)": _loop(eqx.filter_jit(plain), stiffnesses, field),
            f"{twin.__name__} (twin)": _loop(twin, stiffnesses, field)}
    base, new = (np.asarray(r["values"]) for r in rows.values())
    print(f"{args.points} wings from Python floats, stiffness {stiffnesses[0]:.3f}.."
          f"{stiffnesses[-1]:.3f} N m/rad, {args.analysis}; {jax.devices()[0].device_kind}")
    for name, r in rows.items():
        print(f"  {name:28s} traces {r['traces']:3d}  XLA compiles {r['compiles']:3d}  "
              f"first call {r['first_s']:7.3f} s  later calls (median) {r['later_s']:8.4f} s")
    later = [r["later_s"] for r in rows.values()]
    print(f"  later calls, baseline / twin: {later[0] / later[1]:.0f}x; "
          f"max relative difference of {field}: {np.max(np.abs(new / base - 1)):.1e}")


if __name__ == "__main__":
    main()
