"""Property-based tests (hypothesis): random sweep files and random command lines.

Whatever a user types, `springwing` either works or prints one `springwing: error: ...` line
and exits with status 2: never a traceback, never a partial output. The commands and their
options are read from the CLI itself, so a new command is fuzzed as soon as it is registered.

Nothing is computed: the functions that would start the work (the sweep runner, the exported
point function, every `*_jit` entry point, the figure, plot and experiment drivers) are
replaced by a stub that raises `Reached`, which counts as "works" (the input was accepted).
The number of examples is bounded so the file runs in seconds.
"""

import math
import os
import sys

import pytest
import typer
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import springwing_jax
from springwing_jax.cli import _app, main
from springwing_jax.sweep import SweepError, parse_sweep

FUZZ = settings(max_examples=int(os.environ.get("SPRINGWING_FUZZ_EXAMPLES", "60")),
                deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])


class Reached(Exception):
    """A command accepted its input and was about to compute."""


def _stub(*args, **kwargs):
    raise Reached


STARTS_WORK = {"sweep": ("run_sweep",), "_exported": ("exported_point",),
               "figures": ("make_all",), "experiment": ("analyse", "compare"),
               "plot": ("heatmap",)}


@pytest.fixture
def no_work(monkeypatch, tmp_path):
    """Stubs for everything that would compute; a fresh, empty working folder."""
    import importlib

    for module_name, names in STARTS_WORK.items():
        try:
            module = importlib.import_module(f"springwing_jax.{module_name}")
        except ImportError:
            continue
        for name in names:
            if hasattr(module, name):
                monkeypatch.setattr(module, name, _stub)
    for module in [m for k, m in sys.modules.items() if k.startswith("springwing_jax")]:
        for name in dir(module):
            if name.endswith("_jit") and callable(getattr(module, name, None)):
                monkeypatch.setattr(module, name, _stub)
    monkeypatch.setenv("SPRINGWING_CACHE_DIR", str(tmp_path / "cache"))
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    return work


def run_cli(argv, capsys):
    """(outcome, stdout, stderr): outcome is an exit status or "reached"."""
    capsys.readouterr()
    try:
        main([str(a) for a in argv])
        outcome = 0
    except SystemExit as exit_:
        outcome = exit_.code
    except Reached:
        outcome = "reached"
    out, err = capsys.readouterr()
    return outcome, out, err


def check_outcome(outcome, out, err, work, before):
    assert "Traceback" not in err, err
    if outcome == "reached" or outcome == 0:
        return
    assert outcome == 2, (outcome, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("springwing: error: "), err
    assert out == "", out
    assert sorted(p.name for p in work.iterdir()) == before, "partial output left behind"


# ------------------------------------------------------------------------------- sweep files

KEYS = ["model", "form", "analysis", "grid", "solver", "output", "colour", ""]
GRID_KEYS = ["inertia", "stiffness", "drag", "loss", "motor_amplitude", "torque_amplitude",
             "frequency", "weis_fogh", "reduced_stiffness", "wingspan"]
SOLVER_KEYS = ["steps", "rtol", "atol", "max_iterations", "residual_tol", "tolerance"]

numbers = st.one_of(
    st.integers(-3, 40), st.integers(-2**63, 2**63 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, 1e300, 0.1, 0.5, 1.0, 2.5, 11.5e-3]),
)
scalars = st.one_of(numbers, st.booleans(), st.text(max_size=8),
                    st.sampled_from(["series", "parallel", "dimensional", "nondimensional",
                                     "resonance", "steady_state", "optimal_gain"]))
counts = st.one_of(st.integers(-2, 6), st.sampled_from([10**9, 10**15, 10**30]),
                   st.floats(0, 10))
ranges = st.builds(lambda kind, a, b, n: {kind: [a, b, n]},
                   st.sampled_from(["linspace", "geomspace", "arange", "logspace"]),
                   numbers, numbers, counts)
grid_values = st.one_of(numbers, st.lists(numbers, max_size=4), ranges,
                        st.dictionaries(st.text(max_size=5), scalars, max_size=2), scalars)
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=3), st.dictionaries(st.text(max_size=5), inner, max_size=3)),
    max_leaves=6)


@st.composite
def sweep_documents(draw):
    """A TOML-shaped dict: mostly the real vocabulary, in any combination and type."""
    doc = {}
    for key in draw(st.lists(st.sampled_from(KEYS), max_size=6, unique=True)):
        if key == "grid":
            doc[key] = draw(st.one_of(
                st.dictionaries(st.sampled_from(GRID_KEYS), grid_values, max_size=7), values))
        elif key == "solver":
            doc[key] = draw(st.one_of(
                st.dictionaries(st.sampled_from(SOLVER_KEYS), numbers, max_size=3), values))
        elif key == "output":
            doc[key] = draw(st.one_of(st.fixed_dictionaries({"chunk_size": counts}), values))
        else:
            doc[key] = draw(scalars)
    return doc


