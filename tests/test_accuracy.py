"""Accuracy everywhere in the stated domain (docs/model.md §5.10): every point of the corner
grid converges, every converged point of random points over the whole domain has its energy
balance and error estimate within the accuracy, a point that cannot be resolved is flagged, and
the re-solved points agree with the same engine at a fine fixed resolution. (The independent
scipy reference at the corners is held by `tests/test_corners.py`.)

One compiled `jit(vmap(solve_point))` per model kind, of one batch shape, serves the grid and the
random points."""

import functools
import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import FLOOR, batched, solve_batch

import springwing_jax as sw
from springwing_jax._steady import status_message

KINDS = {"series": sw.NondimensionalSeries, "parallel": sw.NondimensionalParallel}
CONFIG = sw.SolverConfig()
GRID = np.array(list(itertools.product([0.05, 0.2, 1, 100, 1e3, 1e4],
                                       [0.01, 0.1, 0.5, 3, 10, 50], [0, 0.5, 2, 5])))


def domain_sample(n, seed):
    """`n` points log-uniform over N in [0.01, 1e5], K_hat in [0.001, 1000], a fifth of them
    with gamma = 0 and the others log-uniform in [0.01, 10], the domain's corners included."""
    rng = np.random.default_rng(seed)
    pts = np.column_stack([10 ** rng.uniform(-2, 5, n), 10 ** rng.uniform(-3, 3, n),
                           np.where(rng.uniform(size=n) < 0.2, 0.0,
                                    10 ** rng.uniform(-2, 1, n))])
    corners = np.array(list(itertools.product([0.01, 1e5], [1e-3, 1e3], [0.0, 10.0])))
    pts[:len(corners)] = corners
    return pts


@functools.cache
def solver(config=CONFIG):
    return jax.jit(jax.vmap(lambda m: sw.solve_point(m, config)))


@functools.cache
def solved(kind, which):
    pts = GRID if which == "grid" else domain_sample(len(GRID), seed=7)
    model = KINDS[kind](weis_fogh=jnp.asarray(pts[:, 0]), reduced_stiffness=jnp.asarray(pts[:, 1]),
                        loss=jnp.asarray(pts[:, 2]))
    return pts, model, jax.tree.map(np.asarray, solver()(model))


def balance(r):
    """The energy balance (M10) of the reported works, relative to the rectified motor work:
    the scale of the power integrated (relative to the net work, `energy_residual`, it would
    measure the cancellation in a nearly free wing's tiny net work)."""
    return np.abs(r.work_motor_net - r.work_aero - r.work_structural) / r.work_motor_positive


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.slow
def test_corner_grid_converges(kind):
    """The 144 points of the corner grid, 104 of which failed or were wrong at a fixed 16 steps,
    all converge, with their estimates and energy balances within the accuracy; points that
    need it were re-solved finer, and the comfortable ones kept the floor."""
    pts, _, r = solved(kind, "grid")
    assert r.converged.all(), pts[~r.converged]
    assert (r.error_estimate <= CONFIG.accuracy).all()
    assert (balance(r) <= CONFIG.accuracy).all()
    assert (r.steps % CONFIG.steps == 0).all() and (r.steps >= CONFIG.steps).all()
    drag_stiff = pts[:, 0] == 0.05
    assert (r.steps[drag_stiff] > CONFIG.steps).all()
    comfortable = (pts[:, 0] == 1) & (pts[:, 1] == 0.5) & (pts[:, 2] == 0)
    assert (r.steps[comfortable] == CONFIG.steps).all()
    assert np.isfinite(r.efficiency).all() and (r.floquet_modulus < 1).all()


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.slow
def test_domain_property(kind):
    """Random points of the whole domain (its 8 corners among them): every converged point has
    its error estimate and energy balance within the accuracy and finite observables; every
    other point is flagged with a status and NaN observables. (At most the extreme-stiffness
    corner may be flagged.)"""
    pts, _, r = solved(kind, "domain")
    ok = r.converged
    assert (r.error_estimate[ok] <= CONFIG.accuracy).all()
    assert (balance(r)[ok] <= CONFIG.accuracy).all()
    assert np.isfinite(r.efficiency[ok]).all() and np.isfinite(r.phase[ok]).all()
    codes = np.asarray(r.status._value)
    assert np.isnan(r.efficiency[~ok]).all() and (codes[~ok] != codes[ok][0]).all()
    assert ok.mean() >= 0.97, pts[~ok]


@pytest.mark.slow
@pytest.mark.parametrize("kind", [
    "series", pytest.param("parallel", marks=pytest.mark.slow)])
@pytest.mark.parametrize("which", [
    "grid", pytest.param("domain", marks=pytest.mark.slow)])
