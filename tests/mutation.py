"""Mutation check: would the test suite notice a plausible bug?  `python -m tests.mutation`

Each mutant is one exact-text replacement in a temporary copy of `springwing_jax/` (it must match
exactly once in its file, or the check stops with an error naming it: a patch that no longer
applies is a broken check, not a pass). For each mutant the fast part of the suite (`FAST`) runs
against the copy (put first on `PYTHONPATH`), stopping at the first failure; the mutant is
KILLED when a test fails, SURVIVED when all pass. A persistent JAX compilation cache shared by
the runs makes mutants that leave the compiled solver unchanged cheap.

Options: `--only NAME[,NAME]` to run some mutants, `--list` to list them, `--keep` to keep the
copies, `--jobs N` to run N mutants at once. The last line printed is
`killed K of M mutants` (with the survivors named). Slow (one pytest run per mutant, each
compiling the solver); not part of `.ci/run`.
"""

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "springwing_jax"

# The fast subset, cheapest and most discriminating first (the run stops at the first failure):
# closed forms and physics helpers (no solver), the engine against the scipy fixture for the
# dimensional series and non-dimensional parallel kinds (one jit(vmap) each), the CLI `point`
# (degrees) and `resonance` against scipy, and `jax.jvp` of the dimensional series model
# against the fixture's reference differences; last, the step response's rise periods against
# a scipy transient on two series systems where 50% and 63% are crossed in different periods;
# then the accuracy tests (the step transient's substep rule, the gathered refinement, ...).
FAST = [
    "tests/test_self_excited.py::"
    "test_emergent_frequency_and_amplitude_match_the_settled_transients",
    "tests/test_closed_forms.py::test_added_mass_inertia_paper_value",
    "tests/test_closed_forms.py::test_added_mass_inertia_is_the_cylinder_integral",
    "tests/test_closed_forms.py::test_drag_coefficient",
    "tests/test_closed_forms.py::test_drag_torque_coefficient_is_the_blade_element_integral",
    "tests/test_closed_forms.py::test_torsion_spring_stiffness_is_the_polar_moment",
    "tests/test_closed_forms.py::test_conversions_against_definitions",
    "tests/test_closed_forms.py::test_bennett_published_values",
    "tests/test_closed_forms.py::test_weis_fogh_torques_against_sinusoidal_motion",
    "tests/test_closed_forms.py::test_weis_fogh_works_and_parallel_efficiency_derived",
    "tests/test_closed_forms.py::test_quality_factor_fit_published",
    *(f"tests/test_reference.py::{test}[{group}]"
      for group in ("dimensional-series", "nondimensional-parallel")
      for test in ("test_converged", "test_gain_amplitude_phase",
                   "test_nondimensional_coordinates_and_forcing", "test_efficiency_and_works")),
    "tests/test_cli_analyses.py::test_point_cli_degrees",
    "tests/test_cli_analyses.py::test_resonance_cli_against_scipy",
    "tests/test_gradients_reference.py::test_jvp_against_reference_differences"
    "[dimensional-series]",
    "tests/test_step_rise.py::test_rise_periods_where_the_threshold_decides_the_count",
    "tests/test_accuracy.py::test_inaccurate_is_flagged",
    "tests/test_corners.py::test_transient_substeps_meet_the_rule",
    "tests/test_accuracy.py::test_gathered_refinement_equals_the_batch[series]",
    "tests/test_accuracy.py::"
    "test_error_estimate_predicts_the_efficiency_error_at_coarse_resolutions[series]",
    *(f"tests/test_accuracy.py::{test}" for kind in ("series", "parallel")
      for test in (f"test_corner_grid_converges[{kind}]",
                   f"test_against_a_fine_fixed_resolution[grid-{kind}]")),
    *(f"tests/test_cubic.py::test_transient_plant_is_the_canonical_equation[{series}]"
      for series in ("True", "False")),
]

