"""A wing in an external flow: the full-period shooting solve against the engine's half-period
solve at zero flow and against a long diffrax transient with flow (paper's series model with
the drag on the relative velocity `th' - (U / r_f) cos th`; docs/model.md)."""

import functools

import jax.numpy as jnp
import numpy as np

import springwing_jax as sw
from springwing_jax import dynamics as dy

WING = (11.5e-3, 0.416, 1.07e-3, 0.1, np.deg2rad(30.0), 1.0)
RADIUS = 0.07


def _wing():
    return sw.SeriesSpringWing(*(jnp.asarray(v, dtype=float) for v in WING))


@functools.cache
def _solved(speed):
    return dy.flow_steady_state_jit(_wing(), dy.Flow(jnp.asarray(speed), jnp.asarray(RADIUS)))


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


def test_cli_point_in_flow_matches_the_api(capsys):
    import json

    from helpers import cli

    code, out, _ = cli(POINT + ["--flow-speed", 0.3, "--flow-radius", RADIUS, "--json"], capsys)
    assert code == 0
    data = json.loads(out)
    r = _solved(0.3)
    for key in ("wing_amplitude", "stroke_offset", "efficiency", "flow_ratio"):
        np.testing.assert_allclose(data[key], float(getattr(r, key)), rtol=1e-9)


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
