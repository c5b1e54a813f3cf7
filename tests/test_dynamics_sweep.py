"""The step-response sweep analyses equal the public functions point by point (the resonant one
also against its two parts, `optimal_stiffness` and `step_response`), and the shipped sweep
files parse."""

import tomllib
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

import springwing_jax as sw
from springwing_jax.dynamics._step import SWEEP_TRANSIENT, resonant_step_response
from springwing_jax.sweep import SweepError, load_sweep, parse_sweep, run_sweep

SMALL = """
model = "series"
form = "nondimensional"
analysis = "step_response"

[grid]
weis_fogh = [1.5, 8.0]
reduced_stiffness = 1.1
loss = 0.1

[output]
chunk_size = 2  # no padding to the analyses' default 64 points: the test stays short
"""

RESONANT = """
model = "series"
form = "nondimensional"
analysis = "resonant_step_response"

[grid]
weis_fogh = [1.5, 8.0]
loss = 0.1

[output]
chunk_size = 2
"""


def _point(n, k_hat):
    return sw.NondimensionalSeries(jnp.asarray(n), jnp.asarray(k_hat), jnp.asarray(0.1))


@pytest.mark.slow
def test_step_response_sweep_equals_the_api():
    ds = run_sweep(parse_sweep(tomllib.loads(SMALL)))
    assert bool(ds.converged.all())
    assert ds.attrs["integrator"].endswith("transient: Dormand-Prince 8, 64 fixed steps per "
                                           "drive period")
    for n in (1.5, 8.0):
        r = sw.step_response_jit(_point(n, 1.1), amplitude_ratio=jnp.asarray(1.2))
        point = ds.sel(weis_fogh=n)
        assert float(point.rise_periods_90) == float(r.rise_periods_90)
        assert float(point.rise_periods_63) == float(r.rise_periods_63)
        np.testing.assert_allclose(float(point.amplitude_after), float(r.amplitude_after),
                                   rtol=1e-10)
    # Higher N, slower settling: more wingbeats to 90%.
    assert float(ds.rise_periods_90.sel(weis_fogh=8.0)) > float(
        ds.rise_periods_90.sel(weis_fogh=1.5))


@pytest.mark.slow  # compiles the resonance search and the transient in one chunk
def test_resonant_step_response_sweep():
    """Each point is put at the gain-maximising K_hat of its (N, gamma), then stepped: the
    written K_hat is `optimal_stiffness(..., "gain")`'s and the response `step_response`'s at
    that K_hat. No `frequency` (undefined) and no `weis_fogh` variable (it is the dimension)."""
    ds = run_sweep(parse_sweep(tomllib.loads(RESONANT)))
    assert bool(ds.converged.all())
    assert "frequency" not in ds and "weis_fogh" not in ds.data_vars
    assert ds.reduced_stiffness.attrs["units"] == "1"
    for n in (1.5, 8.0):
        point = ds.sel(weis_fogh=n)
        opt = sw.optimal_stiffness_jit(_point(n, 1.0), "gain")
        np.testing.assert_allclose(float(point.reduced_stiffness), float(opt.reduced_stiffness),
                                   rtol=1e-9)
        r = sw.step_response_jit(_point(n, float(opt.reduced_stiffness)),
                                 amplitude_ratio=jnp.asarray(1.2),
                                 transient_config=SWEEP_TRANSIENT)
        for name in ("rise_periods_63", "rise_periods_90"):
            assert float(point[name]) == float(getattr(r, name))
        np.testing.assert_allclose(float(point.overshoot), float(r.overshoot), rtol=1e-9,
                                   atol=1e-12)
    assert float(ds.rise_periods_90.sel(weis_fogh=8.0)) > float(
        ds.rise_periods_90.sel(weis_fogh=1.5))


@pytest.mark.parametrize("grid, fragment", [
    ('weis_fogh = 3.0\nreduced_stiffness = 1.2\nloss = 0.1', "grid.reduced_stiffness"),
    ('inertia = 1e-2\nstiffness = 0.4\ndrag = 1e-3\nloss = 0.1\nmotor_amplitude = 30\n'
     'frequency = 1.0', "grid.frequency"),
])
def test_resonant_grid_omits_the_solved_parameter(grid, fragment):
    form = "nondimensional" if "weis_fogh" in grid else "dimensional"
    text = f'model = "series"\nform = "{form}"\nanalysis = "resonant_step_response"\n[grid]\n'
    with pytest.raises(SweepError, match=f"{fragment}: the resonant_step_response analysis "
                                         "solves for it"):
        parse_sweep(tomllib.loads(text + grid))
    with pytest.raises(SweepError, match="needs model = 'series'"):
        parse_sweep(tomllib.loads(text.replace('"series"', '"parallel"') + "weis_fogh = 3.0\n"
                                  "loss = 0.1"))