def test_against_a_fine_fixed_resolution(kind, which):
    """The converged points agree with the same engine at 8192 fixed steps per half period (no
    refinement; the stiffest points need that many to be stable) to the stated accuracy:
    1e-8 in the forcing and phase, 5e-8 in efficiency and works."""
    pts, model, r = solved(kind, which)
    fine = jax.tree.map(np.asarray, solver(sw.SolverConfig(steps=8192, max_substeps=1))(model))
    ok = r.converged & fine.converged
    assert ok.sum() >= 0.97 * len(pts)

    def rel(name):
        a, b = getattr(r, name)[ok], getattr(fine, name)[ok]
        return np.max(np.abs(a / b - 1))

    assert rel("forcing_amplitude") <= 1e-8
    assert np.max(np.abs(r.phase[ok] - fine.phase[ok])) <= 1e-8
    assert rel("efficiency") <= 5e-8
    assert rel("work_aero") <= 5e-8 and rel("work_motor_positive") <= 5e-8


@pytest.mark.slow
def test_inaccurate_is_flagged():
    """A stiff point (gamma K_hat = 60: 128 steps needed) that its finest allowed resolution
    (64 steps) solves but cannot resolve is flagged `inaccurate` with NaN observables, beside a
    comfortable point that converges."""
    model = sw.NondimensionalSeries(weis_fogh=jnp.asarray([1.0, 1.0]),
                                    reduced_stiffness=jnp.asarray([30.0, 0.5]),
                                    loss=jnp.asarray([2.0, 0.0]))
    r = solver(sw.SolverConfig(max_substeps=4))(model)
    flagged = r.status == sw.Status.inaccurate
    assert bool(flagged[0]) and not bool(flagged[1])
    assert not bool(r.converged[0]) and np.isnan(r.efficiency[0]) and np.isnan(r.gain[0])
    assert bool(r.converged[1]) and np.isfinite(r.efficiency[1])
    assert int(r.steps[0]) == 64 and int(r.steps[1]) == 16
    assert "accuracy" in status_message(int(np.asarray(r.status._value)[0]))


# Comfortable points (the paper's region and its neighbourhood), where no point is refined.
COMFORTABLE = np.array(list(itertools.product([1.0, 3.6, 30.0], [0.5, 1.2, 3.0], [0.0, 0.3])))


@functools.cache
def _floor_and_default():
    """`(values, d eta / d K_hat)` of the comfortable points by the default configuration and
    by the floor resolution alone (`refinements = 0`), one program each."""
    def run(config):
        def one(n, k, g):
            def at(kk):
                return sw.NondimensionalSeries(weis_fogh=n, reduced_stiffness=kk, loss=g)
            grad = jax.grad(lambda kk: sw.solve_point(at(kk), config).efficiency)(k)
            return sw.solve_point(at(k), config), grad
        cols = [jnp.asarray(COMFORTABLE[:, i]) for i in range(3)]
        return jax.tree.map(np.asarray, jax.jit(jax.vmap(one))(*cols))
    return run(CONFIG), run(FLOOR)


@pytest.mark.slow  # the default's reverse-mode program, a minute and a half to compile
def test_default_equals_the_floor_where_no_point_is_refined():
    """Where no point needs a finer resolution, the default engine's values and gradients are
    bitwise those of the floor resolution alone: what lets the tests of the physics at such
    points use `refinements = 0` (`tests/helpers.py`, `FLOOR`) and skip compiling the refined
    solve."""
    (default, d_default), (floor, d_floor) = _floor_and_default()
    assert np.all(default.steps == CONFIG.steps) and np.all(default.converged)
    for name in ("wing_amplitude", "phase", "gain", "efficiency", "work_motor_positive",
                 "floquet_modulus", "error_estimate", "residual", "iterations", "converged"):
        np.testing.assert_array_equal(getattr(default, name), getattr(floor, name), err_msg=name)
    np.testing.assert_array_equal(d_default, d_floor)
    assert np.all(np.isfinite(d_default))


@functools.cache
def _refined_gradient():
    """`d eta / d K_hat` by `jax.grad` at re-solved points, and the efficiency at `K_hat (1 +- h)`
    for central differences, in one program."""
    pts = np.array([[0.05, 0.5, 0.0], [0.2, 10.0, 2.0], [100.0, 50.0, 0.5]])
    h = 1e-5

    def one(n, k, g):
        eta = lambda kk: sw.solve_point(  # noqa: E731
            sw.NondimensionalSeries(weis_fogh=n, reduced_stiffness=kk, loss=g), CONFIG)
        r = eta(k)
        grad = jax.grad(lambda kk: eta(kk).efficiency)(k)
        return r.steps, grad, eta(k * (1 + h)).efficiency, eta(k * (1 - h)).efficiency
    cols = [jnp.asarray(pts[:, i]) for i in range(3)]
    steps, grad, up, down = jax.tree.map(np.asarray, jax.jit(jax.vmap(one))(*cols))
    return pts, steps, grad, (up - down) / (2 * h * pts[:, 1])


