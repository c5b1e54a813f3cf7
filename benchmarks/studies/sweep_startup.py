"""Where a sweep's start-up goes: `python -m benchmarks.studies.sweep_startup [N_PER_AXIS]`.

Runs `springwing sweep` on a non-dimensional series grid over the W2 box (`N_PER_AXIS`^3
points, default 47, about 1e5) as a subprocess, twice with the same temporary compilation
cache (the first run fills it; only the second, warm run is reported), with the package's
sweep steps wrapped to note when each starts and ends and on which thread. It prints the
timeline of the warm run up to the third chunk stored, then the spans a user waits through:
the interpreter and imports, reading the sweep file and setting up the work store, lowering
the exported chunk function, loading its executable from the cache (the writer thread starts
between the two: importing zarr and writing the final store's layout run while the executable
loads), the first dispatch, and the first chunk stored. Next to them it times
`python -c "import jax"`, the floor of any start-up. Nothing is asserted; the output and the
cache are removed.
"""

import os
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

from ..w3_sweep_scaling import import_floor, nondimensional_toml

# Run in the sweep's process: wraps the steps with timestamps (seconds since the interpreter
# started the script) and prints them as `@ seconds thread what` on stderr at the end.
_TIMED = textwrap.dedent("""
    import sys, threading, time
    T0 = time.perf_counter()
    EVENTS = [(0.0, "MainThread", "interpreter up")]

    def note(what):
        EVENTS.append((time.perf_counter() - T0, threading.current_thread().name, what))

    from springwing_jax.cli import main
    note("CLI imported")
    from springwing_jax.sweep import _chunks, _run, _store

    def wrapped(owner, name, label):
        f = getattr(owner, name)

        def g(*a, **k):
            note(label + " >")
            try:
                return f(*a, **k)
            finally:
                note(label + " <")
        setattr(owner, name, g)

    original_prepare = _chunks.prepare

    def prepare(spec):
        note("lower >")
        compile_chunk = original_prepare(spec)
        note("lower <")

        def compiled():
            note("compile >")
            try:
                return compile_chunk()
            finally:
                note("compile <")
        return compiled
    _chunks.prepare = prepare
    wrapped(_chunks, "dispatch", "dispatch")
    wrapped(_chunks, "collect", "collect")
    wrapped(_store.FinalZarr, "start", "writer start")
    wrapped(_store.WorkStore, "write_chunk", "chunk stored")
    original_create = _store.WorkStore.create.__func__

    def create(cls, *a, **k):
        note("work store >")
        try:
            return original_create(cls, *a, **k)
        finally:
            note("work store <")
    _store.WorkStore.create = classmethod(create)
    _run.dispatch = _chunks.dispatch
    try:
        main(sys.argv[1:])
    finally:
        note("done")
        for t, thread, what in EVENTS:
            print(f"@ {t:.4f} {thread} {what}", file=sys.stderr)
""")


def _run(toml, out, cache):
    env = dict(os.environ, SPRINGWING_CACHE_DIR=str(cache))
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", _TIMED, "sweep", str(toml), "--out", str(out),
                           "--overwrite", "--no-progress"], capture_output=True, text=True,
                          env=env)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"springwing sweep failed: {proc.stderr[-2000:]}")
    events = []
    for line in proc.stderr.splitlines():
        if line.startswith("@ "):
            _, t, thread, what = line.split(" ", 3)
            events.append((float(t), thread, what))
    return wall, events


def _first(events, what, thread=None):
    return next(t for t, th, w in events if w == what and (thread is None or th == thread))


def main(n=47):
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        toml = tmp / "grid.toml"
        toml.write_text(nondimensional_toml(n, n, n))
        _run(toml, tmp / "out.zarr", tmp / "cache")  # fills the cache
        wall, events = _run(toml, tmp / "out.zarr", tmp / "cache")
    stored = [t for t, _, w in events if w == "chunk stored <"]
    print(f"warm `springwing sweep`, {n ** 3:,} points: {wall:.2f} s wall "
          f"(process start to exit)\n")
    print("timeline (s since the interpreter ran the script; to the third chunk stored)")
    shown = {}
    for t, thread, what in events:
        shown[what] = shown.get(what, 0) + 1
        if t <= (stored[2] if len(stored) > 2 else float("inf")) and shown[what] <= 3:
            print(f"  {t:7.3f}  {thread:18s} {what}")
    imported = _first(events, "CLI imported")
    lower_in, lower_out = _first(events, "lower >"), _first(events, "lower <")
    compile_in, compile_out = _first(events, "compile >"), _first(events, "compile <")
    dispatch_in, dispatch_out = _first(events, "dispatch >"), _first(events, "dispatch <")
    writer_in, writer_out = _first(events, "writer start >"), _first(events, "writer start <")
    floor = import_floor()
    print("\nspans")
    print(f"  interpreter and imports (to the CLI imported)     {imported:6.2f} s")
    print(f"  sweep file, checks, work store (to the lowering)  {lower_in - imported:6.2f} s")
    print(f"  lowering the exported chunk function              {lower_out - lower_in:6.2f} s")
    print(f"  its executable loaded from the cache              {compile_out - compile_in:6.2f}"
          " s")
    print(f"  writer start (imports, final layout; concurrent)  {writer_out - writer_in:6.2f} s")
    print(f"  first dispatch                                    {dispatch_out - dispatch_in:6.2f}"
          " s")
    print(f"  first chunk stored at                             {stored[0]:6.2f} s")
    print(f"  python -c 'import jax' (median of 3)              {floor:6.2f} s")


if __name__ == "__main__":
    from . import print_help_if_asked

    print_help_if_asked(__doc__, sys.argv)
    main(*(int(a) for a in sys.argv[1:]))