# (name, file relative to springwing_jax/, exact old text, new text)
MUTANTS = [
    ("stretch-activation feedback with the wrong sign (a pull, not a push)", "_canonical.py",
     "return self.drive * sc[0] - self.feedback.gain * q",
     "return self.drive * sc[0] + self.feedback.gain * q"),
    ("stretch-activation rise rate without its 1 / (1 - rho)", "models/stretch.py",
     "r3 = jnp.log(1 / rho) / ((1 - rho) * self.time_to_peak)",
     "r3 = jnp.log(1 / rho) / self.time_to_peak"),
    ("structural damping gamma instead of gamma K (series)", "_canonical.py",
     "structural = self.loss * self.stiffness * (mdot - v)",
     "structural = self.loss * (mdot - v)"),
    ("dropped factor 2 in the first harmonic", "_flow.py",
     "return 2 / jnp.pi * y_end[FOURIER_SIN], 2 / jnp.pi * y_end[FOURIER_COS]",
     "return 1 / jnp.pi * y_end[FOURIER_SIN], 1 / jnp.pi * y_end[FOURIER_COS]"),
    ("flipped sign of the phase", "_observables.py",
     "phase = jnp.arctan2(beta, alpha)",
     "phase = jnp.arctan2(-beta, alpha)"),
    ("work rectified instead of power (W+ = net work)", "_observables.py",
     "positive, gap = rectified_and_net_work(osc, ss.phase_start, nodes)",
     "positive, gap = y1[WORK_MOTOR], 0 * y1[WORK_MOTOR]"),
    ("wing velocity instead of motor velocity in the series motor power", "_canonical.py",
     "return motor, self.motor(sc)[1]",
     "return motor, v"),
    ("off-by-one in the step count", "_integrate.py",
     "offsets = h * np.arange(steps)",
     "offsets = h * np.arange(steps - 1)"),
    ("missing added-mass term (m_A c^2 / 16)", "physics.py",
     "return mass * chord**2 / 16 + mass * span**2 / 3",
     "return mass * span**2 / 3"),
    ("transposed Jacobian in the implicit-function derivative", "_steady.py",
     "return -_small_inverse(jac) @ dr",
     "return -_small_inverse(jac.T) @ dr"),
    ("Q from the half-power width instead of the half-maximum", "_maximise.py",
     "below = (vals < v / 2) & (idx < i_peak) & (idx > last_bad)\n"
     "        half = jnp.where(end_peak, v / 2, c.half)",
     "below = (vals < v / 2**0.5) & (idx < i_peak) & (idx > last_bad)\n"
     "        half = jnp.where(end_peak, v / 2**0.5, c.half)"),
    ("CLI motor amplitude not converted from degrees", "_parameters.py",
     'args["motor_amplitude"] = jnp.deg2rad(args["motor_amplitude"])',
     'args["motor_amplitude"] = jnp.asarray(args["motor_amplitude"])'),
    ("aero drag without |v| (linear drag)", "_canonical.py",
     "aero = self.drag * jnp.abs(v) * v",
     "aero = self.drag * v"),
    ("Weis-Fogh number from the drive, not the emergent amplitude", "_point.py",
     "weis_fogh=1 / (osc.drag * obs.amplitude),",
     "weis_fogh=1 / osc.drag,"),
    ("Bennett's K_hat with 2/N^2", "closed_forms.py",
     "return jnp.sqrt(1 + 4 / weis_fogh**2)",
     "return jnp.sqrt(1 + 2 / weis_fogh**2)"),
    ("parallel resonant efficiency with 3 pi / 4", "closed_forms.py",
     "return 1 / (1 + 3 * jnp.pi / 8 * loss * weis_fogh)",
     "return 1 / (1 + 3 * jnp.pi / 4 * loss * weis_fogh)"),
    ("structural power without the loss factor", "_canonical.py",
     "return self.loss * self.stiffness * rate**2",
     "return self.stiffness * rate**2"),
    ("rise periods counted at 50% instead of 63% of the step", "dynamics/_step.py",
     "rise_periods_63=jnp.where(ok, _first_period(fraction, 0.63), nan),",
     "rise_periods_63=jnp.where(ok, _first_period(fraction, 0.5), nan),"),
    ("the resolution rule ignores the drag's rate", "_point.py",
     "jnp.maximum(osc.loss * osc.stiffness, 2 * osc.drag * amplitude)",
     "jnp.maximum(osc.loss * osc.stiffness, 0 * osc.drag * amplitude)"),
    ("error estimate without the quadrature residual", "_observables.py",
     "return jnp.maximum(jnp.abs(balance), self.quadrature_residual)",
     "return jnp.abs(balance)"),
    ("the quadrature check summed over every interval (where P < 0 too)", "_rectified.py",
     "    positive = total == net\n",
     "    positive = total == total\n"),
    ("the quadrature check's integrator work stepped from each interval's end node",
     "_rectified.py",
     "p, v = nodes[ANGLE][:-1], nodes[VELOCITY][:-1]",
     "p, v = nodes[ANGLE][1:], nodes[VELOCITY][1:]"),
    ("a point that cannot reach the accuracy reported as converged", "_point.py",
     "status = Status.where(flag, Status.inaccurate, raw.status)",
     "status = raw.status"),
    ("a refined point's substep from the batch's largest count, not its own", "_integrate.py",
     "h = (length / steps) / sub.astype(jnp.result_type(float))",
     "h = (length / steps) / jnp.maximum(sub, sub_all).astype(jnp.result_type(float))"),
    ("the step transient's substeps ignore the point's rates", "dynamics/_step.py",
     "substeps = jnp.clip(wanted, 1, max_substeps).astype(jnp.int32)",
     "substeps = jnp.clip(0 * wanted, 1, max_substeps).astype(jnp.int32)"),
    ("a gathered group's refined points not merged back", "_point.py",
     "keep = need[idx]",
     "keep = need[idx] & False"),
    ("the cubic spring's slope without its factor 3 (variational equation)", "_canonical.py",
     "return self.stiffness + 3 * self.cubic * d**2",
     "return self.stiffness + self.cubic * d**2"),
    ("the series cubic spring on the wing angle instead of the deflection", "_canonical.py",
     "elastic = elastic + self.cubic * (m - p) ** 3",
     "elastic = elastic - self.cubic * p**3"),
]


