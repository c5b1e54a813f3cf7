"""`springwing fit`'s speed and accuracy: a 30-trial, 3-parameter fit warm, against scipy.

    python -m benchmarks.fit                      # the fit and its scipy baseline, about 2 min
    python -m benchmarks.fit --coverage 10        # also the 95% intervals' coverage, 10 seeds

The records are `tests/reference/fit_trials/` (scipy-made trials of the paper's series rig, 3
motor amplitudes x 10 frequencies, 0.03 deg noise, 4096-count encoder; see
`tests/reference/make_fit_trials.py`) through `analyse`. The fit frees stiffness, drag and loss
(drag, loss and friction on `fit_trials_friction/` once the models declare a friction) from 30-50%
off the truth. Timed: `springwing_jax.experiment.fit` without the model comparison, compiled
first (compile time reported apart), then the median of `--repeats` warm calls. Baseline in the
same run: `scipy.optimize.least_squares` (trust-region reflective, its Jacobian by 2-point
finite differences) over the SAME residual function (the engine's weighted residuals in
`ln p`, jitted, called from numpy), from the same start, to scipy's default tolerances
(1e-8). Accuracy: each estimate's distance from the truth in units of its standard error, and
the two methods' difference.

`--coverage N`: N noise seeds, each a fresh set of trials made by `make_fit_trials.py` (about
25 s of scipy integration a seed) and fitted: the fraction of seeds whose 95% interval holds
the truth, per parameter (0.95 expected; with 10 seeds a single miss is 0.9).
"""

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import springwing_jax.experiment as ex
from springwing_jax._parameters import system_parameters
from springwing_jax.experiment import _fit

ROOT = Path(__file__).resolve().parent.parent
REFERENCE = ROOT / "tests" / "reference"
FMT = ex.TrialFormat(time_unit="ms", angle_unit="counts")
OPTIONS = ex.ProcessingOptions(discard=1.0)
HAS_FRICTION = "friction" in system_parameters("series")


def problem_set(folder):
    truth = json.loads((folder / "truth.json").read_text())
    rig = ex.Rig(**{k: truth[k] for k in ("inertia", "stiffness", "drag", "loss")})
    response = ex.measured_response(ex.analyse(folder, rig, OPTIONS, FMT,
                                               simulate=False).dataset)
    names = system_parameters("series")
    if HAS_FRICTION:
        free = ("drag", "loss", "friction")
        start = dict(drag=1.5 * truth["drag"], loss=0.6 * truth["loss"],
                     friction=0.5 * truth["friction"])
    else:
        free = ("stiffness", "drag", "loss")
        start = dict(stiffness=1.3 * truth["stiffness"], drag=1.5 * truth["drag"],
                     loss=0.6 * truth["loss"])
    fixed = {k: truth[k] for k in names if k not in free}
    return truth, response, fixed, start


def scipy_fit(response, fixed, start, rtol):
    """scipy's least_squares with finite differences over the fit's own residual function."""
    from scipy.optimize import least_squares

    names = system_parameters(response.model)
    free = tuple(k for k in names if k in start)
    data = _fit._data(response, names, {**fixed, **start}, free)
    problem = _fit._Problem(response.model, names, _fit.FIT_CONFIG)
    idx = [names.index(k) for k in free]
    residuals = jax.jit(lambda u: problem.residuals(u, data)[0])

    calls = [0]

    def fun(v):
        calls[0] += 1
        u = np.zeros(len(names))
        u[idx] = v
        return np.asarray(residuals(jnp.asarray(u)))

    fun(np.zeros(len(free)))  # compile
    calls[0] = 0
    t0 = time.perf_counter()
    sol = least_squares(fun, np.zeros(len(free)), jac="2-point", xtol=rtol, ftol=rtol,
                        gtol=rtol)
    seconds = time.perf_counter() - t0
    return {k: start[k] * float(np.exp(v)) for k, v in zip(free, sol.x)}, seconds, calls[0]


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--coverage", type=int, default=0, metavar="SEEDS")
    args = parser.parse_args()
    folder = REFERENCE / ("fit_trials_friction" if HAS_FRICTION else "fit_trials")
    truth, response, fixed, start = problem_set(folder)
    free = tuple(start)
    print(f"{response.n_trials} trials ({folder.name}), free: {', '.join(free)}")

    t0 = time.perf_counter()
    result = ex.fit(response, fixed, start, compare_without=())
    first = time.perf_counter() - t0
    times = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        result = ex.fit(response, fixed, start, compare_without=())
        times.append(time.perf_counter() - t0)
    warm = statistics.median(times)
    print(f"springwing fit: first call (compile + fit) {first:.1f} s; warm median {warm:.3f} s "
          f"of {args.repeats} ({result.iterations} Levenberg-Marquardt steps), target < 10 s: "
          f"{'met' if warm < 10 else 'missed'}")
    sp, sp_seconds, nfev = scipy_fit(response, fixed, start, 1e-8)
    print(f"scipy least_squares (2-point differences, same residuals): {sp_seconds:.3f} s, "
          f"{nfev} residual evaluations (differences included); ratio scipy / springwing "
          f"{sp_seconds / warm:.2f}")
    print(f"reduced chi-square {result.reduced_chi2:.3f}")
    print("| parameter | truth | fit | 95% interval | (fit - truth) / stderr | "
          "scipy - fit (stderr) |")
    print("|---|---:|---:|---|---:|---:|")
    for k in free:
        p = result.parameters[k]
        print(f"| {k} | {truth[k]:.6g} | {p.estimate:.6g} | [{p.ci95[0]:.6g}, {p.ci95[1]:.6g}] "
              f"| {(p.estimate - truth[k]) / p.stderr:+.2f} | "
              f"{(sp[k] - p.estimate) / p.stderr:+.2e} |")

    if args.coverage:
        hits = {k: 0 for k in free}
        chi2 = []
        for seed in range(args.coverage):
            with tempfile.TemporaryDirectory() as tmp:
                import subprocess
                import sys

                out = Path(tmp) / "trials"
                subprocess.run([sys.executable, str(REFERENCE / "make_fit_trials.py"), "--seed",
                                str(100 + seed), "--friction", str(truth["friction"]),
                                "--out", str(out)], check=True, capture_output=True)
                _, resp, _, _ = problem_set(out)
            got = ex.fit(resp, fixed, start, compare_without=())
            chi2.append(got.reduced_chi2)
            for k in free:
                lo, hi = got.parameters[k].ci95
                hits[k] += lo < truth[k] < hi
            print(f"seed {100 + seed}: reduced chi-square {got.reduced_chi2:.3f}; inside: "
                  + ", ".join(k for k in free if got.parameters[k].ci95[0] < truth[k]
                              < got.parameters[k].ci95[1]), flush=True)
        print(f"coverage of the 95% intervals over {args.coverage} seeds: "
              + ", ".join(f"{k} {hits[k] / args.coverage:.2f}" for k in free)
              + f"; reduced chi-square median {statistics.median(chi2):.3f}")


if __name__ == "__main__":
    main()
