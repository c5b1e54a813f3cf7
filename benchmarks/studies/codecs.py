"""The final Zarr store's compressor, candidates side by side on real sweep outputs:
`python -m benchmarks.studies.codecs [--points 100000]`.

Solves W3's non-dimensional and dimensional grids of `--points` points in memory
(`run_sweep(spec)`), takes one final block's worth (`_store.FINAL_BLOCK` values) of every data
variable, and encodes and decodes those blocks with numcodecs' codecs (the ones zarr's
`ZstdCodec` and `BloscCodec` run) three times each: zstd at its default level (zarr format 3's
default codec) and at levels 1 and -1, and Blosc with lz4 or zstd and byte shuffling (lz4 at
level 5 is zarr format 2's default, and what the sweep writes: `_layout.data_compressors`).
Prints per form and codec the compression ratio (raw bytes over encoded), the ratio of the
floating-point variables alone (their median), and the encoding and decoding speed in MB/s of
raw data, single-threaded as in the sweep's writer thread, and checks every decoded block
bitwise. Nothing is asserted on the speeds.
"""

import argparse
import statistics
import time
import tomllib

import numcodecs.blosc
import numpy as np
from numcodecs import Blosc, Zstd

from springwing_jax.sweep import _store, parse_sweep, run_sweep

from ..w3_sweep_scaling import sweep_toml

CODECS = {
    "zstd level 3 (zarr 3's default)": Zstd(level=0),
    "zstd level 1": Zstd(level=1),
    "zstd level -1": Zstd(level=-1),
    # numcodecs' Blosc shuffles by the item size of the array it is given, as zarr's does.
    "blosc lz4 5 shuffle (the sweep's)": Blosc("lz4", 5, Blosc.SHUFFLE),
    "blosc zstd 1 shuffle": Blosc("zstd", 1, Blosc.SHUFFLE),
}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=100_000, choices=(100_000, 1_000_000))
    args = parser.parse_args(argv)
    numcodecs.blosc.set_nthreads(1)  # as in the writer thread, where Blosc runs on one thread
    for form in ("nondimensional", "dimensional"):
        ds = run_sweep(parse_sweep(tomllib.loads(sweep_toml(args.points, form))),
                       progress=False)
        blocks = [np.ascontiguousarray(ds[v].values).ravel()[:_store.FINAL_BLOCK]
                  for v in ds.data_vars]
        raw = sum(b.nbytes for b in blocks)
        print(f"{form}: {len(blocks)} variables, {raw / 1e6:.1f} MB raw", flush=True)
        for label, codec in CODECS.items():
            t = time.perf_counter()
            for _ in range(3):
                encoded = [codec.encode(b) for b in blocks]
            encode = (time.perf_counter() - t) / 3
            t = time.perf_counter()
            for _ in range(3):
                decoded = [codec.decode(e) for e in encoded]
            decode = (time.perf_counter() - t) / 3
            same = all(np.frombuffer(d, dtype=b.dtype).tobytes() == b.tobytes()
                       for d, b in zip(decoded, blocks))
            floats = statistics.median(b.nbytes / len(e) for b, e in zip(blocks, encoded)
                                       if b.dtype.kind == "f")
            print(f"  {label:34s} ratio {raw / sum(len(e) for e in encoded):.2f} "
                  f"(floats {floats:.2f}), encode {raw / encode / 1e6:,.0f} MB/s, decode "
                  f"{raw / decode / 1e6:,.0f} MB/s, decoded "
                  f"{'bitwise equal' if same else 'DIFFERENT'}", flush=True)


if __name__ == "__main__":
    main()
