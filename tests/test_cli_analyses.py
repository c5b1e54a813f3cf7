"""The CLI's `point`, `resonance` and `optimise`, and the sweep analyses, against scipy.

References are the committed scipy fixture (`tests/reference/points.json`, `analyses`): the
resonance is the root of the central-difference derivative of the scipy gain over frequency
(`scipy.optimize.brentq`), its half-maximum frequencies roots of the scipy gain minus half the
peak, and optimal springs roots of the derivative of the scipy efficiency or gain over the
stiffness; the location is good to about 1e-8 relative, the values to the reference's 1e-12.
Models and definitions: Lynch et al., J. R. Soc. Interface 2021, `docs/model.md` §4.4 and §6.

Also here: `springwing resonance` equals the public API and a second run is served by its
exported function; Q = NaN when the gain never falls to half its peak below resonance,
`--workers` on the CLI, the progress line under a pseudo-terminal, and the exported function's
source-hash key. (`springwing optimise` on a dimensional system: `test_optimise.py`.)
"""

import math
import os
import pty
import select
import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import FLOOR, assert_served_by_its_export, cli, cli_flags, cli_json
from reference import load

import springwing_jax as sw

GAIN_RTOL = 1e-8  # the engine's gain accuracy (README)
EFFICIENCY_RTOL = 5e-8  # the engine's efficiency accuracy (test_reference.py)
# Locations of maxima: the reference's own location error (~1e-8) plus the engine's derivative
# error divided by the curvature; the engine's bisection stops at 2^-48 of its bracket.
LOCATION_RTOL = 1e-6


def _analysis(name, **match):
    for a in load()["analyses"]:
        if a["analysis"] == name and all(a.get(k) == v for k, v in match.items()):
            return a
    raise LookupError((name, match))


@pytest.mark.slow
def test_point_cli_degrees(capsys):
    """`springwing point` with the motor amplitude in DEGREES: the README's wing, vs scipy."""
    ref = next(p for p in load()["points"] if p["form"] == "dimensional"
               and p["kind"] == "series" and p["params"]["stiffness"] == 0.416)
    out = cli_json(["point", "--model", "series", *cli_flags(ref["params"]), "--json"], capsys)
    assert out["gain"] == pytest.approx(ref["reference"]["gain"], rel=GAIN_RTOL)
    assert out["efficiency"] == pytest.approx(ref["reference"]["efficiency"],
                                              rel=EFFICIENCY_RTOL)


def _series_system(params, **changes):
    """A `SeriesSpringWing` of float64 array fields: the `_jit` functions trace the values
    instead of baking them in, so every such system shares one compiled search."""
    return sw.SeriesSpringWing(**{k: jnp.asarray(v, dtype=jnp.float64)
                                  for k, v in {**params, **changes}.items()})


@pytest.mark.slow
def test_resonance_cli_against_scipy(capsys, monkeypatch):
    """`springwing resonance` against scipy, equal to `resonance` (the public API) to 1e-12,
    and a second run served by its stored export."""
    a = _analysis("resonance", params=_analysis("resonance")["params"])
    ref = a["reference"]
    out = assert_served_by_its_export(["resonance", *cli_flags(a["params"]), "--json"], capsys,
                                      monkeypatch, "resonance")
    assert out["converged"] is True
    direct = sw.resonance_jit(_series_system(a["params"], frequency=1.0))
    for key in ("resonant_frequency", "peak_gain", "quality_factor", "weis_fogh", "efficiency"):
        assert out[key] == pytest.approx(float(getattr(direct, key)), rel=1e-12, abs=0), key
    assert out["peak_gain"] == pytest.approx(ref["peak_gain"], rel=GAIN_RTOL)
    for key in ("resonant_frequency", "lower_frequency", "upper_frequency", "quality_factor"):
        assert out[key] == pytest.approx(ref[key], rel=LOCATION_RTOL), key
    assert out["natural_frequency"] == pytest.approx(ref["natural_frequency"], rel=1e-12)
    # The paper's polynomial estimate, from gains the search's own loop evaluates, against the
    # public `sampled_gains` (a solve of its own at each frequency).
    gains = jax.jit(lambda s: sw.sampled_gains(s, sw.PAPER_FREQUENCIES))(
        _series_system(a["params"], frequency=1.0))
    f_poly, g_poly = sw.polyfit_resonance(sw.PAPER_FREQUENCIES, np.asarray(gains))
    assert out["polyfit_resonant_frequency"] == pytest.approx(f_poly, rel=1e-10, abs=0)
    assert out["polyfit_peak_gain"] == pytest.approx(g_poly, rel=1e-10, abs=0)


