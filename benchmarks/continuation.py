"""Continuation: a whole frequency-response branch through its folds against brute-force scipy
sweeps, in the same run (`python -m benchmarks.continuation`; about two minutes).

The rig is the folded series system of `tests/reference/cubic.py` (the paper's I = 11.5e-3,
k = 0.416 system at 30 deg, gamma = 0.05, k3 = 0.1 N m/rad^3), whose response folds between
1.393 and 1.470 Hz.

1. The branch: `continuation.response_curve` over 0.4-3.0 Hz with `max_step = 0.03` (about
   300 points), compile (first call) and warm (median of 3) timed; its folds are located to
   1e-8 or better in frequency (`tests/test_cubic.py` checks them against the finite-difference
   extended system).
2. The brute force, as an experimenter would: scipy `solve_ivp(DOP853)` quasi-static sweeps up
   and down over 1.30-1.56 Hz in 0.005 Hz steps (the state carried from one frequency to the
   next, `SWEEP_SETTLE` periods of settling and Newton on the full-period map at each, as the
   test reference), which bracket each jump to 0.005 Hz; then each jump bracket bisected to
   1e-8 Hz by re-settling from the last orbit before the jump (the fold's accuracy). Near a fold
   the orbit's Floquet multiplier tends to 1 and a transient past the fold lingers near its
   ghost for a time that grows as `1 / sqrt(f - f_fold)`, so a fixed settling time can no longer
   tell the two sides apart: what the bisection reaches is reported beside the branch's fold.

Not a workload of `python -m benchmarks` (it has no quick mode); the figures are in
benchmarks/README.md, "Continuation".
"""

import os
import statistics
import sys
import time

import jax
import numpy as np

import springwing_jax as sw
from springwing_jax import continuation

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests", "reference"))
import cubic as reference  # noqa: E402

RIG = reference.RIG


def _model():
    return sw.SeriesSpringWing(RIG["inertia"], RIG["stiffness"], RIG["drag"], RIG["loss"],
                               RIG["drive"], 1.0, cubic_stiffness=RIG["cubic"])


def branch_timing(repeats=3):
    config = continuation.ContinuationConfig(max_step=0.03)
    t0 = time.perf_counter()
    branch = continuation.response_curve(_model(), "frequency", (0.4, 3.0), config=config)
    cold = time.perf_counter() - t0
    warm = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        branch = continuation.response_curve(_model(), "frequency", (0.4, 3.0), config=config)
        jax.block_until_ready(branch.gain)
        warm.append(time.perf_counter() - t0)
    return branch, cold, statistics.median(warm)


def _settled(f, y0, settle):
    y, obs = reference.solve(dict(RIG, frequency=float(f)), reference.RTOL, y0=y0,
                             settle=settle)
    return y, obs["gain"]


def sweep(freqs):
    """A quasi-static sweep: the settled states and gains along `freqs`."""
    y, ys, gains = None, [], []
    for f in freqs:
        y, g = _settled(f, y, reference.SETTLE if y is None else reference.SWEEP_SETTLE)
        ys.append(y)
        gains.append(g)
    return ys, np.asarray(gains)


def bisect_jump(freqs, ys, gains, tol=1e-8):
    """Bisect the sweep's jump bracket by re-settling from the last state before the jump."""
    k = int(np.argmax(np.abs(np.diff(gains))))
    a, b, y_a = freqs[k], freqs[k + 1], ys[k]
    before, after = gains[k], gains[k + 1]
    while abs(b - a) > tol:
        mid = 0.5 * (a + b)
        try:
            y, g = _settled(mid, y_a, reference.SWEEP_SETTLE)
            stayed = np.isfinite(g) and abs(g - before) < abs(g - after)
        except (np.linalg.LinAlgError, ValueError):
            stayed = False
        if stayed:
            a, y_a = mid, y
        else:
            b = mid
    return (freqs[k], freqs[k + 1]), (min(a, b), max(a, b))


def main():
    branch, cold, warm = branch_timing()
    print(f"branch: {len(branch.value)} points at {branch.steps} steps, compile + first run "
          f"{cold:.1f} s, warm {warm:.2f} s (median of 3); folds at "
          + ", ".join(f"{float(e.parameter):.10f} Hz ({e.jump})" for e in branch.folds))
    freqs = reference.SWEEP
    t0 = time.perf_counter()
    up = sweep(freqs)
    down = sweep(freqs[::-1])
    t_sweep = time.perf_counter() - t0
    t0 = time.perf_counter()
    (bracket_up, bisected_up) = bisect_jump(freqs, *up)
    (bracket_down, bisected_down) = bisect_jump(freqs[::-1], *down)
    t_bisect = time.perf_counter() - t0
    print(f"scipy sweeps up and down: {2 * len(freqs)} frequencies in {t_sweep:.1f} s; jumps "
          f"bracketed to {freqs[1] - freqs[0]:.3g} Hz: up {bracket_up}, down {bracket_down}")
    for name, got, fold in (("jump down (sweep up)", bisected_up, branch.jump_down),
                            ("jump up (sweep down)", bisected_down, branch.jump_up)):
        print(f"  {name}: bisected to [{got[0]:.10f}, {got[1]:.10f}] Hz; the branch's fold "
              f"{fold:.10f} Hz is {'inside' if got[0] <= fold <= got[1] else 'outside'} "
              f"(bisection off by {min(abs(fold - got[0]), abs(fold - got[1])):.2e} Hz)")
    print(f"bisection of both jumps to 1e-8 Hz: {t_bisect:.1f} s; brute force in all "
          f"{t_sweep + t_bisect:.1f} s against the branch's {warm:.2f} s warm "
          f"({(t_sweep + t_bisect) / warm:.0f}x), which also has the unstable orbits")


if __name__ == "__main__":
    main()
