"""`springwing point`: JSON and table output against `solve_point`, and one-line errors.

Most tests call `springwing_jax.cli.main` in-process (the compiled point function is shared
across them, one compilation per model class); two run the installed console script as a real
subprocess. The dimensional series point is the paper's system (I = 11.5e-3 kg m^2,
k = 0.416 N m/rad, Gamma = 1.07e-3 N m s^2, gamma = 0.1) at 40 deg and 1.5 Hz.
"""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import assert_one_line_error, cli

import springwing_jax as sw

DIMENSIONAL = {"inertia": 11.5e-3, "stiffness": 0.416, "drag": 1.07e-3, "loss": 0.1,
               "frequency": 1.5}
SERIES = {**DIMENSIONAL, "motor_amplitude": 40.0}  # degrees on the command line
PARALLEL = {**DIMENSIONAL, "torque_amplitude": 0.05}  # N m
NONDIMENSIONAL = {"weis_fogh": 2.0, "reduced_stiffness": 1.2, "loss": 0.1}
F_RESONANT = float(np.sqrt(0.416 / 11.5e-3) / (2 * np.pi))

OBSERVABLES = ("wing_amplitude", "phase", "gain", "efficiency", "weis_fogh",
               "reduced_stiffness", "forcing_amplitude", "work_aero", "work_structural",
               "work_motor_net", "work_motor_positive")


def f64(x):
    return jnp.asarray(np.float64(x))


def build_model(model, values):
    """The package model of a command line's values, built here (degrees -> radians)."""
    if "weis_fogh" in values:
        cls = sw.NondimensionalSeries if model == "series" else sw.NondimensionalParallel
        return cls(**{k: f64(v) for k, v in values.items()})
    fields = {k: f64(v) for k, v in values.items()}
    if model == "series":
        fields["motor_amplitude"] = f64(np.deg2rad(values["motor_amplitude"]))
        return sw.SeriesSpringWing(**fields)
    return sw.ParallelSpringWing(**fields)


def flags(values, model="series"):
    out = ["--model", model]
    for key, value in values.items():
        out += [f"--{key.replace('_', '-')}", repr(float(value))]
    return out


CASES = {
    "series-dimensional": ("series", SERIES),
    "parallel-dimensional": ("parallel", PARALLEL),
    "series-nondimensional": ("series", NONDIMENSIONAL),
    "parallel-nondimensional": ("parallel", NONDIMENSIONAL),
}


@pytest.mark.parametrize("case", CASES)
def test_point_json_equals_solve_point(capsys, case):
    model, values = CASES[case]
    form = "nondimensional" if "weis_fogh" in values else "dimensional"
    code, out, err = cli(["point", *flags(values, model), "--json"], capsys)
    assert code == 0, err
    got = json.loads(out)

    required = {"model", "form", "wing_amplitude", "phase", "efficiency", "weis_fogh",
                "reduced_stiffness", "forcing_amplitude", "converged"}
    assert required <= set(got)
    assert ("gain" in got) == (model == "series")
    assert got["model"] == model and got["form"] == form
    assert got["converged"] is True and got["status"] == "converged"
    for key, value in values.items():
        if key not in ("weis_fogh", "reduced_stiffness"):  # those are reported as computed
            assert got[key] == value, key  # echoed in the user's units (degrees)

    result = sw.solve_point_jit(build_model(model, values), sw.SolverConfig())
    assert bool(result.converged)
    for name in OBSERVABLES:
        if name == "gain" and model == "parallel":
            continue
        np.testing.assert_allclose(got[name], float(getattr(result, name)), rtol=1e-12, atol=0,
                                   err_msg=name)

    # The observables' definitions (docs/model.md §4), from the printed numbers themselves.
    th0 = got["wing_amplitude"]
    np.testing.assert_allclose(got["efficiency"], got["work_aero"] / got["work_motor_positive"],
                               rtol=1e-12)
    np.testing.assert_allclose(got["work_motor_net"], got["work_aero"] + got["work_structural"],
                               rtol=1e-9)
    if form == "dimensional":
        w = 2 * np.pi * values["frequency"]
        inertia = values["inertia"]
        np.testing.assert_allclose(got["reduced_stiffness"], values["stiffness"] / (inertia * w**2),
                                   rtol=1e-12)
        np.testing.assert_allclose(got["weis_fogh"], inertia / (values["drag"] * th0), rtol=1e-12)
        if model == "series":
            ph0 = np.deg2rad(values["motor_amplitude"])
            np.testing.assert_allclose(got["gain"], th0 / ph0, rtol=1e-12)
            np.testing.assert_allclose(got["forcing_amplitude"], ph0 / th0, rtol=1e-12)
        else:
            np.testing.assert_allclose(got["forcing_amplitude"],
                                       values["torque_amplitude"] / (inertia * th0 * w**2),
                                       rtol=1e-12)
    else:
        # A non-dimensional point has unit wing amplitude and reproduces its (N, K_hat).
        np.testing.assert_allclose(th0, 1.0, rtol=1e-12)
        np.testing.assert_allclose(got["weis_fogh"], values["weis_fogh"], rtol=1e-12)
        np.testing.assert_allclose(got["reduced_stiffness"], values["reduced_stiffness"],
                                   rtol=1e-12)
        if model == "series":
            np.testing.assert_allclose(got["gain"], 1 / got["forcing_amplitude"], rtol=1e-12)


