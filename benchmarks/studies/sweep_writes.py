"""What the stores cost a sweep: `python -m benchmarks.studies.sweep_writes [N_PER_AXIS]`.

Runs one non-dimensional series sweep over the W2 box (`N_PER_AXIS`^3 points, default 100, so
1e6) in this process with `run_sweep(spec, out)` three ways, after one small warm sweep that
compiles and imports what the stores use: as shipped; with the final Zarr Dataset's block
writes (and its finishing rename) replaced by nothing; and with the work store's chunk writes
replaced by nothing as well. The wall time of each, as points/s, shows what the writes take
from the chunk loop (the W3 gap between the end-to-end and the in-process rates). The variants
run in one process, one after the other, and the patches are undone between them. Nothing is
asserted; the output folder is removed.
"""

import sys
import tempfile
import time
from pathlib import Path

from springwing_jax.sweep import _store, parse_sweep, run_sweep


def _spec(n):
    return parse_sweep(dict(model="series", form="nondimensional", grid=dict(
        weis_fogh=dict(geomspace=[0.5, 10, n]), reduced_stiffness=dict(linspace=[0.3, 3, n]),
        loss=dict(linspace=[0.0, 0.5, n]))))


def _timed(spec, out):
    t, c = time.perf_counter(), time.process_time()
    run_sweep(spec, out, overwrite=True, progress=False)
    wall = time.perf_counter() - t
    return wall, (time.process_time() - c) / wall


def main(n=100):
    spec = _spec(n)
    saved = (_store.FinalZarr._write, _store.FinalZarr.finish, _store.WorkStore.write_chunk,
             _store.WorkStore.verify_chunk)
    variants = {
        "as shipped": {},
        "no final Zarr blocks": dict(final=True),
        "no store writes at all": dict(final=True, work=True),
    }
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "sweep.zarr"
        # Warm-up: compiles the chunk function (the same chunk size) and imports what the
        # stores use (xarray, dask, zarr), so that no variant pays for either.
        run_sweep(_spec(4), Path(tmp) / "warm.zarr", progress=False)
        for name, what in variants.items():
            try:
                if what.get("final"):
                    _store.FinalZarr._write = lambda self, sl, start, stop: None
                    _store.FinalZarr.finish = lambda self: None
                if what.get("work"):
                    _store.WorkStore.write_chunk = lambda self, index, results: None
                    _store.WorkStore.verify_chunk = lambda self, index: True
                wall, cpu = _timed(spec, out)
            finally:
                (_store.FinalZarr._write, _store.FinalZarr.finish, _store.WorkStore.write_chunk,
                 _store.WorkStore.verify_chunk) = saved
            print(f"{name:24s} {spec.size:,} points: {wall:6.2f} s, {spec.size / wall:9,.0f} "
                  f"points/s, process CPU / wall {cpu:.2f}", flush=True)


if __name__ == "__main__":
    from . import print_help_if_asked

    print_help_if_asked(__doc__, sys.argv)
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 100)
