"""The documentation site: its API reference covers every public name, its tutorials run and
print what they say, its CLI reference is the app's, and it builds with `mkdocs build --strict`.

The tutorials (`docs/tutorials/*.md`, front matter `execute: true`) are executed by the site's
own hook (`docs/hooks.py`), which the build uses too: each fenced ```python block in order in
one namespace, each `springwing ...` line of a ```bash block in process; a `print(...)  # ...`
line must print the numbers of its comment. Running them compiles the engine's programs, so
those tests and the site build are in the slow tier (the build runs one tutorial, the others
already run one test each: `SPRINGWING_DOCS_EXECUTE`); the checks of the executor itself, of the
API reference's coverage and of the README's links are in the default tier.
"""

import importlib.util
import os
import re
import subprocess
import sys
import zlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
PACKAGE = ROOT / "springwing_jax"


def _hooks():
    spec = importlib.util.spec_from_file_location("springwing_docs_hooks", DOCS / "hooks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


hooks = _hooks()

# --- what must be documented --------------------------------------------------------------------

REEXPORT = re.compile(r"^from (\.+[\w.]*) import (\w+) as \2\b", re.M)
DEFINED = re.compile(r"^(?:def|class) ([A-Za-z]\w*)|^([A-Z][A-Z0-9_]*)\s*=", re.M)
SUBPACKAGES = ("models", "sweep", "experiment", "dynamics")
MODULES = ("physics", "closed_forms", "plot", "style", "continuation")


def _module_source(dotted):
    path = PACKAGE.joinpath(*dotted.split(".")[1:])
    return (path / "__init__.py" if path.is_dir() else path.with_suffix(".py")).read_text()


def public_names():
    """Dotted paths of every public name: the explicit re-exports (`from .x import y as y`) of
    the package and of its public subpackages, and the functions, classes and constants defined
    in its public modules and in `figures`. A root name re-exported from a public subpackage is
    documented under either path: the values are the paths that count."""
    names = set()
    for source, package in [(_module_source("springwing_jax"), "springwing_jax")] + [
            (_module_source(f"springwing_jax.{p}"), f"springwing_jax.{p}") for p in SUBPACKAGES]:
        for origin, name in REEXPORT.findall(source):
            sub = origin.lstrip(".").split(".")[0]
            if package == "springwing_jax" and origin == "." and name in SUBPACKAGES + MODULES:
                continue  # the module itself: its members are listed below or by its package
            if package == "springwing_jax" and sub in SUBPACKAGES:
                names.add(f"springwing_jax.{sub}.{name}")
            else:
                names.add(f"{package}.{name}")
    for module in MODULES + ("figures",):
        source = _module_source(f"springwing_jax.{module}")
        for func, const in DEFINED.findall(source):
            names.add(f"springwing_jax.{module}.{func or const}")
        for _, name in REEXPORT.findall(source):
            names.add(f"springwing_jax.{module}.{name}")
    root = _module_source("springwing_jax")
    also = {f"springwing_jax.{origin.lstrip('.')}.{name}": f"springwing_jax.{name}"
            for origin, name in REEXPORT.findall(root) if origin.lstrip(".") in SUBPACKAGES}
    return {n: {n, also[n]} if n in also else {n} for n in sorted(names)}


def documented_identifiers():
    """The `::: identifier` directives of the API reference pages."""
    found = set()
    for page in (DOCS / "api").glob("*.md"):
        found |= set(re.findall(r"^::: ([\w.]+)\s*$", page.read_text(), re.M))
    return found


def test_the_public_names_are_found():
    """The scan finds the names a user reaches first (a scan that found nothing would pass
    the coverage test below vacuously)."""
    names = public_names()
    for expected in ("springwing_jax.solve_point", "springwing_jax.models.SeriesSpringWing",
                     "springwing_jax.dynamics.simulate", "springwing_jax.sweep.run_sweep",
                     "springwing_jax.experiment.analyse_trial",
                     "springwing_jax.physics.added_mass_inertia", "springwing_jax.figures.make_all",
                     "springwing_jax.style.OKABE_ITO",
                     "springwing_jax.plot.heatmap", "springwing_jax.models.ParameterError"):
        assert expected in names, expected
    assert len(names) > 100


def test_every_public_name_is_in_the_api_reference():
    documented = documented_identifiers()
    modules = {d for d in documented if d.rsplit(".", 1)[-1] in MODULES}
    missing = [n for n, paths in public_names().items()
               if not paths & documented and n.rsplit(".", 1)[0] not in modules]
    assert not missing, f"not in docs/api/*.md: {missing}"


# --- the executor ------------------------------------------------------------------------------


def test_a_checked_print_must_match(tmp_path):
    page = "```python\nx = 1.26\nprint(x, 'Hz')  # 1.26 Hz\nprint(f'{x:.1f}')  # 1.3\n```\n"
    outputs, figures = hooks.execute(page, "ok", tmp_path)
    assert outputs == ["1.26 Hz\n1.3\n"] and figures == []
    for wrong in ("1.4 Hz", "1.26 s", "1.26", "1.25 Hz"):
        bad = f"```python\nprint(1.26, 'Hz')  # {wrong}\n```\n"
        with pytest.raises(hooks.TutorialError, match="the page says"):
            hooks.execute(bad, "bad", tmp_path)


def test_a_failing_block_fails_the_page(tmp_path):
    with pytest.raises(hooks.TutorialError, match="ZeroDivisionError"):
        hooks.execute("```python\n1 / 0\n```\n", "bad", tmp_path)
    with pytest.raises(hooks.TutorialError, match="exited 2"):
        hooks.execute("```bash\nspringwing point --inertia -1\n```\n", "bad", tmp_path)


def test_outputs_and_figures_of_a_page(tmp_path):
    page = ("Text\n\n```python\nimport matplotlib\nmatplotlib.use('Agg')\n"
            "import matplotlib.pyplot as plt\nfig = plt.figure()\nfig.savefig('a.png')\n"
            "print('drawn')\n```\n\n```shell\nnot run\n```\n")
    outputs, figures = hooks.execute(page, "figure", tmp_path)
    assert outputs == ["drawn\n"] and [f.name for f in figures] == ["a.png"]
    shown = hooks.with_outputs(page, outputs)
    assert "```\n\n```text\ndrawn\n```" in shown and "not run" in shown


def test_cli_reference_lists_every_command_and_option():
    import typer.main

    from springwing_jax.cli import _app

    text = hooks.cli_reference()
    group = typer.main.get_command(_app.app)
    ctx = group.make_context("springwing", [], resilient_parsing=True)
    commands = group.list_commands(ctx)
    assert {"point", "sweep", "plot", "resonance", "optimise", "analyze", "compare", "step",
            "figures"} <= set(commands)
    for name in commands:
        assert f"## `springwing {name}`" in text
        for param in group.get_command(ctx, name).params:
            for opt in getattr(param, "opts", []):
                if opt.startswith("--") and opt != "--help":
                    assert f"`{opt}" in text, (name, opt)


# --- the pages ----------------------------------------------------------------------------------

TUTORIALS = sorted(p.name for p in (DOCS / "tutorials").glob("*.md"))


def _nav_pages():
    return re.findall(r":\s*([\w/.-]+\.md)\s*$", (ROOT / "mkdocs.yml").read_text(), re.M)


def test_every_page_is_in_the_nav_and_every_tutorial_is_executed():
    pages = {p.relative_to(DOCS).as_posix() for p in DOCS.rglob("*.md")}
    assert pages == set(_nav_pages())
    for name in TUTORIALS:
        text = (DOCS / "tutorials" / name).read_text()
        assert re.match(r"---\nexecute: true\n---\n", text), name
        assert "```python" in text, name


def test_readme_is_a_front_door():
    """Under 300 lines, and every relative link in it leads to a file of the repository."""
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) < 300
    links = re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", readme)
    assert any(link.startswith("docs/tutorials/") for link in links)
    for link in links:
        if not link.startswith("http"):
            assert (ROOT / link).exists(), link


