"""The final Zarr store's blocks written through zarr and as block files:
`python -m benchmarks.final_blocks [--points 100000] [--rounds 5]`.

Solves W3's non-dimensional and dimensional grids of `--points` points in memory, stores their
chunks in a work store (`WorkStore.write_chunk`, as a sweep does), then writes the whole final
Zarr store from them (`FinalZarr.start`, then `chunk_done` for every chunk: each block made
from the stored chunks, written, read back and compared), `--rounds` times each way,
alternately: every block through zarr's array machinery (`array[sl] = values`, `array[sl]`),
and as the block files the sweep writes (`sweep/_blockfiles.py`). Prints per form the blocks
and megabytes, the wall and process CPU milliseconds of each way (median [min-max]; zarr
encodes on threads of its own, so CPU is the whole process's), and whether the two ways'
stores hold the same files, byte for byte. Nothing is asserted on the speeds.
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

from .w3_sweep_scaling import sweep_toml


def _cpu():
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def _write_final(store, out, through_zarr):
    real = _blockfiles.block_files
    if through_zarr:
        _blockfiles.block_files = lambda root, dtype: None
    try:
        final = _store.FinalZarr(store, out)
        t, c = time.perf_counter(), _cpu()
        final.start(())
        final.chunk_done(*range(len(_store.chunk_starts(store.spec))))
        return final, time.perf_counter() - t, _cpu() - c
    finally:
        _blockfiles.block_files = real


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
            times = {True: [], False: []}
            stores = {}
            for r in range(args.rounds):
                for through_zarr in ((True, False) if r % 2 == 0 else (False, True)):
                    final, wall, cpu = _write_final(store, Path(tmp) / "out.zarr",
                                                    through_zarr)
                    times[through_zarr].append((wall, cpu))
                    stores[through_zarr] = _files(final.path)
            blocks = len(final.blocks)
            mb = sum(v.nbytes for v in flat.values()) / 1e6
            same = stores[True] == stores[False]
            print(f"{form}: {spec.size:,} points, {blocks} block(s) of {len(flat)} variables, "
                  f"{mb:.1f} MB; the two ways' files {'identical' if same else 'DIFFER'}")
            for through_zarr, label in ((True, "through zarr"), (False, "block files")):
                walls = [1e3 * w for w, _ in times[through_zarr]]
                cpus = [1e3 * c for _, c in times[through_zarr]]
                print(f"  {label:13s} wall {statistics.median(walls):6.1f} ms "
                      f"[{min(walls):.1f}-{max(walls):.1f}], CPU {statistics.median(cpus):6.1f} "
                      f"ms [{min(cpus):.1f}-{max(cpus):.1f}]", flush=True)


if __name__ == "__main__":
    main()
