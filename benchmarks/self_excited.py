"""The synchronous-asynchronous map: the 100 x 100 `(K_r, t0 / T_n)` points of
`sweeps/self_excited.toml` against the method of the authors' public code, timed in one run.

    python -m benchmarks.self_excited [--quick] [--out benchmarks/results_self_excited.json]

1. The engine: the sweep analysis `self_excited` over the shipped grid, as `springwing sweep`
   runs it (`run_sweep`, chunks of 500), cold: compile (the first chunk's, reported apart)
   and run. Target: under 2 minutes on the 2-core machine. Regimes counted.
2. Their method (Gau et al., Nature 2023: Simulink, fixed steps): a 10 s transient at a fixed
   step of 1e-4 s (classical RK4; 100,000 steps) from rest (a `K_r = 0` point from a small
   angle), the wingbeat frequency the peak of an FFT of the last 5 s, the amplitude half the
   range of the angle there. Compiled with JAX (`lax.scan`, vmapped), so that the comparison is
   of the methods, not of Python against XLA; timed on a batch of points of the map, warm,
   and extrapolated to the map's 10,000. Its frequency against the engine's exact one on those
   points: an FFT over 5 s resolves 0.2 Hz.

Writes the numbers to JSON and prints them.
"""

import argparse
import json
import time
import tomllib
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import springwing_jax as sw
from springwing_jax._parameters import make_self_excited
from springwing_jax.sweep import parse_sweep, run_sweep

HERE = Path(__file__).resolve().parent
SWEEP = HERE.parent / "sweeps" / "self_excited.toml"
DT, DURATION, FFT_WINDOW = 1e-4, 10.0, 5.0


