"""Packaging and structure: the public API, the version, the packaged quickstart sweep, the
single definition of the observables, and the absence of import cycles."""

import ast
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import springwing_jax as sw
from springwing_jax.sweep import load_sweep

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "springwing_jax"

PUBLIC = (
    "SeriesSpringWing", "ParallelSpringWing", "NondimensionalSeries", "NondimensionalParallel",
    "solve_point", "solve_point_jit", "steady_state", "point_timeseries", "SolverConfig",
    "Status", "PointResult", "SteadyState", "observables", "Observable",
    "resonance", "resonance_jit", "Resonance", "polyfit_resonance", "sampled_gains",
    "optimal_stiffness", "optimal_stiffness_jit", "StiffnessOptimum",
    "minimum_gradient_stiffness", "minimum_gradient_stiffness_jit", "MinimumGradient",
    "efficiency_gradient", "closed_forms", "physics",
)


def test_version_and_api():
    assert isinstance(sw.__version__, str) and sw.__version__
    missing = [name for name in PUBLIC if not hasattr(sw, name)]
    assert not missing, missing


def test_jit_twins_follow_the_naming_rule():
    # Every public `<name>_jit` is the jitted twin of a public, un-jitted `<name>`, made by
    # `jit_twin` (all twins share its wrapper's code; test_transforms.py tests what it does).
    import springwing_jax.experiment
    from springwing_jax._twins import jit_twin

    code = jit_twin(lambda: None).__code__
    found = 0
    for mod in (sw, sw.dynamics, springwing_jax.experiment):
        for name in dir(mod):
            if name.endswith("_jit") and not name.startswith("_"):
                assert hasattr(mod, name.removesuffix("_jit")), name
                assert getattr(mod, name).__code__ is code, f"{mod.__name__}.{name}"
                found += 1
    assert found >= 7


def test_one_packaged_quickstart_and_every_shipped_sweep_parses():
    assert not (ROOT / "sweeps" / "quickstart.toml").exists()
    quick = load_sweep(PACKAGE / "data" / "quickstart.toml")
    assert quick.size == 432
    files = sorted((ROOT / "sweeps").rglob("*.toml"))
    assert len(files) >= 4
    for f in files:
        assert load_sweep(f).size > 0, f.name
    assert load_sweep(ROOT / "sweeps" / "paper_experiment.toml").shape == (3, 3, 12, 18)
    effmap = load_sweep(ROOT / "sweeps" / "efficiency_map.toml")
    assert effmap.shape[1] >= 100 and effmap.shape[2] >= 100


