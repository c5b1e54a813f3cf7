"""Compiled executables kept between processes (`springwing_jax._executables`).

A warm start must load the stored program without calling `make` (no trace, no lowering), give
the same results as compiling, and fall back to compiling on any problem with the stored file;
the key must change with the compile options. The programs here are tiny (compiled in
milliseconds); the interactive commands and the sweep's use of them are tested end to end in
test_cli_analyses.py and test_sweep.py.
"""

import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np

from springwing_jax import _executables

X = jax.ShapeDtypeStruct((3,), jnp.float64)


def _maker(scale, calls):
    def make():
        calls.append(scale)
        return jax.jit(lambda x: scale * jnp.sin(x))
    return make


def test_second_load_skips_make_and_matches(tmp_path):
    calls = []
    first = _executables.compiled(_maker(2.0, calls), (X,), "probe", tmp_path)
    assert calls == [2.0] and len(list(tmp_path.glob("exe-*.jaxexe"))) == 1
    assert _executables.stored("probe", tmp_path)
    # Another maker under the same key: the stored program (2 sin x) is loaded, make not called.
    again = _executables.compiled(_maker(5.0, calls), (X,), "probe", tmp_path)
    assert calls == [2.0]
    x = np.array([0.1, 0.2, 0.3])
    np.testing.assert_array_equal(np.asarray(again(x)), np.asarray(first(x)))
    np.testing.assert_allclose(np.asarray(again(x)), 2.0 * np.sin(x), rtol=1e-15)


def test_a_fresh_process_loads_the_stored_program(tmp_path):
    """What the CLI relies on: a later interpreter loads what an earlier one stored."""
    code = (
        "import sys, jax, jax.numpy as jnp, numpy as np\n"
        "jax.config.update('jax_enable_x64', True)\n"
        "from springwing_jax import _executables\n"
        "calls = []\n"
        "def make():\n"
        "    calls.append(1)\n"
        "    return jax.jit(lambda x: 3.0 * jnp.cos(x))\n"
        "f = _executables.compiled(make, (jax.ShapeDtypeStruct((3,), jnp.float64),), 'p',\n"
        "                          sys.argv[1])\n"
        "print(len(calls), repr(float(np.asarray(f(np.array([0.1, 0.2, 0.3])))[1])))\n")
    outs = [subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True,
                           text=True, check=True).stdout.split() for _ in range(2)]
    assert outs[0][0] == "1" and outs[1][0] == "0"  # compiled, then loaded
    assert outs[0][1] == outs[1][1] == repr(float(3.0 * np.cos(0.2)))


def test_a_program_in_jaxs_own_cache_is_stored_whole(tmp_path):
    """An executable JAX loads from its persistent cache serialises without its machine code
    (a later process then fails to run it), so a program already in that cache but not stored
    here must be compiled afresh before it is stored. Three interpreters: the first fills JAX's
    cache, the second stores the executable (JAX's cache would hit), the third loads and runs
    it."""
    code = (
        "import sys, jax, jax.numpy as jnp, numpy as np\n"
        "jax.config.update('jax_enable_x64', True)\n"
        "from springwing_jax._cache import use_compilation_cache\n"
        "from springwing_jax import _executables\n"
        "use_compilation_cache(sys.argv[1] + '/jax')\n"
        "fn = jax.jit(lambda x: 3.0 * jnp.cos(x))\n"
        "x = jax.ShapeDtypeStruct((3,), jnp.float64)\n"
        "if sys.argv[2] == 'jit':\n"
        "    print(repr(float(np.asarray(fn(np.array([0.1, 0.2, 0.3])))[1])))\n"
        "else:\n"
        "    f = _executables.compiled(lambda: fn, (x,), 'p', sys.argv[1] + '/exe')\n"
        "    print(repr(float(np.asarray(f(np.array([0.1, 0.2, 0.3])))[1])))\n")
    (tmp_path / "exe").mkdir()
    outs = [subprocess.run([sys.executable, "-c", code, str(tmp_path), step],
                           capture_output=True, text=True) for step in ("jit", "store", "load")]
    assert all(o.returncode == 0 for o in outs), [o.stderr[-500:] for o in outs]
    assert list((tmp_path / "jax").iterdir())  # JAX's cache holds the program
    assert len({o.stdout.strip() for o in outs}) == 1
    assert outs[2].stdout.strip() == repr(float(3.0 * np.cos(0.2)))


def test_corrupt_file_compiles_again_and_is_rewritten(tmp_path):
    calls = []
    _executables.compiled(_maker(2.0, calls), (X,), "probe", tmp_path)
    (path,) = tmp_path.glob("exe-*.jaxexe")
    path.write_bytes(b"not an executable")
    f = _executables.compiled(_maker(4.0, calls), (X,), "probe", tmp_path)
    assert calls == [2.0, 4.0]
    np.testing.assert_allclose(np.asarray(f(np.ones(3))), 4.0 * np.sin(np.ones(3)), rtol=1e-15)
    assert path.read_bytes() != b"not an executable"
    # ... and the rewritten file serves the next load.
    g = _executables.compiled(_maker(9.0, calls), (X,), "probe", tmp_path)
    assert calls == [2.0, 4.0]
    np.testing.assert_allclose(np.asarray(g(np.ones(3))), 4.0 * np.sin(np.ones(3)), rtol=1e-15)


def test_key_names_the_compile_options(tmp_path):
    calls = []
    _executables.compiled(_maker(2.0, calls), (X,), "probe", tmp_path)
    options = {"xla_cpu_enable_fast_math": False}
    _executables.compiled(_maker(2.0, calls), (X,), "probe", tmp_path, options)
    assert calls == [2.0, 2.0] and len(list(tmp_path.glob("exe-*.jaxexe"))) == 2
    assert _executables.stored("probe", tmp_path, options)
    assert not _executables.stored("other", tmp_path, options)


def test_without_a_cache_nothing_is_stored(tmp_path):
    calls = []
    for _ in range(2):
        f = _executables.compiled(_maker(2.0, calls), (X,), "probe", None)
    assert calls == [2.0, 2.0] and not any(tmp_path.iterdir())
    assert not _executables.stored("probe", None)
    np.testing.assert_allclose(np.asarray(f(np.ones(3))), 2.0 * np.sin(np.ones(3)))


def test_unwritable_cache_still_compiles(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    calls = []
    f = _executables.compiled(_maker(2.0, calls), (X,), "probe", blocker / "cache")
    np.testing.assert_allclose(np.asarray(f(np.ones(3))), 2.0 * np.sin(np.ones(3)))
    assert calls == [2.0] and sorted(tmp_path.iterdir()) == [blocker]


def test_prepare_first_step_does_not_make_on_a_hit(tmp_path):
    calls = []
    _executables.compiled(_maker(2.0, calls), (X,), "probe", tmp_path)
    finish = _executables.prepare(_maker(7.0, calls), (X,), "probe", tmp_path)
    assert calls == [2.0]  # nothing traced or lowered in the first step
    f = finish()
    assert calls == [2.0]
    np.testing.assert_allclose(np.asarray(f(np.ones(3))), 2.0 * np.sin(np.ones(3)))
    # On a miss the first step lowers (make called), the second compiles and stores.
    finish = _executables.prepare(_maker(7.0, calls), (X,), "fresh", tmp_path)
    assert calls == [2.0, 7.0] and not _executables.stored("fresh", tmp_path)
    finish()
    assert _executables.stored("fresh", tmp_path)
