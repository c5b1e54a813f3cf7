"""The blocks of a final data array written as files, encoded as zarr encodes them.

The final Zarr store's data blocks are written on the writer thread while the sweep solves. Going
through zarr's array machinery costs about 2 ms per block and variable in each direction (a hop
to zarr's event-loop thread and its codec threads, selection and chunk bookkeeping), about
three times what compressing the block costs: for a 1e5-point sweep's last block, which is
written after the solving has ended, that was most of the time between the last chunk solved
and the output renamed. So a block is encoded here with the array's own codecs, as read from
the `zarr.json` zarr wrote for it (little-endian bytes, then Blosc), written to the file zarr
would write (`c/i/j/...`), read back, decoded and returned for the caller to compare bit for bit,
as zarr's `array[sl] = values` then `array[sl]` would do: an edge block is padded to the block
shape with the fill value, and a block whose values all have the fill value's bits is not
written (a reader gets the fill value for it). zarr's default (`write_empty_chunks=False`)
skips a block by value instead, so it also drops a block of NaNs of another payload (the
`-NaN` of `0 / 0`), which a reader then gets back as the canonical NaN; here such a block is
written, and its bits survive. `tests/test_store_layout.py` checks the files against zarr's
own, byte for byte (that needs numcodecs >= 0.16, with which zarr gives Blosc the item size).

`block_files` returns None for an array whose metadata is not that one layout (another chunk
key encoding or codec chain, a future zarr default); the caller then writes through zarr.
"""

import json
import os
from pathlib import Path

import numpy as np

_SHUFFLES = {"noshuffle": 0, "shuffle": 1, "bitshuffle": 2}
_BLOSC_KEYS = {"typesize", "cname", "clevel", "shuffle", "blocksize"}


def _stored_fill(meta, dtype):
    """The fill value zarr recorded in the array's metadata, or None if not a plain one."""
    value = meta.get("fill_value")
    if dtype.kind == "f" and value == "NaN":
        return np.array(np.nan, dtype=dtype)
    if dtype.kind in "biu" and isinstance(value, (bool, int)):
        return np.array(value, dtype=dtype)
    return None


def _codec(meta, dtype):
    """numcodecs' Blosc configured as the array's codec chain, or None if the chain is not
    `bytes` (little-endian) then `blosc`."""
    codecs = meta.get("codecs")
    if not (isinstance(codecs, list) and len(codecs) == 2):
        return None
    first, second = codecs
    if first.get("name") != "bytes" or first.get("configuration", {}).get(
            "endian", "little") != "little":
        return None
    config = second.get("configuration", {})
    if (second.get("name") != "blosc" or set(config) != _BLOSC_KEYS
            or config["typesize"] != dtype.itemsize or config["shuffle"] not in _SHUFFLES):
        return None
    from numcodecs import Blosc

    # Given an array of `dtype`, numcodecs shuffles by its item size: `typesize` (checked above).
    return Blosc(cname=config["cname"], clevel=config["clevel"],
                 shuffle=_SHUFFLES[config["shuffle"]], blocksize=config["blocksize"])


def _start_writeback(fd):
    """Ask the kernel to start writing the file's pages to disk now, without waiting (Linux:
    `POSIX_FADV_DONTNEED` starts the writeback of dirty pages; clean ones may leave the page
    cache). The final store is fsynced whole when the sweep ends; blocks already on disk make
    that fsync shorter. A hint only: where it is not available nothing changes."""
    advise = getattr(os, "posix_fadvise", None)
    if advise is not None:
        try:
            advise(fd, 0, 0, os.POSIX_FADV_DONTNEED)
        except OSError:
            pass


def block_files(root, dtype):
    """`BlockFiles` of the data array stored at the folder `root`, or None when its metadata
    (`root/zarr.json`) is not the layout they know."""
    root = Path(root)
    meta = json.loads((root / "zarr.json").read_text())
    dtype = np.dtype(dtype)
    try:
        grid = meta.get("chunk_grid", {})
        if (meta.get("chunk_key_encoding") != {"name": "default",
                                               "configuration": {"separator": "/"}}
                or grid.get("name") != "regular" or meta.get("storage_transformers")
                or np.dtype(meta.get("data_type")) != dtype):
            return None
        fill, codec = _stored_fill(meta, dtype), _codec(meta, dtype)
        chunks = tuple(int(n) for n in grid["configuration"]["chunk_shape"])
    except (AttributeError, KeyError, TypeError, ValueError):  # metadata of another shape
        return None
    if fill is None or codec is None:
        return None
    return BlockFiles(root, dtype, chunks, fill, codec)


class BlockFiles:
    """Write one data array's blocks as zarr would (see the module docstring)."""

    def __init__(self, root, dtype, chunks, fill, codec):
        self.root, self.dtype, self.chunks = Path(root), np.dtype(dtype), chunks
        self.fill, self.codec = fill, codec
        self.little = self.dtype.newbyteorder("<")  # the `bytes` codec's order
        self.fill_item = np.array(fill, dtype=self.dtype).tobytes()

    def _all_fill(self, full):
        """Whether every value of the block has the fill value's bits (NaN's, for floats)."""
        flat = full.reshape(-1)
        if flat[:1].tobytes() != self.fill_item:  # decides almost every block at once
            return False
        bits = np.dtype(f"u{self.dtype.itemsize}")
        return bool((flat.view(bits) == np.frombuffer(self.fill_item, bits)[0]).all())

    def path(self, corner):
        """The file of the block whose first element is at index `corner`."""
        return self.root.joinpath("c", *(str(i // c) for i, c in zip(corner, self.chunks)))

    def write(self, corner, values):
        """Write `values` as the block at `corner` (the whole block, or its part inside the
        array at the array's edge); return the block's values as a reader now gets them."""
        values = np.asarray(values, dtype=self.dtype)
        if values.shape == self.chunks:
            full = np.ascontiguousarray(values)
        else:
            full = np.full(self.chunks, self.fill, dtype=self.dtype)
            full[tuple(slice(0, n) for n in values.shape)] = values
        path = self.path(corner)
        inside = tuple(slice(0, n) for n in values.shape)
        if self._all_fill(full):
            return np.full(values.shape, self.fill, dtype=self.dtype)
        os.makedirs(path.parent, exist_ok=True)
        with open(path, "wb") as f:
            f.write(self.codec.encode(full.astype(self.little, copy=False)))
        with open(path, "rb") as f:
            stored = self.codec.decode(f.read())
            _start_writeback(f.fileno())
        stored = np.frombuffer(stored, dtype=self.little).astype(self.dtype, copy=False)
        return stored.reshape(self.chunks)[inside]