@pytest.mark.slow
def test_resonance_cli_takes_the_friction(capsys):
    """`springwing resonance --friction` searches the model with its friction: equal to the
    public API on that model (1e-12), and not the frictionless answer."""
    a = _analysis("resonance", params=_analysis("resonance")["params"])
    friction = 0.1 * a["params"]["stiffness"] * math.radians(5.0)
    out = cli_json(["resonance", *cli_flags(a["params"]), "--friction", repr(friction),
                    "--json"], capsys)
    assert out["converged"] is True
    direct = sw.resonance_jit(_series_system(a["params"], frequency=1.0, friction=friction))
    for key in ("resonant_frequency", "peak_gain", "quality_factor", "efficiency"):
        assert out[key] == pytest.approx(float(getattr(direct, key)), rel=1e-12, abs=0), key
    assert out["peak_gain"] < a["reference"]["peak_gain"] * (1 - 1e-3)


def test_resonance_without_lower_half_maximum_has_no_q(capsys):
    """Peak gain below 2: a series wing's gain tends to 1 at low frequency, so it never falls to
    half its peak below resonance; Q is NaN (null in JSON), the peak itself is still exact."""
    a = [x for x in load()["analyses"] if x["analysis"] == "resonance"][1]
    ref = a["reference"]
    assert ref["lower_frequency"] is None and ref["peak_gain"] < 2
    out = cli_json(["resonance", *cli_flags(a["params"]), "--json"], capsys)
    assert out["quality_factor"] is None
    assert out["peak_gain"] == pytest.approx(ref["peak_gain"], rel=GAIN_RTOL)
    assert out["resonant_frequency"] == pytest.approx(ref["resonant_frequency"],
                                                      rel=LOCATION_RTOL)
    assert out["upper_frequency"] == pytest.approx(ref["upper_frequency"], rel=LOCATION_RTOL)


@pytest.mark.slow
def test_optimise_cli_nondimensional_against_scipy(capsys):
    a = _analysis("optimal", form="nondimensional", kind="series", objective="efficiency")
    ref = a["reference"]
    out = cli_json(["optimise", "--weis-fogh", "3", "--loss", "0.1", "--objective", "efficiency",
                 "--json"], capsys)
    assert out["converged"] is True
    assert out["reduced_stiffness"] == pytest.approx(ref["stiffness"], rel=LOCATION_RTOL)
    assert out["efficiency"] == pytest.approx(ref["efficiency"], rel=EFFICIENCY_RTOL)
    assert out["gain"] == pytest.approx(ref["gain"], rel=1e-6)


# ----------------------------------------------------------------------------- sweep analyses


# The sweep analyses' tests are of comfortable points: at the floor resolution alone (`FLOOR`).
FLOOR_SOLVER = dict(refinements=FLOOR.refinements)


def _sweep(data, **kw):
    from springwing_jax.sweep import parse_sweep, run_sweep

    return run_sweep(parse_sweep(data), progress=False, **kw)