def test_dimensional_resonant_grid_parses_without_frequency():
    spec = parse_sweep(tomllib.loads(
        'model = "series"\nform = "dimensional"\nanalysis = "resonant_step_response"\n[grid]\n'
        'inertia = 1.15e-2\nstiffness = 0.416\ndrag = 1.07e-3\nloss = 0.1\n'
        'motor_amplitude = [20, 30]'))
    assert list(spec.axes) == ["motor_amplitude"]


def test_resonant_step_response_needs_a_series_model():
    with pytest.raises(TypeError, match="series"):
        resonant_step_response(sw.NondimensionalParallel(3.0, 1.2, 0.1), amplitude_ratio=1.2)


@pytest.mark.parametrize("name, analysis", [("step_response", "step_response"),
                                            ("resonant_step_response",
                                             "resonant_step_response")])
def test_shipped_step_response_sweeps_parse(name, analysis):
    spec = load_sweep(Path(__file__).parents[1] / "sweeps" / f"{name}.toml")
    assert spec.analysis == analysis


DIMENSIONAL_RESONANT = """
model = "series"
form = "dimensional"
analysis = "resonant_step_response"

[grid]
inertia = 1.15e-2
stiffness = 0.416
drag = 1.07e-3
loss = 0.1
motor_amplitude = [30.0]

[output]
chunk_size = 1
"""


@pytest.mark.slow  # the sweep's chunk and the API's resonance and step response
def test_dimensional_resonant_step_response_sweep_equals_the_api():
    """The dimensional branch end to end: a series wing in a `form = "dimensional"` sweep is
    driven at its resonant frequency (`resonance` at its motor amplitude; the grid has no
    `frequency`), then its motor amplitude is stepped up 20%. The written resonance
    (`frequency`, `weis_fogh`, `reduced_stiffness`) is `sw.resonance`'s and the response
    `sw.step_response`'s at that frequency with the sweeps' fixed steps, both called directly on
    the same wing, to 1e-10 (rise periods exactly)."""
    ds = run_sweep(parse_sweep(tomllib.loads(DIMENSIONAL_RESONANT)))
    assert bool(ds.converged.all())
    assert float(ds.motor_amplitude[0]) == 30.0
    assert ds.frequency.attrs["units"] == "Hz"
    assert ds.amplitude_after.attrs["units"] == "rad"
    point = ds.isel(motor_amplitude=0)

    def wing(frequency):
        return sw.SeriesSpringWing(jnp.asarray(1.15e-2), jnp.asarray(0.416),
                                   jnp.asarray(1.07e-3), jnp.asarray(0.1),
                                   jnp.deg2rad(jnp.asarray(30.0)), jnp.asarray(frequency))

    res = sw.resonance_jit(wing(1.0))  # its own frequency is ignored
    assert bool(res.converged)
    f_r = res.resonant_frequency
    for name, expected in (("frequency", f_r), ("weis_fogh", res.weis_fogh),
                           ("reduced_stiffness", res.reduced_stiffness)):
        np.testing.assert_allclose(float(point[name]), float(expected), rtol=1e-10)
    r = sw.step_response_jit(wing(f_r), amplitude_ratio=jnp.asarray(1.2),
                             transient_config=SWEEP_TRANSIENT)
    assert bool(r.converged)
    # The step really moves the wing (else the comparisons below would be vacuous).
    assert float(r.amplitude_after) > 1.05 * float(r.amplitude_before)
    for name in ("rise_periods_63", "rise_periods_90"):
        assert float(point[name]) == float(getattr(r, name))
    for name in ("amplitude_before", "amplitude_after", "drive_before", "drive_after",
                 "transient_energy"):
        np.testing.assert_allclose(float(point[name]), float(getattr(r, name)), rtol=1e-10,
                                   err_msg=name)
    np.testing.assert_allclose(float(point.overshoot), float(r.overshoot), rtol=1e-9,
                               atol=1e-12)
