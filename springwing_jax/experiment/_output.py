"""Outputs that appear whole or not at all: written beside the target, then renamed."""

import os
import shutil
from pathlib import Path

from ..sweep._store import write_dataset as _write

DATASET_SUFFIXES = (".zarr", ".nc")


class OutputError(ValueError):
    """A problem with an output path; the message names the flag."""


def _remove(path):
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    elif path.exists() or path.is_symlink():
        path.unlink()


def check_output(out, *, overwrite, suffixes=None, flag="--out"):
    """Validate an output path before any work starts."""
    out = Path(out)
    if suffixes is not None and out.suffix not in suffixes:
        raise OutputError(f"{flag}: {out} must end in {' or '.join(suffixes)}")
    if not out.parent.exists():
        raise OutputError(f"{flag}: folder {out.parent} does not exist")
    if out.exists() and not overwrite:
        raise OutputError(f"{flag}: {out} exists (use --overwrite)")


def atomic_write(out, write):
    """Call `write(tmp)` on a temporary path beside `out`, then move it to `out`.

    On any failure the temporary is removed and `out` is left as it was.
    """
    out = Path(out)
    tmp = out.with_name(f".{out.name}.tmp-{os.getpid()}")
    _remove(tmp)
    try:
        write(tmp)
        _remove(out)
        tmp.rename(out)
    except BaseException:
        _remove(tmp)
        raise


def write_dataset(ds, out):
    """Write a Dataset to `out` (`.zarr` or `.nc`) atomically."""
    atomic_write(out, lambda tmp: _write(ds, tmp, zarr_store=Path(out).suffix == ".zarr"))
