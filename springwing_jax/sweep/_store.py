"""Resumable result storage.

While a sweep runs, results go to a work store `OUT.partial/` beside the output: a Zarr group of
flat arrays (one per variable, one Zarr chunk per sweep chunk) and a `_done/` folder with one
empty marker file per finished chunk, created only after that chunk's data is written. A sweep
killed at any moment (kill -9 included) leaves every marked chunk complete; an unmarked chunk is
simply recomputed. When all chunks are done the flat arrays are reshaped onto the grid's
dimensions and written to `OUT.tmp`, which is renamed to `OUT` (Zarr `.zarr` or netCDF `.nc`),
and the work store is removed. The final output therefore appears whole or not at all.
"""

import json
import os
import shutil
from pathlib import Path

import numpy as np
import zarr

SUFFIXES = (".zarr", ".nc")


class StoreError(ValueError):
    """A problem with the output path (exists, wrong suffix, mismatching resume)."""


def work_path(out):
    out = Path(out)
    return out.with_name(out.name + ".partial")


def check_output(out, *, resume, overwrite):
    """Validate the output path before any work starts."""
    out = Path(out)
    if out.suffix not in SUFFIXES:
        raise StoreError(f"--out: {out} must end in .zarr (Zarr) or .nc (netCDF)")
    if resume and overwrite:
        raise StoreError("--resume and --overwrite exclude each other")
    if not out.parent.exists():
        raise StoreError(f"--out: folder {out.parent} does not exist")
    partial = work_path(out)
    if overwrite:
        return
    if out.exists() and not resume:
        raise StoreError(f"--out: {out} exists (use --resume to finish it or --overwrite)")
    if partial.exists() and not resume:
        raise StoreError(
            f"--out: an unfinished sweep is stored at {partial} (use --resume or --overwrite)"
        )


def remove(path):
    path = Path(path)
    if path.is_dir():
        shutil.rmtree(path)
    elif path.exists():
        path.unlink()


class WorkStore:
    """The flat, chunked, resumable store of one sweep's results."""

    def __init__(self, path, group):
        self.path = Path(path)
        self.group = group

    @classmethod
    def create(cls, path, *, fingerprint, n_padded, chunk_size, variables):
        """Start a fresh work store. `variables` maps name -> numpy dtype."""
        path = Path(path)
        remove(path)
        group = zarr.open_group(str(path), mode="w")
        for name, dtype in variables.items():
            fill = np.nan if np.dtype(dtype).kind == "f" else 0
            group.create_array(name, shape=(n_padded,), chunks=(chunk_size,), dtype=dtype,
                               fill_value=fill)
        (path / "_done").mkdir()
        # Written last: a store without its fingerprint is an aborted creation, not resumable.
        group.attrs["fingerprint"] = fingerprint
        return cls(path, group)

    @classmethod
    def open(cls, path, *, fingerprint):
        """Reopen a work store for `--resume`; refuse one made by a different sweep."""
        path = Path(path)
        try:
            group = zarr.open_group(str(path), mode="r+")
            stored = group.attrs.get("fingerprint")
        except Exception:  # noqa: BLE001 - any unreadable store is not resumable
            stored = None
        if stored is None:
            return None
        if stored != fingerprint:
            raise StoreError(
                f"--resume: {path} was started by a different sweep or solver settings "
                "(use --overwrite to start again)"
            )
        return cls(path, group)

    def done_chunks(self):
        return {int(p.name) for p in (self.path / "_done").iterdir() if p.name.isdigit()}

    def write_chunk(self, index, start, results):
        stop = start + len(next(iter(results.values())))
        for name, values in results.items():
            self.group[name][start:stop] = values
        marker = self.path / "_done" / str(index)
        fd = os.open(marker, os.O_CREAT | os.O_WRONLY, 0o644)
        os.close(fd)

    def array(self, name):
        return self.group[name]


def fingerprint(spec_dict, version):
    return json.dumps({"sweep": spec_dict, "version": version}, sort_keys=True)