def parse_table(text):
    """{key: (value, unit)} of `springwing point`'s table; the title line is returned apart."""
    title, *rows = text.strip().splitlines()
    table = {}
    for row in rows:
        assert row.startswith("  "), row
        key, value, *unit = row.split()
        table[key] = (value, " ".join(unit))
    return title, table


@pytest.mark.parametrize("case", ["series-dimensional", "parallel-nondimensional"])
def test_point_table_is_readable_and_matches_json(capsys, case):
    model, values = CASES[case]
    form = "nondimensional" if "weis_fogh" in values else "dimensional"
    code, out, err = cli(["point", *flags(values, model)], capsys)
    assert code == 0 and err == ""
    title, table = parse_table(out)
    assert title == f"springwing point: {form} {model} system"
    code, out, _ = cli(["point", *flags(values, model), "--json"], capsys)
    got = json.loads(out)
    assert set(table) == set(got) - {"model", "form"}
    for key, (text, _) in table.items():
        if isinstance(got[key], bool):
            assert text == str(got[key])
        elif isinstance(got[key], str):
            assert text == got[key]
        else:
            np.testing.assert_allclose(float(text), got[key], rtol=1e-9, err_msg=key)  # %.10g
    units = {key: unit for key, (_, unit) in table.items()}
    assert units["wing_amplitude"] == "rad" and units["phase"] == "rad"
    if form == "dimensional":
        assert units["motor_amplitude"] == "deg" and units["frequency"] == "Hz"
        assert units["inertia"] == "kg m^2" and units["work_aero"] == "J"
    else:
        assert units["work_aero"] == "(I w^2 th0^2)"


def test_point_not_converged(capsys):
    """Undamped (drag = loss = 0) at resonance: no steady state. JSON says so with nulls, the
    table with n/a and a warning; exit status 0 (it is an answer, not bad input)."""
    values = {**SERIES, "drag": 0.0, "loss": 0.0, "frequency": F_RESONANT}
    code, out, err = cli(["point", *flags(values), "--json"], capsys)
    assert code == 0, err
    got = json.loads(out)
    assert got["converged"] is False and got["status"] != "converged"
    assert all(got[name] is None for name in OBSERVABLES)
    result = sw.solve_point_jit(build_model("series", values), sw.SolverConfig())
    assert not bool(result.converged) and math.isnan(float(result.efficiency))

    code, out, err = cli(["point", *flags(values)], capsys)
    assert code == 0
    _, table = parse_table(out)
    assert table["efficiency"][0] == "n/a" and table["converged"][0] == "False"
    assert "did not converge" in err


def _with(values, model="series", drop=(), **extra):
    argv = flags({k: v for k, v in values.items() if k not in drop}, model)
    for key, value in extra.items():
        argv += [f"--{key.replace('_', '-')}", value]
    return argv


