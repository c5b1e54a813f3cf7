"""Test configuration: float64, strict dtype and rank promotion, runtime type checks, and the
two tiers (the tests marked `slow` run only with `--slow`, a `-m` expression or `CI=true`).

The package enables float64 on import; doing it here too makes the tests independent of import
order (scipy references and numpy comparisons are built before any package call). Strict dtype
promotion turns any silent int/float, float32/float64 or real/complex mixing in the engine into
an error instead of a quiet loss of precision, and `jax_numpy_rank_promotion = "raise"` does the
same for implicit broadcasting between arrays of different ranks. The public functions and
result types are annotated with jaxtyping shapes and dtypes; the import hook below checks them
at run time (with beartype) in every test, as optimistix does.

Compilation dominates the suite's time, and every process would compile the same programs
(`solve_point`, resonance, optimal springs, the sweep chunk) cold. One persistent XLA
compilation cache per test session, created EMPTY when the session starts and removed when it
ends, is therefore shared by the xdist workers, by the `springwing` subprocesses the tests
start (`SPRINGWING_CACHE_DIR`) and by dask workers (the package hands them the client's cache):
a program compiled by one of them is loaded by the others. It never reads the user's
`~/.cache`. Tests of the cache's own behaviour point `SPRINGWING_CACHE_DIR` at a private folder
of their own. `JAX_COMPILATION_CACHE_DIR`, if set (as `python -m tests.mutation` does, to share
one cache between its mutant runs), is used instead of a fresh folder: the cache key is the
compiled program itself, so a changed source never loads a stale compilation.
"""

import ctypes
import gc
import os
import shutil
import sys
import tempfile

import jax
import pytest
from jaxtyping import install_import_hook

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_dtype_promotion", "strict")
jax.config.update("jax_numpy_rank_promotion", "raise")

# The modules whose annotations are the public contract (models in, results out).
TYPE_CHECKED = [
    "springwing_jax.models.series",
    "springwing_jax.models.parallel",
    "springwing_jax.models.nondimensional",
    "springwing_jax._point",
    "springwing_jax._resonance",
    "springwing_jax._optimise",
]
with install_import_hook(TYPE_CHECKED, "beartype.beartype"):
    import springwing_jax  # noqa: F401
from springwing_jax._cache import use_compilation_cache  # noqa: E402

sys.path.insert(0, os.path.dirname(__file__))

# The session's cache folder, handed from the xdist controller to its workers (which inherit its
# environment: they are started after `pytest_configure`).
SESSION_CACHE = "SPRINGWING_TEST_SESSION_CACHE"


def pytest_configure(config):
    if not hasattr(config, "workerinput"):  # the controller, or the only process with -n 0
        given = os.environ.get("JAX_COMPILATION_CACHE_DIR")
        path = given or tempfile.mkdtemp(prefix="springwing-test-cache-")
        config._springwing_cache_to_remove = None if given else path
        os.environ[SESSION_CACHE] = path
    path = os.environ[SESSION_CACHE]
    # The CLI in-process and in subprocesses persists its compilations and exported functions
    # here instead of ~/.cache.
    os.environ["SPRINGWING_CACHE_DIR"] = path
    use_compilation_cache(path)


def _cpu_times():
    """`(total, steal)` CPU jiffies of the machine from `/proc/stat`, or None (not Linux)."""
    try:
        with open("/proc/stat") as f:
            fields = [int(x) for x in f.readline().split()[1:]]
        return sum(fields[:8]), fields[7]
    except (OSError, ValueError, IndexError):
        return None


_SESSION_CPU = _cpu_times()


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    # The share of the machine's CPU time the hypervisor gave to other machines during the
    # session: on a shared virtual machine the suite's time grows with it.
    if hasattr(config, "workerinput"):
        return
    if not run_slow(config):
        terminalreporter.write_line("the tests marked slow were left out (the default tier); "
                                    "--slow or CI=true runs them too")
    now = _cpu_times()
    if _SESSION_CPU is None or now is None:
        return
    total = now[0] - _SESSION_CPU[0]
    if total > 0:
        steal = 100.0 * (now[1] - _SESSION_CPU[1]) / total
        terminalreporter.write_line(f"CPU steal during the session: {steal:.0f}%")


# Memory. A worker keeps what it compiled (jit caches, loaded executables) and glibc keeps the
# heap its compilations grew to, so over the whole suite a worker's resident memory only grows:
# in a slow-tier run it passed 4.5 GB in 9 minutes (both workers), and a fresh-clone run of the
# whole suite lost a worker to the memory pressure. After every test the freed heap is returned
# to the system (`malloc_trim`), and a worker above `MEMORY_LIMIT` drops its compiled programs
# (`jax.clear_caches`): a later test that needs one again loads it from the session's persistent
# cache instead of compiling it. `SPRINGWING_TEST_MEMORY_LOG=FILE` appends each test's resident
# memory after the release (`pid test MiB`).
MEMORY_LIMIT = float(os.environ.get("SPRINGWING_TEST_MEMORY_LIMIT_GIB", "3")) * 2**30
_MEMORY_LOG = os.environ.get("SPRINGWING_TEST_MEMORY_LOG")