class PatchError(RuntimeError):
    pass


def apply(copy_root, file, old, new):
    path = copy_root / "springwing_jax" / file
    if not path.exists():
        raise PatchError(f"{file}: no such file in the package")
    text = path.read_text()
    count = text.count(old)
    if count != 1:
        raise PatchError(f"{file}: the patch text occurs {count} times (must be exactly once): "
                         f"{old!r}")
    path.write_text(text.replace(old, new))


def patch_problem(mutant, package=PACKAGE):
    """Why `mutant` does not apply to `package` (a `springwing_jax/` folder), or `None` when it
    does: its file exists, its patch text occurs exactly once there, the replacement differs
    from it, and the patched file still compiles (a mutant that is a syntax error would be
    "killed" by any import, telling nothing about the tests). Reads files only; importing this
    module runs nothing (`tests/test_mutation.py` calls this on every mutant)."""
    name, file, old, new = mutant
    path = Path(package) / file
    if not path.exists():
        return f"mutant {name!r}: {file} does not exist"
    text = path.read_text()
    count = text.count(old)
    if count != 1:
        return (f"mutant {name!r}: patch text occurs {count} times in {file} "
                f"(must be exactly once): {old!r}")
    if new == old:
        return f"mutant {name!r}: the replacement is the patch text itself"
    try:
        compile(text.replace(old, new), str(path), "exec")
    except SyntaxError as error:
        return f"mutant {name!r}: the patched {file} does not compile: {error}"
    return None


def check_patches(mutants, package=PACKAGE):
    """Fail loudly, before any test runs, if a mutant no longer applies to the package."""
    for mutant in mutants:
        problem = patch_problem(mutant, package)
        if problem is not None:
            raise PatchError(problem)


@pytest.hookimpl(trylast=True)
def pytest_collection_modifyitems(config, items):
    """The mutant runs load this module as a pytest plugin (`-p tests.mutation`): the tests run
    in FAST's order, cheapest first, after (so instead of) `tests/conftest.py`'s longest-file-
    first order, which balances xdist workers but makes a run that stops at its first failure
    start with the slowest files."""

    def rank(item):
        for i, test in enumerate(FAST):
            if item.nodeid == test or item.nodeid.startswith(test + "["):
                return i
        return len(FAST)

    items.sort(key=rank)


