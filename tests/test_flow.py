"""A wing in an external flow: the full-period shooting solve against the engine's half-period
solve at zero flow and against a long diffrax transient with flow (paper's series model with
the drag on the relative velocity `th' - (U / r_f) cos th`; docs/model.md)."""

import functools

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

import springwing_jax as sw
from springwing_jax import dynamics as dy

WING = (11.5e-3, 0.416, 1.07e-3, 0.1, np.deg2rad(30.0), 1.0)
RADIUS = 0.07


def _wing():
    return sw.SeriesSpringWing(*(jnp.asarray(v, dtype=float) for v in WING))


@functools.cache
def _solved(speed, drag=WING[2]):
    wing = eqx.tree_at(lambda w: w.drag, _wing(), jnp.asarray(drag, dtype=float))
    return dy.flow_steady_state_jit(wing, dy.Flow(jnp.asarray(speed), jnp.asarray(RADIUS)))


# One small flow sweep (one chunk of 8: compiled once) and the same grid without the flow keys.
DRAGS = [1.07e-3, 3e-3]
SPEEDS = [0.0, 0.3, -0.3]
GRID = dict(inertia=WING[0], stiffness=WING[1], drag=DRAGS, loss=WING[3], motor_amplitude=30,
            frequency=WING[5])


def _spec(grid, **top):
    from springwing_jax.sweep import parse_sweep

    return parse_sweep(dict(model="series", form="dimensional", grid=grid,
                            output=dict(chunk_size=8), **top))


@functools.cache
def _flow_sweep():
    from springwing_jax.sweep import run_sweep

    spec = _spec(dict(GRID, flow_speed=SPEEDS, flow_radius=RADIUS))
    assert spec.analysis == "flow_response"  # chosen by the flow keys
    return run_sweep(spec, progress=False)


@pytest.mark.slow
def test_zero_flow_equals_the_half_period_solve():
    r = _solved(0.0)
    p = sw.solve_point_jit(_wing())
    assert bool(r.converged)
    assert abs(float(r.wing_amplitude) / float(p.wing_amplitude) - 1) < 1e-10
    assert abs(float(r.phase) - float(p.phase)) < 1e-10
    assert abs(float(r.stroke_offset)) < 1e-10
    # The engine's efficiency is accurate to about 1e-8 (tests/test_convergence.py).
    assert abs(float(r.efficiency) / float(p.efficiency) - 1) < 1e-8


def test_flow_steady_state_against_a_long_transient():
    """60 periods from rest with the flow (|rho|^60 < 1e-20) end on the shooting orbit."""
    r = _solved(0.3)
    assert bool(r.converged)
    ts = jnp.arange(61.0)
    run = dy.transient_jit(_wing(), ts, flow=dy.Flow(jnp.asarray(0.3), jnp.asarray(RADIUS)))
    end = np.array([float(run.wing_angle[-1]), float(run.wing_velocity[-1])])
    np.testing.assert_allclose(end, np.asarray(r.state), rtol=1e-7)
    # The flow shifts the stroke: the mean angle is far from zero, and the first harmonic of
    # the last transient period equals the orbit's.
    assert float(r.stroke_offset) > 1e-2
    a = float(run.fourier_sin[-1] - run.fourier_sin[-2]) / np.pi
    b = float(run.fourier_cos[-1] - run.fourier_cos[-2]) / np.pi
    amp = WING[4] * np.hypot(a, b)
    assert abs(amp / float(r.wing_amplitude) - 1) < 1e-7


POINT = ["point", "--inertia", 11.5e-3, "--stiffness", 0.416, "--drag", 1.07e-3, "--loss", 0.1,
         "--motor-amplitude", 30, "--frequency", 1]


