"""Compiled programs kept between processes, so that a warm start neither traces nor lowers.

JAX's persistent compilation cache skips XLA's compilation, but a process must still lower its
function to StableHLO to find the cache entry: for the exported solver functions (`_exported`,
the sweep's chunk function) that costs a few tenths of a second of every start, most of a warm
`springwing resonance`. Here the compiled executable itself is stored beside that cache
(`jax.experimental.serialize_executable`) under a key that names everything the program depends
on, and a later process loads it without lowering (`python -m benchmarks.sweep_startup` times
the step).

A stored executable is always one XLA compiled in that process, never one JAX loaded from its
own persistent cache: those serialise without their machine code. So a program that is in
JAX's cache but not here is compiled once more (seconds), then loaded from here.

The key is the caller's (which already names the function, its static settings, the package
and JAX versions and a hash of the package's sources) plus the jaxlib version, the backend and
device kind, and the compile options. XLA:CPU also checks, when it loads an executable, that it
was compiled for this machine's instruction set, and refuses it otherwise. Any problem with a
stored file (missing, stale, corrupt, refused) compiles instead and stores the result; an
unwritable cache only skips the store. The stored files are trusted as JAX's own cache is: they
hold machine code.
"""

import hashlib
import os
import pickle
import threading
from pathlib import Path

import jax
import jaxlib


def _path(key, compiler_options, cache_dir):
    device = jax.devices()[0]
    full = repr((key, jaxlib.__version__, device.platform, device.device_kind,
                 sorted((compiler_options or {}).items())))
    return Path(cache_dir) / f"exe-{hashlib.sha256(full.encode()).hexdigest()[:24]}.jaxexe"


def _load(path):
    from jax.experimental.serialize_executable import deserialize_and_load

    payload, in_tree, out_tree = pickle.loads(path.read_bytes())
    return deserialize_and_load(payload, in_tree, out_tree)


def _store(path, compiled):
    from jax.experimental.serialize_executable import serialize

    tmp = path.with_name(f"{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")
    try:
        tmp.write_bytes(pickle.dumps(serialize(compiled)))
        tmp.replace(path)
    except Exception:  # noqa: BLE001 - an unwritable cache must not stop the run
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass


def stored(key, cache_dir, compiler_options=None):
    """Whether an executable is stored under `key` (it may still fail to load)."""
    return cache_dir is not None and _path(key, compiler_options, cache_dir).is_file()


def prepare(make, args, key, cache_dir, compiler_options=None):
    """The compiled program of `make()` (a jitted function) at `args` (arrays or
    `jax.ShapeDtypeStruct`s), in two steps: this call does what holds Python's lock (the
    lowering, when nothing is stored under `key`), and the function of no arguments it returns
    does the rest (loading the stored executable, or XLA's compilation through the persistent
    cache, then storing it), which mostly does not. Without `cache_dir` nothing is stored.

    `make` is only called when nothing usable is stored, so an exported function need not even
    be deserialised on a warm start. `compiler_options` must be those `make()` compiles with:
    they are part of the key.
    """
    path = _path(key, compiler_options, cache_dir) if cache_dir is not None else None
    if path is not None and path.is_file():
        def load():
            try:
                return _load(path)
            except Exception:  # noqa: BLE001 - stale, corrupt or refused: compile again
                return _compile(make().lower(*args), path)
        return load
    lowered = make().lower(*args)
    return lambda: _compile(lowered, path)


def _compile(lowered, path):
    if path is None:
        return lowered.compile()
    # An executable that JAX loaded from its persistent cache serialises without its machine
    # code (XLA:CPU then fails to find its functions when it runs), so the one stored here is
    # compiled afresh, with that cache off for this thread. Where that switch is missing (a
    # later JAX), nothing is stored.
    uncached = _without_persistent_cache()
    if uncached is None:
        return lowered.compile()
    with uncached:
        compiled = lowered.compile()
    _store(path, compiled)
    return compiled


def _without_persistent_cache():
    try:
        from jax._src import config

        return config.enable_compilation_cache(False)
    except Exception:  # noqa: BLE001 - a JAX without the thread-local switch
        return None


def compiled(make, args, key, cache_dir, compiler_options=None):
    """`prepare(...)()`: the compiled program, in one step."""
    return prepare(make, args, key, cache_dir, compiler_options)()