def run_mutant(mutant, cache_dir, keep=False):
    tmp = Path(tempfile.mkdtemp(prefix="springwing-mutant-"))
    try:
        shutil.copytree(PACKAGE, tmp / "springwing_jax",
                        ignore=shutil.ignore_patterns("__pycache__"))
        if mutant is not None:  # None: the unmutated baseline
            apply(tmp, *mutant[1:])
        env = dict(os.environ)
        # The copy first on the path: the working directory of the runs (which Python puts
        # before everything, the editable install of the checkout included) and PYTHONPATH.
        env["PYTHONPATH"] = os.pathsep.join([str(tmp)]
                                            + [p for p in [env.get("PYTHONPATH")] if p])
        env["JAX_COMPILATION_CACHE_DIR"] = str(cache_dir)
        env["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0"
        env["JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES"] = "0"
        # A throwaway cache for the CLI's exported functions and Typer's state.
        env["XDG_CACHE_HOME"] = str(tmp / "xdg-cache")
        # This module as a plugin too (`pytest_collection_modifyitems` below: FAST's order),
        # importable from the checkout after the copy.
        env["PYTHONPATH"] += os.pathsep + str(ROOT)
        cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:xdist", "-p",
               "no:cacheprovider", "-p", "tests.mutation", "-o", "addopts=", "--slow", "--rootdir",
               str(ROOT), "-c", str(ROOT / "pyproject.toml"), *(str(ROOT / t) for t in FAST)]
        t0 = time.time()
        proc = subprocess.run(cmd, cwd=tmp, env=env, capture_output=True, text=True)
        seconds = time.time() - t0
        # Make sure the copy, not the checkout, was the package under test.
        probe = subprocess.run([sys.executable, "-c",
                                "import springwing_jax, sys; print(springwing_jax.__file__)"],
                               cwd=tmp, env=env, capture_output=True, text=True)
        if not probe.stdout.strip().startswith(str(tmp)):
            raise RuntimeError(f"the mutant copy was not imported: {probe.stdout} {probe.stderr}")
        failed = [line for line in proc.stdout.splitlines() if line.startswith("FAILED")
                  or line.startswith("ERROR")]
        if proc.returncode not in (0, 1):
            # 2: interrupted (collection error counts as a kill only if a test module failed
            # to import because of the mutant); anything else is a broken run.
            killed = proc.returncode == 2 and "error" in proc.stdout.lower()
        else:
            killed = proc.returncode == 1
        return killed, seconds, (failed[0] if failed else proc.stdout.strip().splitlines()[-1]
                                 if proc.stdout.strip() else proc.stderr[-300:])
    finally:
        if keep:
            print(f"  kept {tmp}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)


def main(argv=None):
    parser = argparse.ArgumentParser(description="Mutation check of the test suite.")
    parser.add_argument("--only", help="comma-separated substrings of mutant names")
    parser.add_argument("--list", action="store_true")
    parser.add_argument("--keep", action="store_true")
    parser.add_argument("--jobs", type=int, default=1, help="mutants run at once")
    args = parser.parse_args(argv)
    mutants = MUTANTS
    if args.only:
        keys = [k.strip() for k in args.only.split(",")]
        mutants = [m for m in MUTANTS if any(k in m[0] for k in keys)]
    if args.list:
        for m in mutants:
            print(f"{m[0]}  ({m[1]})")
        return 0
    check_patches(mutants)
    # Unmutated baseline first: the subset must pass on the real package.
    cache_dir = Path(tempfile.mkdtemp(prefix="springwing-mutation-jax-cache-"))
    survivors, killed = [], 0
    try:
        killed_base, seconds, detail = run_mutant(None, cache_dir)
        if killed_base:
            print(f"baseline: the fast subset FAILS on the unmutated package ({detail})")
            return 2
        print(f"baseline: fast subset passes ({seconds:.0f} s)", flush=True)
        with ThreadPoolExecutor(args.jobs) as pool:
            futures = {pool.submit(run_mutant, m, cache_dir, args.keep): m for m in mutants}
            for future in as_completed(futures):
                m = futures[future]
                is_killed, seconds, detail = future.result()
                status = "killed" if is_killed else "SURVIVED"
                print(f"{status:8s} {m[0]}  [{seconds:.0f} s]  {detail}", flush=True)
                if is_killed:
                    killed += 1
                else:
                    survivors.append(m[0])
    finally:
        shutil.rmtree(cache_dir, ignore_errors=True)
    tail = f"; survived: {', '.join(survivors)}" if survivors else ""
    print(f"killed {killed} of {len(mutants)} mutants{tail}")
    return 0 if not survivors else 1


if __name__ == "__main__":
    sys.exit(main())