@pytest.mark.slow  # the resonance search inside a sweep chunk: a program of its own
def test_sweep_resonance_against_scipy():
    a = _analysis("resonance", params=_analysis("resonance")["params"])
    p = dict(a["params"])
    p["motor_amplitude"] = [math.degrees(p["motor_amplitude"]), 45.0]
    ds = _sweep(dict(model="series", form="dimensional", analysis="resonance", grid=p,
                     solver=FLOOR_SOLVER))
    ref = a["reference"]
    first = ds.isel(motor_amplitude=0)
    assert float(first["peak_gain"]) == pytest.approx(ref["peak_gain"], rel=GAIN_RTOL)
    for key in ("resonant_frequency", "quality_factor"):
        assert float(first[key]) == pytest.approx(ref[key], rel=LOCATION_RTOL), key
    # The second amplitude against the Python API directly (the compiled search of
    # `test_resonance_cli_against_scipy`).
    api = sw.resonance_jit(_series_system(a["params"], motor_amplitude=math.radians(45.0),
                                          frequency=1.0))
    assert float(ds.isel(motor_amplitude=1)["peak_gain"]) == pytest.approx(
        float(api.peak_gain), rel=1e-12)


@pytest.mark.slow  # the optimal-spring search inside a sweep chunk, per objective
@pytest.mark.parametrize("objective", ["gain", "efficiency"])
def test_sweep_optimal_against_scipy(objective):
    a = _analysis("optimal", form="nondimensional", kind="series", objective=objective)
    ref = a["reference"]
    ds = _sweep(dict(model="series", form="nondimensional", analysis=f"optimal_{objective}",
                     grid=dict(weis_fogh=[3.0], loss=[0.1]), solver=FLOOR_SOLVER))
    point = ds.isel(weis_fogh=0, loss=0)
    assert float(point["reduced_stiffness"]) == pytest.approx(ref["stiffness"],
                                                              rel=LOCATION_RTOL)
    tol = GAIN_RTOL if objective == "gain" else EFFICIENCY_RTOL
    assert float(point[objective]) == pytest.approx(ref[objective], rel=tol)


@pytest.mark.slow  # the parallel kind's optimal-spring search: a program of its own
def test_python_optimal_parallel_against_scipy():
    a = _analysis("optimal", form="nondimensional", kind="parallel", objective="efficiency")
    ref = a["reference"]
    opt = sw.optimal_stiffness_jit(sw.NondimensionalParallel(3.0, 1.0, 0.1), "efficiency",
                                   FLOOR)
    assert bool(opt.converged)
    assert float(opt.reduced_stiffness) == pytest.approx(ref["stiffness"], rel=LOCATION_RTOL)
    assert float(opt.efficiency) == pytest.approx(ref["efficiency"], rel=EFFICIENCY_RTOL)


@pytest.mark.slow  # compiles exact second derivatives (once, in the sweep): a minute or two
def test_sweep_minimum_gradient_is_a_true_minimum():
    """`minimum_gradient_stiffness` (through the sweep's `minimum_gradient` analysis, which
    vmaps it) returns a true minimum of `|grad eta|` over `K_hat`: no stiffness of a 41-point
    scan over +-10% (and none at +-1%) has a smaller gradient norm, checked with first
    derivatives only, so the Hessian search is compiled once in the whole suite; and the norm it
    reports is the norm of the exact gradient there."""
    ds = _sweep(dict(model="series", form="nondimensional", analysis="minimum_gradient",
                     grid=dict(weis_fogh=[3.0], loss=[0.2]), solver=FLOOR_SOLVER))
    point = ds.isel(weis_fogh=0, loss=0)
    assert bool(point["converged"])
    k = float(point["reduced_stiffness"])
    grad = jax.jit(jax.vmap(
        lambda kk: sw.efficiency_gradient(sw.NondimensionalSeries(3.0, kk, 0.2), FLOOR)))
    near = np.array([0.99 * k, k, 1.01 * k])
    scan = k * np.linspace(0.9, 1.1, 41)
    norms = np.linalg.norm(np.asarray(grad(jnp.asarray(np.concatenate([near, scan])))), axis=1)
    assert norms[1] < norms[0] and norms[1] < norms[2], norms[:3]
    assert norms[3:].min() >= float(point["gradient_norm"]) * (1 - 1e-9)
    assert float(point["gradient_norm"]) == pytest.approx(norms[1], rel=1e-9)


# ------------------------------------------------------------------ CLI paths and machinery