BAD = {
    "negative-inertia": (_with(SERIES, inertia="-0.0115"), ["inertia", "positive"]),
    "negative-drag": (_with(SERIES, drag="-1e-3"), ["drag", "non-negative"]),
    "nan": (_with(SERIES, stiffness="nan"), ["--stiffness", "finite"]),
    "infinite": (_with(SERIES, frequency="inf"), ["--frequency", "finite"]),
    "non-number": (_with(SERIES, inertia="abc"), ["--inertia"]),
    "missing-required": (_with(SERIES, drop=["frequency"]), ["--frequency", "required"]),
    "missing-required-nondimensional": (_with(NONDIMENSIONAL, drop=["loss"]),
                                        ["--loss", "required"]),
    "torque-for-series": (_with(SERIES, torque_amplitude="0.05"),
                          ["--torque-amplitude", "does not apply", "series"]),
    "motor-for-parallel": (_with(SERIES, model="parallel"),
                           ["--motor-amplitude", "does not apply", "parallel"]),
    "frequency-for-nondimensional": (_with(NONDIMENSIONAL, frequency="1.5"),
                                     ["--frequency", "does not apply", "nondimensional"]),
    "negative-loss-nondimensional": (_with(NONDIMENSIONAL, loss="-0.1"),
                                     ["loss", "non-negative"]),
    "zero-weis-fogh": (_with(NONDIMENSIONAL, weis_fogh="0"), ["--weis-fogh", "positive"]),
    "unknown-option": (_with(SERIES, bogus="1"), ["--bogus"]),
    "unknown-model": (_with(NONDIMENSIONAL, model="wing"), ["--model", "'wing'"]),
    "too-few-steps": (_with(SERIES, steps="2"), ["steps", ">= 4"]),
    "non-integer-steps": (_with(SERIES, steps="4.5"), ["--steps"]),
    "option-without-value": (_with(SERIES, drop=["frequency"]) + ["--frequency"],
                             ["--frequency"]),
}


@pytest.mark.parametrize("case", BAD)
def test_point_bad_arguments(capsys, case):
    argv, fragments = BAD[case]
    code, out, err = cli(["point", *argv, "--json"], capsys)
    assert_one_line_error(code, out, err, *fragments)


# ------------------------------------------------------------------------ real subprocesses


def _springwing_command():
    script = Path(sys.executable).parent / "springwing"
    if script.exists():
        return [str(script)]
    return [sys.executable, "-m", "springwing_jax.cli"]


def test_subprocess_point_json():
    proc = subprocess.run([*_springwing_command(), "point", *flags(SERIES), "--json"],
                          capture_output=True, text=True, timeout=600, env=os.environ.copy())
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout)
    assert got["model"] == "series" and got["converged"] is True
    result = sw.solve_point_jit(build_model("series", SERIES), sw.SolverConfig())
    for name in OBSERVABLES:
        np.testing.assert_allclose(got[name], float(getattr(result, name)), rtol=1e-12, atol=0,
                                   err_msg=name)


def test_subprocess_bad_argument_is_one_line():
    proc = subprocess.run([*_springwing_command(), "point", *_with(SERIES, inertia="nan")],
                          capture_output=True, text=True, timeout=600, env=os.environ.copy())
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr.strip() == "springwing: error: --inertia must be finite, got nan"


# ------------------------------------------------------- model flags from the declarations


def _flags_of(command):
    import inspect

    return {p.name for p in inspect.signature(command).parameters.values()}


def test_model_flags_are_the_declarations():
    """`point` and `step` have one flag per parameter any model declares, `resonance` one per
    parameter of the dimensional series model but its frequency (what it solves for), `fit` one
    per rig parameter of either dimensional model (their drives come from the trials): read
    from the declarations, so a parameter added to a model is a flag with no edit of the CLI.
    The flags' help names the unit the CLI takes (degrees for a motor amplitude)."""
    from springwing_jax._parameters import UNITS, model_class, system_parameters
    from springwing_jax.cli import analyses, dynamics, fit, point
    from springwing_jax.models._base import parameters

    every = {n for kind in (("series", "dimensional"), ("parallel", "dimensional"),
                            ("series", "nondimensional"), ("parallel", "nondimensional"))
             for n in parameters(model_class(*kind))}
    assert every <= _flags_of(point.point) and every <= _flags_of(dynamics.step)
    series = set(parameters(model_class("series", "dimensional")))
    assert _flags_of(analyses.resonance) & every == series - {"frequency"}
    rig = set(system_parameters("series")) | set(system_parameters("parallel"))
    assert _flags_of(fit.fit) & every == rig
    assert UNITS["motor_amplitude"] == "deg"
    option = [a for a in point.point.__signature__.parameters["motor_amplitude"].annotation
              .__metadata__][0]
    assert "(deg; series, dimensional)" in option.help


def test_optional_parameter_refused_where_its_term_is_not_modelled(capsys):
    """A flag the step response cannot honour (a friction) is one line, not dropped."""
    code, out, err = cli(["step", *flags(SERIES), "--friction", "0.002", "--amplitude-ratio",
                          "1.2"], capsys)
    assert_one_line_error(code, out, err, "friction", "step response has no friction term")
    code, out, err = cli(["point", *flags(SERIES), "--friction", "0.002", "--flow-speed", "1",
                          "--flow-radius", "0.1"], capsys)
    assert_one_line_error(code, out, err, "--friction", "external flow")
