"""The final Zarr store's compressor at several zstd levels, on real sweep outputs:
`python -m benchmarks.zstd_levels [--points 100000] [--levels 0,1,-1]`.

Solves W3's non-dimensional and dimensional grids of `--points` points in memory
(`run_sweep(spec)`), takes one final block's worth (`_store.FINAL_BLOCK` values) of every data
variable, and encodes and decodes those blocks with numcodecs' `Zstd` (the codec zarr's
`ZstdCodec` runs) at each level, three times each. Prints per form and level the compression
ratio (raw bytes over encoded) and the encoding and decoding speed in MB/s of raw data, and
checks every decoded block bitwise. Level 0 is zstd's default (3), zarr's default; the sweep
writes level 1 (`_layout.data_compressors`). Nothing is asserted on the speeds.
"""

import argparse
import time
import tomllib

import numpy as np
from numcodecs import Zstd

from springwing_jax.sweep import _store, parse_sweep, run_sweep

from .w3_sweep_scaling import sweep_toml


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=100_000, choices=(100_000, 1_000_000))
    parser.add_argument("--levels", default="0,1,-1")
    args = parser.parse_args(argv)
    for form in ("nondimensional", "dimensional"):
        ds = run_sweep(parse_sweep(tomllib.loads(sweep_toml(args.points, form))),
                       progress=False)
        blocks = [np.ascontiguousarray(ds[v].values).ravel()[:_store.FINAL_BLOCK]
                  for v in ds.data_vars]
        raw = sum(b.nbytes for b in blocks)
        print(f"{form}: {len(blocks)} variables, {raw / 1e6:.1f} MB raw", flush=True)
        for level in (int(x) for x in args.levels.split(",")):
            codec = Zstd(level=level)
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
            print(f"  level {level:>2}: ratio {raw / sum(len(e) for e in encoded):.2f}, "
                  f"encode {raw / encode / 1e6:,.0f} MB/s, decode {raw / decode / 1e6:,.0f} "
                  f"MB/s, decoded {'bitwise equal' if same else 'DIFFERENT'}", flush=True)


if __name__ == "__main__":
    main()
