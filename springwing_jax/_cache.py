"""JAX's persistent compilation cache, set up one way for the CLI, its dask workers and the
benchmarks."""

import os
from pathlib import Path


def user_cache_dir(name="springwing-jax"):
    """`$XDG_CACHE_HOME/NAME`, or `~/.cache/NAME`."""
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / name


def use_compilation_cache(path):
    """Persist every XLA compilation of this process in `path` (created if missing), however
    short, so that a later process skips compiling.

    **Returns:** the folder as a string, or None if it cannot be created (the process then
    compiles without a cache).
    """
    import jax

    try:
        Path(path).mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return str(path)
