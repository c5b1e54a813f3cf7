"""`springwing optimise` and `springwing resonance` through their exported, pre-traced functions:
the same numbers as the public API, and a second run served from the stored export."""

import json

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import cli

import springwing_jax as sw
from springwing_jax import _exported

# Each test compiles its command's search twice (the export and the public API's jit).
pytestmark = pytest.mark.slow

INERTIA, DRAG, LOSS, AMPLITUDE_DEG, FREQUENCY = 1.15e-2, 1.07e-3, 0.1, 40.0, 0.9


@pytest.fixture()
def cache_dir(tmp_path, monkeypatch):
    path = tmp_path / "springwing-cache"
    monkeypatch.setenv("SPRINGWING_CACHE_DIR", str(path))
    # The real source hash, computed once for the test: a package file edited while it runs (a
    # shared development checkout) must not look like a changed engine between its two runs.
    # Invalidation by a source change is tested in test_cli_analyses.py.
    source_hash = _exported._source_hash()
    monkeypatch.setattr(_exported, "_source_hash", lambda: source_hash)
    return path


def _series(*fields):
    """A `SeriesSpringWing` of float64 array fields: the `_jit` functions trace the values
    instead of baking them in, so `test_optimise.py` and `test_cli_analyses.py` reuse the same
    compiled search (through the session's compilation cache)."""
    return sw.SeriesSpringWing(*(jnp.asarray(x, dtype=jnp.float64) for x in fields))


def _exports(path):
    return sorted(p.name for p in path.glob("*.jaxexport"))


def test_optimise_cli_equals_optimal_stiffness_and_reuses_its_export(capsys, cache_dir):
    argv = ["optimise", "--inertia", INERTIA, "--drag", DRAG, "--loss", LOSS,
            "--motor-amplitude", AMPLITUDE_DEG, "--frequency", FREQUENCY, "--k-min", 0.3,
            "--k-max", 4.0, "--json"]
    code, out, err = cli(argv, capsys)
    assert code == 0, err
    first = json.loads(out)
    stored = _exports(cache_dir)
    assert len(stored) == 1 and stored[0].startswith("optimum-dimensional-efficiency-"), stored

    system = _series(INERTIA, 1.0, DRAG, LOSS, np.deg2rad(AMPLITUDE_DEG), FREQUENCY)
    direct = sw.optimal_stiffness_jit(system, "efficiency", bounds=(0.3, 4.0))
    assert first["converged"] is True and bool(direct.converged)
    for key in ("stiffness", "reduced_stiffness", "gain", "efficiency", "weis_fogh"):
        np.testing.assert_allclose(first[key], float(getattr(direct, key)), rtol=1e-12, atol=0,
                                   err_msg=key)

    # A second run is served by the stored export: nothing is traced again.
    calls = []
    original = _exported.jax.export.export

    def counting(*a, **k):
        calls.append(a)
        return original(*a, **k)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(_exported.jax.export, "export", counting)
        code, out, err = cli(argv, capsys)
    assert code == 0, err
    assert calls == [], "the stored export was traced again"
    assert _exports(cache_dir) == stored
    assert json.loads(out) == first


def test_resonance_cli_equals_resonance(capsys, cache_dir):
    code, out, err = cli(["resonance", "--inertia", INERTIA, "--stiffness", 0.416, "--drag",
                          DRAG, "--loss", LOSS, "--motor-amplitude", AMPLITUDE_DEG, "--json"],
                         capsys)
    assert code == 0, err
    got = json.loads(out)
    assert [p.split("-")[0] for p in _exports(cache_dir)] == ["resonance"]
    system = _series(INERTIA, 0.416, DRAG, LOSS, np.deg2rad(AMPLITUDE_DEG), 1.0)
    direct = sw.resonance_jit(system)
    assert got["converged"] is True and bool(direct.converged)
    for key in ("resonant_frequency", "peak_gain", "quality_factor", "weis_fogh", "efficiency"):
        np.testing.assert_allclose(got[key], float(getattr(direct, key)), rtol=1e-12, atol=0,
                                   err_msg=key)