def toml_text(doc):
    """A small TOML writer (scalars, arrays, inline and top-level tables)."""
    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, int):
            return str(v)
        if isinstance(v, float):
            if math.isnan(v):
                return "nan"
            if math.isinf(v):
                return "inf" if v > 0 else "-inf"
            return repr(v)
        if isinstance(v, str):
            return '"' + v.encode("unicode_escape").decode().replace('"', '\\"') + '"'
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return "{" + ", ".join(f"{key(k)} = {value(x)}" for k, x in v.items()) + "}"

    def key(k):
        return k if k and all(c.isalnum() or c in "_-" for c in k) else value(k)

    top = [f"{key(k)} = {value(v)}" for k, v in doc.items() if not isinstance(v, dict)]
    tables = [f"[{key(k)}]\n" + "\n".join(f"{key(a)} = {value(b)}" for a, b in v.items())
              for k, v in doc.items() if isinstance(v, dict)]
    return "\n".join(top) + "\n\n" + "\n\n".join(tables) + "\n"


@FUZZ
@given(doc=sweep_documents())
def test_parse_sweep_accepts_or_names_the_problem(doc):
    """`parse_sweep` of any document returns a spec or raises `SweepError`, nothing else."""
    try:
        spec = parse_sweep(doc)
    except SweepError as err:
        assert str(err) and "\n" not in str(err)
    else:
        assert 1 <= spec.size <= 10**9


@FUZZ
@given(doc=sweep_documents(), encoding=st.sampled_from(["utf-8", "utf-16", "latin-1", "raw"]),
       noise=st.binary(max_size=40))
def test_sweep_file_through_the_cli(no_work, capsys, doc, encoding, noise):
    """`springwing sweep FILE`: the file accepted (the run stub reached), or one error line,
    exit 2, and nothing written. Files in other encodings, or with random bytes, included."""
    text = toml_text(doc)
    path = no_work.parent / "fuzz.toml"
    if encoding == "raw":
        path.write_bytes(noise + text.encode())
    else:
        path.write_bytes(text.encode(encoding, errors="replace"))
    before = sorted(p.name for p in no_work.iterdir())
    outcome, out, err = run_cli(["sweep", path, "--out", "out.zarr"], capsys)
    check_outcome(outcome, out, err, no_work, before)


# ---------------------------------------------------------------------------- command lines


def _commands():
    """`name -> [(flag, kind)]` of every registered command, read from the CLI."""
    group = typer.main.get_command(_app.app)
    out = {}
    for name, command in group.commands.items():
        options = []
        for param in command.params:
            kind = "value"
            flags = [o for o in param.opts + param.secondary_opts if o.startswith("--")]
            if param.param_type_name == "argument":
                options.append((None, kind))
            elif param.is_flag:
                options.extend((f, "flag") for f in flags if f != "--help")
            else:
                options.extend((f, kind) for f in flags[:1])
        out[name] = options
    return out


COMMANDS = _commands()
plausible = st.one_of(
    st.sampled_from(["1", "0.5", "11.5e-3", "0.416", "1.07e-3", "0.1", "30", "2", "16",
                     "series", "parallel", "gain", "efficiency", "out.zarr", "out.png",
                     "missing.toml", "efficiency", "frequency"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-10, 10**6).map(str),
    st.text(max_size=12).filter(lambda s: "\x00" not in s),
)


@st.composite
def command_lines(draw):
    name = draw(st.sampled_from(sorted(COMMANDS)))
    options = COMMANDS[name]
    argv = [name]
    chosen = draw(st.lists(st.sampled_from(options), max_size=8)) if options else []
    for flag, kind in chosen:
        if flag is None:
            argv.append(draw(plausible))
        elif kind == "flag":
            argv.append(flag)
        else:
            argv += [flag, draw(plausible)]
    if draw(st.booleans()):
        argv.append(draw(st.sampled_from(["--no-such-flag", "stray", "--", "-x"])))
    return argv


@FUZZ
@given(argv=command_lines())
def test_any_command_line(no_work, capsys, argv):
    """Any options of any command, with plausible and absurd values: it works (reaches its
    computation) or prints one error line, exit 2, leaving nothing behind."""
    before = sorted(p.name for p in no_work.iterdir())
    outcome, out, err = run_cli(argv, capsys)
    check_outcome(outcome, out, err, no_work, before)


def test_every_command_is_fuzzed():
    """The fuzzer sees the commands the user sees (so new ones are fuzzed automatically)."""
    for name in ("point", "sweep", "plot", "resonance", "optimise"):
        assert name in COMMANDS
    assert springwing_jax.__version__