@pytest.mark.slow  # starts a local dask cluster
def test_sweep_cli_workers(tmp_path, capsys):
    """`springwing sweep --workers 1`: the dask path gives the in-process numbers."""
    sweep = tmp_path / "tiny.toml"
    sweep.write_text('model = "series"\nform = "nondimensional"\n[grid]\n'
                     'weis_fogh = [3.0, 5.0]\nreduced_stiffness = 1.2\nloss = 0.05\n')
    out = tmp_path / "tiny.zarr"
    code, _, err = cli(["sweep", str(sweep), "--out", str(out), "--workers", "1",
                        "--no-progress"], capsys)
    assert code == 0, err
    ds = sw.sweep.open_results(out)
    ref = next(p for p in load()["points"] if p["form"] == "nondimensional"
               and p["kind"] == "series" and p["params"]["weis_fogh"] == 5.0
               and p["params"]["loss"] == 0.05)
    got = float(ds["efficiency"].sel(weis_fogh=5.0))
    assert got == pytest.approx(ref["reference"]["efficiency"], rel=EFFICIENCY_RTOL)


def test_progress_line_on_a_pseudo_terminal():
    """On a terminal the progress line is redrawn in place (`\\r`), with points and rate."""
    from springwing_jax.sweep._progress import Progress

    master, slave = pty.openpty()
    try:
        stream = os.fdopen(slave, "w")
        bar = Progress(100, 4, stream=stream)
        assert bar.terminal
        for _ in range(4):
            bar.update(25)
        bar.close()
        stream.flush()
        # A pty hands written bytes to its reader asynchronously, so one read may return only
        # the first redraws: read until the closing newline arrives (or 10 s pass).
        data, deadline = b"", time.monotonic() + 10.0
        while not data.endswith(b"\n") and time.monotonic() < deadline:
            if select.select([master], [], [], 0.1)[0]:
                data += os.read(master, 4096)
        text = data.decode()
    finally:
        stream.close()
        os.close(master)
    lines = text.replace("\r\n", "\n").split("\r")
    assert [line for line in lines if line.strip()][-1].strip().startswith("100/100 points")
    assert text.count("\r") - text.count("\r\n") >= 4
    assert "points/s" in text and "ETA" in text


def test_exported_function_key_changes_with_the_sources(tmp_path, monkeypatch):
    """The exported point function is keyed by a hash of the package sources: editing any source
    file (here in a copy of the package) changes the key, so a stale trace is never reused."""
    import shutil

    from springwing_jax import _exported

    copy = tmp_path / "springwing_jax"
    shutil.copytree(os.path.dirname(sw.__file__), copy,
                    ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(_exported, "__file__", str(copy / "_exported.py"))
    before = _exported._source_hash()
    assert before == _exported._source_hash()
    physics = copy / "physics.py"
    physics.write_text(physics.read_text() + "\n# edited\n")
    after = _exported._source_hash()
    assert after != before


def test_exported_cache_is_invalidated_by_a_source_change(tmp_path, monkeypatch):
    """A function stored under one source hash is reused while the sources are unchanged, and
    re-traced (not the stale stored trace) once they change."""
    import jax
    import jax.numpy as jnp

    from springwing_jax import _exported

    hashes = iter(["aaaa", "aaaa", "bbbb"])
    monkeypatch.setattr(_exported, "_source_hash", lambda: next(hashes))
    old = _exported._cached("probe", jax.jit(lambda x: 2 * x), 2, ("s",), tmp_path)
    assert [float(v) for v in old(jnp.array([1.0, 2.0]))] == [2.0, 4.0]
    # Same sources: the stored trace is used, even though `fn` is now different.
    same = _exported._cached("probe", jax.jit(lambda x: 3 * x), 2, ("s",), tmp_path)
    assert [float(v) for v in same(jnp.array([1.0, 2.0]))] == [2.0, 4.0]
    # Changed sources: traced again from the current code.
    new = _exported._cached("probe", jax.jit(lambda x: 3 * x), 2, ("s",), tmp_path)
    assert [float(v) for v in new(jnp.array([1.0, 2.0]))] == [3.0, 6.0]
    assert len(list(tmp_path.glob("*.jaxexport"))) == 2
