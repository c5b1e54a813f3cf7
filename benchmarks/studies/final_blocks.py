"""The final Zarr store's blocks written through zarr and as block files:
`python -m benchmarks.studies.final_blocks [--points 100000] [--rounds 5]`.

Solves W3's non-dimensional and dimensional grids of `--points` points in memory, stores their
chunks in a work store (`WorkStore.write_chunk`, as a sweep does), then writes the whole final
Zarr store from them (`FinalZarr.start`, then `chunk_done` for every chunk: each block made
from the stored chunks, written, read back and compared) and finishes it (`FinalZarr.finish`:
every file fsynced, the store renamed), `--rounds` times each of three ways, in turn (the order
rotating from round to round): every block through zarr's array machinery
(`array[sl] = values`, `array[sl]`), as the block files the sweep writes
(`sweep/_blockfiles.py`), and as block files without asking the kernel to start writing each
one back at once (`_start_writeback`). Prints per form the blocks and megabytes, the wall and
process CPU milliseconds of the writing (median [min-max]; zarr encodes on threads of its
own, so CPU is the whole process's) and the wall milliseconds of the finishing, and whether
the ways' stores hold the same files, byte for byte. Nothing is asserted on the speeds.
"""

import argparse
import resource
import statistics
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

from springwing_jax.sweep import _blockfiles, _store, parse_sweep, run_sweep

from ..w3_sweep_scaling import sweep_toml


def _cpu():
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def _write_final(store, out, way):
    real_files, real_writeback = _blockfiles.block_files, _blockfiles._start_writeback
    if way == "through zarr":
        _blockfiles.block_files = lambda root, dtype: None
    elif way == "block files, no early writeback":
        _blockfiles._start_writeback = lambda fd: None
    try:
        final = _store.FinalZarr(store, out)
        t, c = time.perf_counter(), _cpu()
        final.start(())
        final.chunk_done(*range(len(_store.chunk_starts(store.spec))))
        wall, cpu = time.perf_counter() - t, _cpu() - c
        files = _files(final.path)
        t = time.perf_counter()
        final.finish()
        return final, files, wall, cpu, time.perf_counter() - t
    finally:
        _blockfiles.block_files = real_files
        _blockfiles._start_writeback = real_writeback


WAYS = ("through zarr", "block files", "block files, no early writeback")


def _files(root):
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=100_000, choices=(100_000, 1_000_000))
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args(argv)
    for form in ("nondimensional", "dimensional"):
        spec = parse_sweep(tomllib.loads(sweep_toml(args.points, form)))
        ds = run_sweep(spec, progress=False)
        with tempfile.TemporaryDirectory() as tmp:
            work = Path(tmp) / "out.zarr.partial"
            work.mkdir()
            store = _store.WorkStore.create(work, spec)
            flat = {n: np.ascontiguousarray(ds[n].values, dtype=d).reshape(-1)
                    for n, d in store.variables.items()}
            c = spec.chunk_size
            for i, start in _store.chunk_starts(spec):
                store.write_chunk(i, {n: v[start:start + c] for n, v in flat.items()})
            times = {way: [] for way in WAYS}
            stores = {}
            for r in range(args.rounds):
                for way in WAYS[r % 3:] + WAYS[:r % 3]:
                    final, files, wall, cpu, finish = _write_final(
                        store, Path(tmp) / "out.zarr", way)
                    times[way].append((wall, cpu, finish))
                    stores[way] = files
            mb = sum(v.nbytes for v in flat.values()) / 1e6
            same = all(stores[way] == stores[WAYS[0]] for way in WAYS)
            print(f"{form}: {spec.size:,} points, {len(final.blocks)} block(s) of {len(flat)} "
                  f"variables, {mb:.1f} MB; the ways' files {'identical' if same else 'DIFFER'}")
            for way in WAYS:
                cols = [[1e3 * x[k] for x in times[way]] for k in range(3)]
                print(f"  {way:32s} " + ", ".join(
                    f"{label} {statistics.median(v):6.1f} ms [{min(v):.1f}-{max(v):.1f}]"
                    for label, v in zip(("wall", "CPU", "finishing"), cols)), flush=True)


if __name__ == "__main__":
    main()