def _resident():
    """This process's resident memory in bytes (Linux), or 0."""
    try:
        with open(f"/proc/{os.getpid()}/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0


try:
    _LIBC = ctypes.CDLL("libc.so.6")  # glibc (Linux); elsewhere nothing is trimmed
except OSError:
    _LIBC = None


def _trim():
    if _LIBC is not None and hasattr(_LIBC, "malloc_trim"):
        _LIBC.malloc_trim(0)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_teardown(item, nextitem):
    yield  # after the test's fixtures are torn down
    _trim()
    if _resident() > MEMORY_LIMIT:
        jax.clear_caches()
        gc.collect()
        _trim()
    if _MEMORY_LOG:
        with open(_MEMORY_LOG, "a") as f:
            f.write(f"{os.getpid()} {item.nodeid} {_resident() / 2**20:.0f}\n")


def pytest_unconfigure(config):
    path = getattr(config, "_springwing_cache_to_remove", None)
    if path:
        shutil.rmtree(path, ignore_errors=True)


# The order in which whole files are handed to the xdist workers (`--dist loadfile` with
# `--no-loadscope-reorder`): the files that take longest first (measured with `--durations`),
# so that the workers finish together instead of one running a long file alone at the end.
# Files not named here follow in their usual order. Speed only: every file runs either way.
LONGEST_FIRST = [
    "test_optimise.py",
    "test_cli_analyses.py",
    "test_gradients_reference.py",
    "test_readme.py",
    "test_figures.py",
    "test_transforms.py",
    "test_sweep.py",
    "test_experiment.py",
    "test_cli.py",
    "test_dynamics.py",
    "test_resonance.py",
    "test_residual.py",
    "test_timeseries.py",
    "test_package.py",
    "test_convergence.py",
    "test_dynamics_sweep.py",
    "test_durability.py",
    "test_rectified.py",
    "test_flow.py",
    "test_floquet.py",
    "test_reference.py",
]


def pytest_addoption(parser):
    parser.addoption("--slow", action="store_true",
                     help="also run the tests marked slow (the whole suite, as .ci/run does)")


def run_slow(config):
    """Whether the slow tier runs: with `--slow`, under CI (`CI=true`, as `.ci/run` runs), or
    when a `-m` expression chooses the tests itself (`-m slow` runs the slow tier alone)."""
    ci = os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")
    return config.getoption("--slow") or ci or bool(config.option.markexpr)


def pytest_collection_modifyitems(config, items):
    # Two tiers. The default run (the README's test command on a developer's machine) leaves
    # out the tests marked `slow`: each compiles a large program of its own (second
    # derivatives, whole analyses inside a sweep chunk, one derivative program per model kind,
    # the figures' data, the convergence study at three step counts) or starts a dask cluster
    # or a subprocess on a copy of the package. The default tier still checks every analysis
    # (point, resonance, optimal spring, step response, flow, sweeps, experiments) against the
    # scipy reference, and forward and reverse derivatives for one model kind; the slow tier
    # adds the other kinds' derivatives and the Floquet modulus's, second derivatives and the
    # minimum-gradient analysis, the resonant step sweeps, the figures, the convergence study,
    # dask and the README example. Under CI the same command runs both.
    if not run_slow(config):
        keep, slow = [], []
        for item in items:
            (slow if item.get_closest_marker("slow") else keep).append(item)
        if slow:
            config.hook.pytest_deselected(items=slow)
            items[:] = keep
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable within a file


# `SPRINGWING_TEST_COMPILE_REPORT=FILE pytest ...`: one JSON line per test with the seconds this
# process spent tracing, lowering and compiling during it (JAX's monitoring events; programs
# compiled in subprocesses are not counted), the process (`pid`) and the persistent-cache keys
# it missed and so compiled (`missed`, from JAX's debug log): a key missed by two processes was
# compiled twice. A tool for keeping the suite fast; off by default.
_COMPILE_REPORT = os.environ.get("SPRINGWING_TEST_COMPILE_REPORT")
if _COMPILE_REPORT:
    import json
    import logging
    import time

    import jax.monitoring

    _SPENT = {}
    _MISSED = []

    class _Misses(logging.Handler):
        def emit(self, record):
            if record.getMessage().startswith("PERSISTENT COMPILATION CACHE MISS"):
                _MISSED.append(str(record.args[-1]))  # (module name, cache key)

    _compiler_log = logging.getLogger("jax._src.compiler")
    _compiler_log.setLevel(logging.DEBUG)
    _compiler_log.addHandler(_Misses())
    _EVENTS = {"/jax/core/compile/jaxpr_trace_duration": "trace",
               "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower",
               "/jax/core/compile/backend_compile_duration": "compile"}

    def _listen(name, seconds, **_):
        if name in _EVENTS:
            key = _EVENTS[name]
            _SPENT[key] = _SPENT.get(key, 0.0) + seconds
            _SPENT[key + "_n"] = _SPENT.get(key + "_n", 0) + 1

    jax.monitoring.register_event_duration_secs_listener(_listen)

    @pytest.hookimpl(hookwrapper=True)
    def pytest_runtest_protocol(item, nextitem):
        _SPENT.clear()
        _MISSED.clear()
        start = time.perf_counter()
        yield
        row = dict(test=item.nodeid, wall=time.perf_counter() - start, **_SPENT,
                   pid=os.getpid(), missed=list(_MISSED))
        with open(_COMPILE_REPORT, "a") as f:
            f.write(json.dumps(row) + "\n")