@pytest.mark.slow  # the refined solve's reverse-mode program: a minute to compile
def test_gradient_at_re_solved_points_against_central_differences():
    """At points the floor resolution cannot resolve (N = 0.05; gamma K_hat = 20; K_hat = 50),
    `jax.grad` through the refined solve agrees with central differences of the same engine."""
    pts, steps, grad, fd = _refined_gradient()
    assert np.all(steps > CONFIG.steps), steps
    np.testing.assert_allclose(grad, fd, rtol=2e-5)


@pytest.mark.slow
@pytest.mark.parametrize("kind", KINDS)
def test_error_estimate_predicts_the_efficiency_error_at_coarse_resolutions(kind):
    """At 8 and 16 steps per half period (refinement off), where the efficiency is 4e-10 to 7e-6
    wrong, the error estimate is within a factor of 3 of that error either way (measured: 0.61
    to 2.2 times it), at four points near the paper's systems and at N = 16.5, K_hat = 8.9,
    gamma = 0. There the rectified work's interpolant errs with both signs over the period:
    summed over every interval the check cancels (1/25 of the error at 16 steps), and in
    absolute value it is 5 times the error; summed with signs over the intervals where the
    motor power is positive, as the engine does, it is the error. Elsewhere the interpolant
    dominates too, the energy balance alone being a hundred times smaller."""
    n, k, g = (np.array([1.0, 3.6, 10.0, 3.6, 16.5]), np.array([1.2, 1.2, 3.0, 0.5, 8.9]),
               np.array([0.1, 0.0, 0.3, 0.2, 0.0]))
    model = batched(KINDS[kind], weis_fogh=n, reduced_stiffness=k, loss=g)
    fine = solve_batch(model, sw.SolverConfig(steps=256, refinements=0))
    for steps in (8, 16):
        coarse = solve_batch(model, sw.SolverConfig(steps=steps, refinements=0))
        error = np.abs(coarse.efficiency - fine.efficiency) / fine.efficiency
        assert np.all(error > 1e-10), (steps, error)  # an error the comparison resolves
        ratio = coarse.error_estimate / error
        assert np.all((ratio >= 1 / 3) & (ratio <= 3)), (steps, error, ratio)


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["series", pytest.param("parallel", marks=pytest.mark.slow)])
def test_gathered_refinement_equals_the_batch(kind):
    """`solve_gathered` (what sweep chunks run: the batch at the floor, then only the points
    not accepted there, in groups) gives every point of the corner grid bitwise what
    `vmap(solve_point)` gives it, with some groups partly padded (81 of 144 points refined,
    groups of 8)."""
    from springwing_jax._point import solve_gathered

    _, model, r = solved(kind, "grid")
    g = jax.tree.map(np.asarray, jax.jit(lambda m: solve_gathered(m, CONFIG, group=8))(model))
    assert 0 < np.sum(r.steps > CONFIG.steps) < len(GRID)
    for name, a, b in zip(r.__dataclass_fields__, jax.tree.leaves(r), jax.tree.leaves(g)):
        assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), name


@pytest.mark.slow
@pytest.mark.parametrize("kind", KINDS)
def test_corner_grid_through_the_sweep_command(kind, tmp_path, capsys):
    """`springwing sweep sweeps/corners.toml` (and its parallel twin): 144 of 144 converged,
    every stored value what `vmap(solve_point)` gives that point (rtol 1e-12; the chunks run
    `solve_gathered`, exported and compiled with the engine's options)."""
    from pathlib import Path

    from helpers import cli

    text = (Path(__file__).parents[1] / "sweeps" / "corners.toml").read_text()
    assert 'model = "series"' in text
    sweep = tmp_path / "corners.toml"
    sweep.write_text(text.replace('model = "series"', f'model = "{kind}"'))
    code, _, err = cli(["sweep", sweep, "--out", tmp_path / "corners.zarr", "--no-progress"],
                       capsys)
    assert code == 0, err
    ds = sw.sweep.open_results(tmp_path / "corners.zarr")
    assert int(ds.converged.sum()) == len(GRID)
    _, _, r = solved(kind, "grid")
    for name in ("efficiency", "phase", "forcing_amplitude", "error_estimate", "steps"):
        stored = ds[name].values.reshape(-1)  # C order over (N, K_hat, gamma), as GRID
        np.testing.assert_allclose(stored, getattr(r, name), rtol=1e-12, atol=0, err_msg=name)