def _module_name(path):
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path):
    """The package modules imported at module level (not inside functions) by `path`."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    tree = ast.parse(path.read_text())
    found = set()
    for node in tree.body:  # module level only: function-local imports defer on purpose
        nodes = [node]
        if isinstance(node, (ast.Try, ast.If)):
            nodes = list(ast.walk(node))
        for n in nodes:
            if isinstance(n, ast.ImportFrom):
                if n.level:
                    base = package.split(".")
                    base = base[: len(base) - (n.level - 1)]
                    mod = ".".join(base + ([n.module] if n.module else []))
                else:
                    mod = n.module or ""
                for alias in n.names:
                    sub = f"{mod}.{alias.name}"
                    found.add(sub if (ROOT / Path(*sub.split("."))).with_suffix(".py").exists()
                              or (ROOT / Path(*sub.split(".")) / "__init__.py").exists() else mod)
            elif isinstance(n, ast.Import):
                found.update(a.name for a in n.names)
    return {m for m in found if m.startswith("springwing_jax")}


def test_no_import_cycles():
    graph = {_module_name(p): _imports(p) for p in PACKAGE.rglob("*.py")}
    # A package's __init__ imports its submodules; a submodule importing a sibling goes through
    # the package, which is not a cycle of definitions. Edges to a parent package are dropped.
    for mod, deps in graph.items():
        graph[mod] = {d for d in deps if d in graph and not mod.startswith(d + ".")}
    state, stack = {}, []

    def visit(m):
        state[m] = "open"
        stack.append(m)
        for d in graph[m]:
            if state.get(d) == "open":
                raise AssertionError("import cycle: " + " -> ".join(stack[stack.index(d):] + [d]))
            if d not in state:
                visit(d)
        stack.pop()
        state[m] = "done"

    for m in sorted(graph):
        if m not in state:
            visit(m)


DUMMY_FIELD = '''    dummy_observable: Float[Array, "*batch"] = observable(
        "rad", "twice the wing amplitude (a test's dummy observable)")
'''


@pytest.mark.slow  # a subprocess on a copy of the package: compiles from scratch
def test_a_new_observable_is_one_edit(tmp_path):
    """Add one field with `observable(...)` metadata and its computation to a copy of the
    package: it appears in a sweep's Dataset, the CLI's JSON and the exported point function."""
    copy = tmp_path / "springwing_jax"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    point = copy / "_point.py"
    text = point.read_text()
    anchor = '    energy_residual: Float[Array, "*batch"] = observable('
    compute = "        energy_residual=obs.energy_residual,\n"
    assert text.count(anchor) == 1 and text.count(compute) == 1
    text = text.replace(anchor, DUMMY_FIELD + anchor)
    text = text.replace(compute, compute + "        dummy_observable=2 * scale * obs.amplitude,\n")
    point.write_text(text)
    script = f'''
import json, sys
import springwing_jax as sw
assert sw.__file__.startswith({str(tmp_path)!r}), sw.__file__
from springwing_jax.cli import main
from springwing_jax._exported import exported_point
from springwing_jax.sweep import parse_sweep, run_sweep
spec = parse_sweep(dict(model="series", form="nondimensional",
                        grid=dict(weis_fogh=[2.0, 3.0], reduced_stiffness=1.2, loss=0.1),
                        output=dict(chunk_size=2)))
ds = run_sweep(spec, progress=False)
exp = exported_point("series", "nondimensional")(dict(weis_fogh=3.0, reduced_stiffness=1.2,
                                                      loss=0.1))
print(json.dumps(dict(sweep=ds["dummy_observable"].values.tolist(),
                      unit=ds["dummy_observable"].attrs.get("units"),
                      exported=exp["dummy_observable"])))
main(["point", "--weis-fogh", "3", "--reduced-stiffness", "1.2", "--loss", "0.1", "--json"])
'''
    env = dict(os.environ, PYTHONPATH=str(tmp_path), JAX_PLATFORMS="cpu",
               SPRINGWING_CACHE_DIR=str(tmp_path / "cache"))
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          env=env, cwd=tmp_path, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    first, rest = proc.stdout.split("\n", 1)
    got = json.loads(first)
    cli = json.loads(rest)
    assert got["unit"] == "rad"
    # Non-dimensional points have unit wing amplitude, so the dummy is 2 everywhere.
    assert all(abs(v - 2.0) < 1e-9 for v in got["sweep"])
    assert abs(got["exported"] - 2.0) < 1e-9
    assert abs(cli["dummy_observable"] - 2.0) < 1e-9


@pytest.mark.slow  # two collections in subprocesses; it runs where the slow tier must (CI)
def test_slow_tier_is_left_out_by_default_and_runs_under_ci():
    """The README's test command leaves out the tests marked `slow`; with `CI=true` (what
    `.ci/run` sets) the same command collects them too (`tests/conftest.py`)."""
    files = ["tests/test_convergence.py", "tests/test_closed_forms.py"]  # all slow / none slow

    def collected(ci):
        env = dict(os.environ, CI=ci)
        proc = subprocess.run([sys.executable, "-m", "pytest", "--co", "-q", "-n", "0", *files],
                              cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
        return {line.split("::")[0] for line in proc.stdout.splitlines() if "::" in line}

    assert collected(ci="false") == {"tests/test_closed_forms.py"}
    assert collected(ci="true") == set(files)