@pytest.mark.slow
def test_cli_point_in_flow_matches_the_api(capsys):
    import json

    from helpers import cli

    code, out, _ = cli(POINT + ["--flow-speed", 0.3, "--flow-radius", RADIUS, "--json"], capsys)
    assert code == 0
    data = json.loads(out)
    r = _solved(0.3)
    reported = {k for k, o in sw.observables(dy.FlowSteadyState, _wing()).items() if o.sweep}
    assert reported <= set(data)
    for key in reported - {"converged", "iterations"}:
        np.testing.assert_allclose(data[key], float(getattr(r, key)), rtol=1e-9, atol=1e-12)
    assert data["converged"] is True and data["iterations"] == int(r.iterations)


def test_cli_flow_bad_input_exits_2(capsys):
    from helpers import assert_one_line_error, cli

    for extra, fragment in (
        (["--flow-speed", 0.3, "--flow-radius", 0], "--flow-radius"),
        (["--flow-speed", 0.3], "--flow-radius"),
    ):
        assert_one_line_error(*cli(POINT + extra, capsys), fragment)
    code, out, err = cli(["point", "--weis-fogh", 3, "--reduced-stiffness", 1.2, "--loss", 0.1,
                          "--flow-speed", 0.3, "--flow-radius", 0.07], capsys)
    assert_one_line_error(code, out, err, "--flow-speed")


@pytest.mark.slow
def test_sweep_equals_the_point_solve():
    """Every variable of the flow sweep is `flow_steady_state` of that point (to 1e-9, or 1e-10
    absolute for the changes at U = 0, which are integration noise there: the adaptive steps of
    a batched solve differ from a single one's in the last bits); coordinates carry the units
    `dynamics.Flow` declares. A difference of two values (`efficiency_change`, `gain_change`)
    is held to the tolerance of the values themselves, 1e-9 of them: the adaptive quadrature of
    the rectified motor work differs at 2e-10 between the batched and the single solve, which is
    within 1e-9 for the efficiency but not for the change it makes (0.035)."""
    ds = _flow_sweep()
    names = {k for k, o in sw.observables(dy.FlowSteadyState, _wing()).items() if o.sweep}
    assert set(ds.data_vars) == names
    assert ds.flow_speed.attrs["units"] == "m/s" and ds.flow_radius.attrs["units"] == "m"
    # The Dataset names the method that made it: the adaptive full-period solve.
    assert ds.attrs["integrator"].startswith("diffrax.Dopri8, adaptive (rtol 1e-12")
    assert bool(ds.converged.all())
    for i, drag in enumerate(DRAGS):
        for j, speed in enumerate(SPEEDS):
            r = _solved(speed, drag)
            for name in names - {"converged", "iterations"}:
                of = {"efficiency_change": "efficiency", "gain_change": "gain"}.get(name)
                atol = 1e-9 * abs(float(getattr(r, of))) if of else 1e-10
                np.testing.assert_allclose(ds[name].values[i, j], float(getattr(r, name)),
                                           rtol=1e-9, atol=max(atol, 1e-10), err_msg=name)
            assert int(ds.iterations.values[i, j]) == int(r.iterations)