def test_the_repository_stands_alone():
    """No page, docstring or README line points outside the repository's own files."""
    texts = [ROOT / "README.md", ROOT / "mkdocs.yml", *DOCS.rglob("*.md"), *DOCS.rglob("*.py"),
             *PACKAGE.rglob("*.py")]
    for path in texts:
        assert "../shared" not in path.read_text(), path


# --- executed: the slow tier --------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("name", TUTORIALS)
def test_tutorial_runs(name, tmp_path):
    """Every block runs, every checked print agrees, and every figure the page shows is one its
    code wrote."""
    text = (DOCS / "tutorials" / name).read_text()
    _, figures = hooks.execute(text, f"tutorials/{name}", tmp_path)
    shown = {m for m in re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", text)}
    assert shown, f"{name} shows no figure"
    assert shown <= {f.as_posix() for f in figures}, (shown, figures)


def _inventory(site):
    data = (site / "objects.inv").read_bytes()
    body = data.split(b"\n", 4)[4]
    return {line.split(" ", 1)[0] for line in zlib.decompress(body).decode().splitlines()}


@pytest.mark.slow
def test_site_builds_strict(tmp_path):
    """`mkdocs build --strict` (no warning, no broken link or reference), with every public name
    in the API reference's inventory, the CLI reference rendered, and the one tutorial it runs
    (the others run in `test_tutorial_runs`) with its outputs and generated figures."""
    if importlib.util.find_spec("mkdocs") is None:
        if os.environ.get("CI"):
            pytest.fail('the docs extra is not installed: pip install -e ".[docs]"')
        pytest.skip('the docs extra is not installed: pip install -e ".[docs]"')
    site = tmp_path / "site"
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1",
               SPRINGWING_DOCS_EXECUTE="tutorials/efficiency-map.md")
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q",
                           "-d", str(site)], cwd=ROOT, env=env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-4000:]
    inventory = _inventory(site)
    missing = [n for n, paths in public_names().items() if not paths & inventory]
    assert not missing, f"not in the built API reference: {missing}"
    cli_page = (site / "cli" / "index.html").read_text()
    assert "## `springwing" not in cli_page and "springwing sweep" in cli_page
    # A page is a folder (tutorials/NAME/index.html); its figures lie in tutorials/.
    tutorials = site / "tutorials"
    page = (tutorials / "efficiency-map" / "index.html").read_text()
    assert "576 of 576 points converged" in page
    for figure in ("efficiency_map.png", "small_map_cli.png"):
        assert (tutorials / figure).stat().st_size > 10_000, figure
    not_run = (tutorials / "resonance" / "index.html").read_text()
    assert "Built without running this page" in not_run
    assert 0 < (tutorials / "gain_curve.png").stat().st_size < 1000  # the placeholder
