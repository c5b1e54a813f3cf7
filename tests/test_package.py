"""Packaging: the public API, the version, and the packaged quickstart sweep."""

from pathlib import Path

import springwing_jax as sw
from springwing_jax.sweep import load_sweep

ROOT = Path(__file__).resolve().parent.parent


def test_version_and_api():
    assert isinstance(sw.__version__, str) and sw.__version__
    for name in ("SeriesSpringWing", "ParallelSpringWing", "NondimensionalSeries",
                 "NondimensionalParallel", "solve_point", "SolverConfig", "point_timeseries"):
        assert hasattr(sw, name), name


def test_packaged_quickstart_is_the_shipped_one():
    packaged = Path(sw.__file__).parent / "data" / "quickstart.toml"
    assert packaged.read_text() == (ROOT / "sweeps" / "quickstart.toml").read_text()


def test_every_shipped_sweep_parses():
    files = sorted((ROOT / "sweeps").glob("*.toml"))
    assert len(files) >= 4
    for f in files:
        spec = load_sweep(f)
        assert spec.size > 0, f.name
    paper = load_sweep(ROOT / "sweeps" / "paper_experiment.toml")
    assert paper.shape == (3, 3, 12, 18)
    effmap = load_sweep(ROOT / "sweeps" / "efficiency_map.toml")
    assert effmap.shape[1] >= 100 and effmap.shape[2] >= 100