def _their_method(fields):
    """One point by the fixed-step transient and FFT: `(frequency, amplitude)`."""
    model = make_self_excited(fields)
    sa = model.stretch_activation
    r3, r4 = sa.rates()
    i, k, g, gam = model.inertia, model.stiffness, model.drag, model.loss
    kr, t0, ws = model.blend, model.torque_amplitude, 2 * jnp.pi * model.frequency
    gain = (1 - kr) * sa.gain
    w = jnp.sqrt(k / i)  # the structural term at the natural frequency (their code: fixed)

    def rates(t, y):
        th, om, z, zd = y
        acc = (kr * t0 * jnp.sin(ws * t) - gain * z - k * th - gam * k / w * om
               - g * jnp.abs(om) * om) / i
        return jnp.stack([om, acc, zd, r3 * r4 * (om - z) - (r3 + r4) * zd])

    def step(y, n):
        t = n * DT
        k1 = rates(t, y)
        k2 = rates(t + DT / 2, y + DT / 2 * k1)
        k3 = rates(t + DT / 2, y + DT / 2 * k2)
        k4 = rates(t + DT, y + DT * k3)
        y = y + DT / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return y, y[0]

    steps = int(round(DURATION / DT))
    y0 = jnp.stack([jnp.where(kr == 0, 1e-3, 0.0), 0.0 * i, 0.0 * i, 0.0 * i])
    _, th = jax.lax.scan(step, y0, jnp.arange(steps, dtype=float))
    tail = th[-int(round(FFT_WINDOW / DT)):]
    spectrum = jnp.abs(jnp.fft.rfft(tail - jnp.mean(tail)))
    freqs = jnp.fft.rfftfreq(tail.size, DT)
    return freqs[jnp.argmax(spectrum)], 0.5 * (jnp.max(tail) - jnp.min(tail))


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m benchmarks.self_excited")
    p.add_argument("--quick", action="store_true", help="a 12 x 12 map and 4 baseline points")
    p.add_argument("--baseline-points", type=int, default=None,
                   help="points of the map run by their method (default 16; 4 with --quick)")
    p.add_argument("--out", type=Path, default=HERE / "results_self_excited.json")
    args = p.parse_args(argv)
    data = tomllib.loads(SWEEP.read_text())
    if args.quick:
        data["grid"]["sync_fraction"] = {"linspace": [0, 1, 12]}
        data["grid"]["time_to_peak"]["geomspace"][2] = 12
    spec = parse_sweep(data, source=str(SWEEP))
    out = {"points": spec.size, "device": str(jax.devices()[0]), "cores": _cores()}

    # 1. the engine, cold, as `springwing sweep` runs it
    from springwing_jax.sweep._chunks import prepare

    t = time.perf_counter()
    prepare(spec)()  # trace, lower and compile the chunk function (what the run then finds done)
    out["engine_compile_s"] = time.perf_counter() - t
    t = time.perf_counter()
    ds = run_sweep(spec, progress=False)
    out["engine_run_s"] = time.perf_counter() - t
    regime = ds.regime.values
    out["regimes"] = {name: int(np.sum(regime == code))
                      for code, name in enumerate(sw._selfexcited.REGIMES)}
    out["converged"] = int(np.sum(ds.converged.values))

    # 2. their method on a few points of the map, warm, extrapolated
    n = args.baseline_points or (4 if args.quick else 16)
    rng = np.random.default_rng(3)
    kr_axis, t0_axis = spec.axes["sync_fraction"], spec.axes["time_to_peak"]
    # half of them self-excited points (K_r = 0 above the onset: the frequency is the
    # mechanics'), half anywhere on the map
    moving = np.nonzero(regime[0] == 1)[0]
    rows = np.concatenate([np.zeros(n // 2, int), rng.integers(0, kr_axis.size, n - n // 2)])
    cols = np.concatenate([rng.choice(moving, n // 2), rng.integers(0, t0_axis.size,
                                                                    n - n // 2)])
    pick = (rows, cols)
    fields = {k: np.full(n, v) for k, v in spec.scalars.items()}
    fields.update(sync_fraction=kr_axis[pick[0]], time_to_peak=t0_axis[pick[1]])
    batch = jax.jit(jax.vmap(lambda f: _their_method(f)))
    arrays = {k: jnp.asarray(v) for k, v in fields.items()}
    t = time.perf_counter()
    jax.block_until_ready(batch(arrays))
    out["baseline_compile_s"] = time.perf_counter() - t
    t = time.perf_counter()
    freq, amp = jax.block_until_ready(batch(arrays))
    per_point = (time.perf_counter() - t) / n
    out["baseline_points"] = n
    out["baseline_per_point_s"] = per_point
    out["baseline_map_s"] = per_point * spec.size
    exact = ds.wingbeat_frequency.values[pick]
    amplitude = ds.wing_amplitude.values[pick]
    selfex = (regime[pick] == 1) & np.isfinite(exact)
    err = np.abs(np.asarray(freq) - exact)[selfex]
    out["baseline_self_excited_points"] = int(selfex.sum())
    out["baseline_frequency_error_hz_max"] = float(err.max()) if err.size else None
    out["baseline_frequency_error_relative_max"] = (
        float(np.max(err / exact[selfex])) if err.size else None)
    # their amplitude (half the range) is not the first harmonic: reported for information
    out["baseline_amplitude_over_first_harmonic"] = [
        float(a) for a in (np.asarray(amp) / amplitude)[selfex]]
    out["speedup"] = out["baseline_map_s"] / out["engine_run_s"]
    text = json.dumps(out, indent=1)
    print(text)
    args.out.write_text(text + "\n")
    target = 120.0
    verdict = "met" if out["engine_run_s"] < target else "missed"
    print(f"target: the {spec.size}-point map in under {target:.0f} s on the 2-core machine: "
          f"{out['engine_run_s']:.1f} s run ({out['engine_compile_s']:.0f} s compile), "
          f"{verdict}; their method extrapolated: {out['baseline_map_s']:.0f} s "
          f"({out['speedup']:.0f}x)")


def _cores():
    import os

    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()


if __name__ == "__main__":
    main()
