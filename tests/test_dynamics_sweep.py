"""The `step_response` sweep analysis equals the public `step_response` point by point, and the
shipped sweep file parses."""

import tomllib
from pathlib import Path

import jax.numpy as jnp
import numpy as np

import springwing_jax as sw
from springwing_jax.sweep import load_sweep, parse_sweep, run_sweep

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


def test_step_response_sweep_equals_the_api():
    ds = run_sweep(parse_sweep(tomllib.loads(SMALL)))
    assert bool(ds.converged.all())
    for n in (1.5, 8.0):
        r = sw.step_response_jit(sw.NondimensionalSeries(jnp.asarray(n), jnp.asarray(1.1),
                                                         jnp.asarray(0.1)),
                                 amplitude_ratio=jnp.asarray(1.2))
        point = ds.sel(weis_fogh=n)
        assert float(point.rise_periods_90) == float(r.rise_periods_90)
        assert float(point.rise_periods_63) == float(r.rise_periods_63)
        np.testing.assert_allclose(float(point.amplitude_after), float(r.amplitude_after),
                                   rtol=1e-10)
    # Higher N, slower settling: more wingbeats to 90%.
    assert float(ds.rise_periods_90.sel(weis_fogh=8.0)) > float(
        ds.rise_periods_90.sel(weis_fogh=1.5))


def test_shipped_step_response_sweep_parses():
    spec = load_sweep(Path(__file__).parents[1] / "sweeps" / "step_response.toml")
    assert spec.analysis == "step_response"