def test_zero_flow_sweep_equals_the_half_period_sweep():
    """At U = 0 the full-period flow sweep is the engine's half-period steady state point by
    point (`solve_point`, what a steady-state sweep computes; compiled once, by the first test),
    and every change is zero; N and the flow ratio are those of the orbit without flow."""
    import xarray as xr

    flow = _flow_sweep()
    points = [sw.solve_point_jit(eqx.tree_at(lambda w: w.drag, _wing(), jnp.asarray(d, float)))
              for d in DRAGS]
    still = xr.Dataset({name: ("drag", [float(getattr(p, name)) for p in points])
                        for name in ("wing_amplitude", "gain", "phase", "efficiency",
                                     "weis_fogh")})
    zero = flow.sel(flow_speed=0.0)
    for name in ("wing_amplitude", "gain"):
        np.testing.assert_allclose(zero[name].values, still[name].values, rtol=1e-10)
    np.testing.assert_allclose(zero.phase.values, still.phase.values, rtol=0, atol=1e-10)
    # The engine's efficiency is accurate to about 1e-8 (tests/test_convergence.py).
    np.testing.assert_allclose(zero.efficiency.values, still.efficiency.values, rtol=1e-8)
    for name in ("stroke_offset", "amplitude_change", "gain_change", "phase_change",
                 "efficiency_change", "flow_ratio"):
        assert np.max(np.abs(zero[name].values)) < 1e-10, name
    for speed in SPEEDS:
        at = flow.sel(flow_speed=speed)
        np.testing.assert_allclose(at.weis_fogh.values, still.weis_fogh.values, rtol=1e-10)
        np.testing.assert_allclose(
            at.flow_ratio.values,
            speed / (RADIUS * 2 * np.pi * WING[5] * still.wing_amplitude.values), rtol=1e-10)
    # With flow the changes are real: differences of the two orbits.
    at = flow.sel(flow_speed=0.3)
    np.testing.assert_allclose(at.amplitude_change.values,
                               at.wing_amplitude.values / still.wing_amplitude.values - 1,
                               rtol=1e-8)
    assert np.all(np.abs(at.amplitude_change.values) > 1e-3)


def test_reversed_flow_gives_the_mirror_orbit():
    """`-U` is the mirror image of `U` shifted by half a period (`th -> -th`): the same
    amplitude, phase and works, the opposite stroke offset."""
    ds = _flow_sweep()
    up, down = ds.sel(flow_speed=0.3), ds.sel(flow_speed=-0.3)
    for name in ("wing_amplitude", "phase", "efficiency", "work_aero", "work_motor_positive",
                 "amplitude_change", "efficiency_change"):
        np.testing.assert_allclose(down[name].values, up[name].values, rtol=1e-8, err_msg=name)
    np.testing.assert_allclose(down.stroke_offset.values, -up.stroke_offset.values, rtol=1e-8)
    assert np.all(up.stroke_offset.values > 1e-2)


def test_sweep_flow_keys_bad_input_exits_2(tmp_path, capsys):
    """Bad flow keys: one line naming the key, exit 2, nothing written."""
    from helpers import assert_one_line_error, cli

    head = ('model = "series"\nform = "dimensional"\n[grid]\ninertia = 11.5e-3\n'
            'stiffness = 0.416\ndrag = 1.07e-3\nloss = 0.1\nmotor_amplitude = 30\n'
            'frequency = 1.0\n')
    nondim = ('model = "series"\nform = "nondimensional"\n[grid]\nweis_fogh = 3\n'
              'reduced_stiffness = 1.2\nloss = 0.1\n')
    cases = [
        (head + "flow_speed = 0.3\nflow_radius = 0\n", ["grid.flow_radius", "positive"]),
        (head + "flow_speed = 0.3\nflow_radius = [0.07, -0.1]\n", ["grid.flow_radius"]),
        (head + "flow_speed = 0.3\n", ["grid.flow_radius", "missing"]),
        (head + "flow_radius = 0.07\n", ["grid.flow_speed", "missing"]),
        (head + 'flow_speed = "fast"\nflow_radius = 0.07\n', ["grid.flow_speed"]),
        (nondim + "flow_speed = 0.3\nflow_radius = 0.07\n", ["grid.flow_speed", "dimensional"]),
        ('analysis = "flow_response"\n' + head, ["grid.flow_speed", "missing"]),
        ('analysis = "resonance"\n' + head.replace("frequency = 1.0\n", "")
         + "flow_speed = 0.3\nflow_radius = 0.07\n", ["grid.flow_speed", "resonance"]),
    ]
    for i, (text, fragments) in enumerate(cases):
        path = tmp_path / f"bad{i}.toml"
        path.write_text(text)
        out = tmp_path / f"bad{i}.zarr"
        assert_one_line_error(*cli(["sweep", path, "--out", out], capsys), *fragments)
        assert not out.exists() and not (tmp_path / f"bad{i}.zarr.partial").exists()
