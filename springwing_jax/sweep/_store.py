"""Durable, resumable result storage, and the final labelled Dataset.

While a sweep runs, results go to a work store `OUT.partial/` beside the output:

```
OUT.partial/
  lock          the writer's pid; an exclusive `fcntl.flock` on it is held for the whole run
  sweep.json    the resolved sweep, package version and variables (what `--resume` checks)
  chunks/I      chunk I's values: each variable's valid points in turn, raw native bytes
  done/I        chunk I's marker: its number of points and a CRC-32 of each variable's bytes
  final.zarr    (or final.nc) the finished Dataset, just before it is renamed to OUT
```

A chunk's data file is fsynced, and its directory entry too, before its marker is written (to
a temporary name, fsynced, renamed, and the `done/` directory fsynced): a marker on disk always
means that chunk's data is on disk. A sweep stopped at any moment (power loss and `kill -9`
included) keeps every marked chunk; `--resume` recomputes the unmarked ones and any whose data no
longer matches its marker's checksums (a torn or truncated file). The final N-D Dataset is
written block by block, never assembled in memory: a Zarr output while the sweep runs (each
block as soon as its chunks are stored, made only from chunk data that matches its markers, read
back and compared bit for bit); a netCDF output when every chunk is done (then read back whole
and checked against the markers). Either is fsynced whole (every file and folder) and renamed to
`OUT` in one step, and the work store removed. The output therefore appears whole, checked and
durable, or not at all. The blocks of a Zarr output are not fsynced one by one while the sweep
runs: `--resume` rebuilds `final.zarr` from the marked chunks, so nothing rests on them until the
rename, and one fsync of the whole store at the end costs less than one per block (the journal
commits them together) and takes nothing from the solver while it runs. The writer asks the
kernel to start writing each block file back as soon as it is written (a hint, not a sync), so
that final fsync finds most of the store on disk; it is still that fsync that makes it durable.
Each block's files are written as zarr writes them but without its array machinery
(`_blockfiles.py`); the first block of one variable of each data type is also read back
through zarr.

The lock is released by the kernel when the process ends, however it ends, so a killed sweep
leaves no stale lock; a second sweep writing to the same output fails at once.

zarr is imported where it is first needed (the final store's layout, written on the writer
thread while the first chunk computes), xarray and dask only to write a netCDF output or to
open the results: not with the package, and not in a Zarr sweep's start-up.
"""

import bisect
import errno
import fcntl
import json
import os
import shutil
import warnings
import zlib
from pathlib import Path

import numpy as np

from .. import __version__
from .._parameters import UNITS
from ._chunks import chunk_starts, output_variables
from ._layout import attributes

SUFFIXES = (".zarr", ".nc")
FINAL_BLOCK = 2**18  # elements per block of the final arrays (2 MiB of float64)
# Every block costs the writer thread a write and a read-back of each variable's file, in the
# same process and on the same 2 cores as the solve: with 256 KiB blocks the final store took
# about 28% of a 1e6-point sweep's rate, with 2 MiB about 5%
# (`python -m benchmarks.studies.sweep_writes`, measured when each block was also fsynced as it
# was written, and went through zarr).


class StoreError(ValueError):
    """A problem with the output path found before any work (exit status 2)."""


class StoreBusy(StoreError):
    """Another sweep holds the output's lock."""


class StoreFault(OSError):
    """A filesystem fault met while running (exit status 1); the work store stays resumable.

    `StoreFault(errno, message)`: `str()` is the one-line message."""

    def __str__(self):
        return self.strerror


def work_path(out):
    out = Path(out)
    return out.with_name(out.name + ".partial")


def fault(err, what, path):
    """A `StoreFault` in one line: what could not be done, where (the file the error names, or
    `path`), and why."""
    cause = err.strerror or str(err) or type(err).__name__
    return StoreFault(err.errno, f"cannot {what} {err.filename or path}: {cause}")


# ------------------------------------------------------------------------------ output checks


def check_output(out, *, resume, overwrite):
    """Validate the output path before any work starts; touches nothing.

    Raises `StoreError` (a bad path, an existing output or unfinished sweep without `--resume` or
    `--overwrite`) or `StoreBusy` (another sweep is writing it).
    """
    out = Path(out)
    if out.suffix not in SUFFIXES:
        raise StoreError(f"--out: {out} must end in .zarr (Zarr) or .nc (netCDF)")
    if resume and overwrite:
        raise StoreError("--resume and --overwrite exclude each other")
    parent = out.parent
    if not parent.exists():
        raise StoreError(f"--out: folder {parent} does not exist")
    if not parent.is_dir():
        raise StoreError(f"--out: {parent} is not a folder")
    partial = work_path(out)
    if partial.exists() or partial.is_symlink():
        if not partial.is_dir():
            raise StoreError(f"--out: {partial} exists and is not a work folder (remove it)")
        holder = lock_holder(partial)
        if holder is not None:
            raise StoreBusy(busy_message(out, holder))
        if not (resume or overwrite):
            raise StoreError(
                f"--out: an unfinished sweep is stored at {partial} (use --resume or --overwrite)"
            )
    if (out.exists() or out.is_symlink()) and not (resume or overwrite):
        raise StoreError(f"--out: {out} exists (use --resume to finish it or --overwrite)")


def busy_message(out, pid):
    return f"{out} is being written by another sweep (pid {pid})"


# ------------------------------------------------------------------------------------ the lock


def _read_pid(fd):
    try:
        return os.pread(fd, 32, 0).decode().strip() or "unknown"
    except (OSError, UnicodeDecodeError):
        return "unknown"


def lock_holder(partial):
    """The pid holding `partial`'s lock, or None when nobody does. Creates nothing."""
    try:
        fd = os.open(Path(partial) / "lock", os.O_RDONLY)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return _read_pid(fd)
    finally:
        os.close(fd)
    return None


def _fsync(path, folder):
    fd = os.open(path, os.O_RDONLY | (os.O_DIRECTORY if folder else 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def fsync_dir(path):
    """fsync a folder: its entries."""
    _fsync(path, True)


class Lock:
    """The exclusive lock of one work store, held by an open file descriptor."""

    def __init__(self, path, fd):
        self.path, self.fd = Path(path), fd

    def release(self):
        if self.fd is not None:
            os.close(self.fd)  # closing the last descriptor releases the flock
            self.fd = None


def _create_locked(partial):
    """Create `partial` holding a locked lock file, atomically (a new folder renamed into place),
    so no other process ever sees it unlocked. Returns the `Lock`, or None if it exists."""
    new = partial.with_name(f"{partial.name}.{os.getpid()}.new")
    shutil.rmtree(new, ignore_errors=True)
    os.mkdir(new)
    fd = os.open(new / "lock", os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        os.write(fd, f"{os.getpid()}\n".encode())
        os.fsync(fd)
        try:
            os.rename(new, partial)
        except OSError as err:
            if err.errno not in (errno.EEXIST, errno.ENOTEMPTY, errno.EISDIR, errno.ENOTDIR):
                raise
            os.close(fd)
            shutil.rmtree(new, ignore_errors=True)
            return None
    except BaseException:
        if fd is not None:
            try:
                os.close(fd)
            except OSError:
                pass
        shutil.rmtree(new, ignore_errors=True)
        raise
    fsync_dir(partial.parent)
    return Lock(partial / "lock", fd)


def acquire(out):
    """Lock `OUT.partial` for this process, creating it if needed.

    **Returns:** `(lock, created)`. Raises `StoreBusy` naming the holder's pid if another
    process holds it, `StoreFault` if the folder cannot be created.
    """
    partial = work_path(out)
    for _ in range(100):
        if not (partial.exists() or partial.is_symlink()):
            try:
                lock = _create_locked(partial)
            except OSError as err:
                raise StoreFault(err.errno, f"cannot create {partial}: {err.strerror}") from None
            if lock is not None:
                return lock, True
            continue
        if not partial.is_dir():
            raise StoreError(f"--out: {partial} exists and is not a work folder (remove it)")
        path = partial / "lock"
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except FileNotFoundError:
            continue  # the folder went away meanwhile (its sweep finished)
        except OSError as err:
            raise StoreFault(err.errno, f"cannot lock {path}: {err.strerror}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            pid = _read_pid(fd)
            os.close(fd)
            raise StoreBusy(busy_message(out, pid)) from None
        try:
            same = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if not same:  # locked a file its owner had just removed: start over
            os.close(fd)
            continue
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        except OSError:
            pass  # a read-only store can still be locked and resumed-checked
        return Lock(path, fd), False
    raise StoreError(f"--out: could not lock {partial}")  # pragma: no cover


def remove(path):
    path = Path(path)
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    elif path.exists() or path.is_symlink():
        path.unlink()


def _write_all(fd, buffer):
    view = memoryview(buffer).cast("B")
    while view:
        view = view[os.write(fd, view):]


def _write_durably(path, data):
    """Write `data` to `path` and fsync it (not its directory)."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    try:
        for buffer in data:
            _write_all(fd, buffer)
        os.fsync(fd)
    finally:
        os.close(fd)


def _replace_durably(path, text):
    """Atomically replace `path` by a file holding `text`; durable when it returns."""
    tmp = path.with_name(path.name + ".tmp")
    _write_durably(tmp, [text.encode()])
    os.rename(tmp, path)
    fsync_dir(path.parent)


def crc32(values):
    return zlib.crc32(memoryview(np.ascontiguousarray(values)).cast("B"))


# ------------------------------------------------------------------------------ the work store


class WorkStore:
    """The flat, chunked, durable store of one sweep's results."""

    def __init__(self, path, spec):
        self.path = Path(path)
        self.spec = spec
        self.variables = {n: np.dtype(o.dtype) for n, o in output_variables(spec).items()}
        self.chunks = self.path / "chunks"
        self.done = self.path / "done"

    @classmethod
    def create(cls, path, spec):
        """Start a fresh work store in the (locked) folder `path`, emptying it but for its lock."""
        store = cls(path, spec)
        try:
            for entry in store.path.iterdir():
                if entry.name != "lock":
                    remove(entry)
            store.chunks.mkdir()
            store.done.mkdir()
            # Written last: a store without its description is an aborted creation.
            _replace_durably(store.path / "sweep.json", fingerprint(spec))
        except OSError as err:
            raise fault(err, "create", store.path) from None
        return store

    @classmethod
    def open(cls, path, spec):
        """Reopen a work store for `--resume`; None if it was never fully created. Raises
        `StoreError` for one made by a different sweep."""
        store = cls(path, spec)
        try:
            stored = (store.path / "sweep.json").read_text()
        except (OSError, UnicodeDecodeError):
            return None
        if not (store.chunks.is_dir() and store.done.is_dir()):
            return None
        if stored != fingerprint(spec):
            raise StoreError(
                f"--resume: {path} was started by a different sweep or solver settings "
                "(use --overwrite to start again)"
            )
        return store

    # ---- chunks

    def _size(self, index):
        return min(self.spec.chunk_size, self.spec.size - index * self.spec.chunk_size)

    def write_chunk(self, index, results):
        """Store one chunk durably: data, fsync, then its marker (atomic, fsynced)."""
        path = self.chunks / str(index)
        try:
            _write_durably(path, [results[n] for n in self.variables])
            fsync_dir(self.chunks)
            marker = {"points": self._size(index),
                      "crc32": {n: crc32(results[n]) for n in self.variables}}
            path = self.done / str(index)
            _replace_durably(path, json.dumps(marker))
        except OSError as err:
            raise StoreFault(err.errno, f"cannot write {path}: {err.strerror}") from None

    def marker(self, index):
        """Chunk `index`'s marker as a dict, or None (absent or unreadable)."""
        try:
            marker = json.loads((self.done / str(index)).read_text())
        except (OSError, ValueError):
            return None
        ok = (isinstance(marker, dict) and marker.get("points") == self._size(index)
              and isinstance(marker.get("crc32"), dict)
              and set(marker["crc32"]) == set(self.variables))
        return marker if ok else None

    def marked_chunks(self):
        try:
            names = [p.name for p in self.done.iterdir()]
        except OSError as err:
            raise fault(err, "read", self.done) from None
        return {int(n) for n in names if n.isdigit()}

    def read_chunk(self, index):
        """Chunk `index`'s arrays, or None when its file is missing or of the wrong size."""
        n = self._size(index)
        path = self.chunks / str(index)
        expected = sum(n * np.dtype(d).itemsize for d in self.variables.values())
        try:
            with open(path, "rb") as f:
                raw = f.read(expected + 1)
        except FileNotFoundError:
            return None
        except OSError as err:
            raise fault(err, "read", path) from None
        if len(raw) != expected:
            return None
        out, offset = {}, 0
        for name, dtype in self.variables.items():
            out[name] = np.frombuffer(raw, dtype=dtype, count=n, offset=offset)
            offset += n * dtype.itemsize
        return out

    def verify_chunk(self, index):
        """True when chunk `index` has a marker and data that match its checksums."""
        marker = self.marker(index)
        if marker is None:
            return False
        data = self.read_chunk(index)
        return data is not None and all(
            crc32(data[n]) == marker["crc32"][n] for n in self.variables)

    def discard_marker(self, index):
        try:
            (self.done / str(index)).unlink(missing_ok=True)
        except OSError as err:
            raise fault(err, "remove", self.done / str(index)) from None

    def read_flat(self, name, start, stop):
        """Values `start:stop` of one variable, read from the chunk files that hold them."""
        c = self.spec.chunk_size
        dtype = np.dtype(self.variables[name])
        pieces = []
        for index in range(start // c, (stop - 1) // c + 1):
            n = self._size(index)
            offset = 0
            for other, d in self.variables.items():
                if other == name:
                    break
                offset += n * np.dtype(d).itemsize
            lo, hi = max(start, index * c) - index * c, min(stop, index * c + n) - index * c
            piece = np.fromfile(self.chunks / str(index), dtype=dtype, count=hi - lo,
                                offset=offset + lo * dtype.itemsize)
            if len(piece) != hi - lo:
                raise StoreFault(errno.EIO, f"cannot read {self.chunks / str(index)}: "
                                            "file is shorter than its marker says")
            pieces.append(piece)
        return pieces[0] if len(pieces) == 1 else np.concatenate(pieces)


def write_dataset(ds, path, *, zarr_store):
    """Write `ds` to `path` as Zarr (`zarr_store`) or netCDF: the one place results are
    serialised (sweeps and measured trials alike)."""
    if zarr_store:
        ds.to_zarr(str(path), mode="w", consolidated=False)
    else:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="endian-ness")
            ds.to_netcdf(str(path))


def fingerprint(spec):
    """What a work store is a store of: `--resume` continues only the same sweep."""
    return json.dumps({"sweep": spec.to_dict(), "version": __version__,
                       "variables": {n: np.dtype(o.dtype).str for n, o in
                                     output_variables(spec).items()}}, sort_keys=True)


# ---------------------------------------------------------------------------- the final Dataset


def final_chunks(shape, limit=FINAL_BLOCK):
    """Block shape of the final arrays: trailing dimensions whole, at most `limit` elements.

    Every block is then one contiguous range of the flat (C-order) grid, so it is read from the
    work store as one slice.
    """
    chunks = []
    room = limit
    for n in reversed(shape):
        take = max(1, min(n, room))
        chunks.append(take)
        room = max(1, room // n) if take == n else 1
    return tuple(reversed(chunks))


def _block_range(spec, location):
    """Flat `(start, stop)` of the block at `location` (`[(lo, hi), ...]` per dimension)."""
    start = int(np.ravel_multi_index([lo for lo, _ in location], spec.shape)) if spec.shape else 0
    size = int(np.prod([hi - lo for lo, hi in location]))
    return start, start + size


def dataset(spec, arrays):
    """The labelled Dataset of a sweep from its data arrays (numpy or dask, grid-shaped or flat)."""
    dims = tuple(spec.axes)
    coords = {k: (k, v, {"units": UNITS[k]}) for k, v in spec.axes.items()}
    for k, v in spec.scalars.items():
        coords[k] = ((), v, {"units": UNITS[k]})
    import xarray as xr

    meta = output_variables(spec)
    data = {}
    for name, arr in arrays.items():
        if arr.shape != spec.shape:
            arr = arr.reshape(spec.shape)
        data[name] = (dims, arr, {"units": meta[name].unit, "long_name": meta[name].description})
    ds = xr.Dataset(data, coords=coords)
    ds.attrs.update(attributes(spec))
    return ds


def _lazy_dataset(store):
    """The final Dataset as dask arrays whose blocks are read from the work store on demand."""
    import dask.array as da

    spec = store.spec
    chunks = final_chunks(spec.shape)
    arrays = {}
    for name, dtype in store.variables.items():
        def block(name=name, block_info=None):
            loc = block_info[None]["array-location"]
            start, stop = _block_range(spec, loc)
            return store.read_flat(name, start, stop).reshape([hi - lo for lo, hi in loc])

        arrays[name] = da.map_blocks(block, dtype=dtype, chunks=chunks,
                                     meta=np.empty((0,) * len(chunks), dtype),
                                     name=f"springwing-final-{name}")
    return dataset(spec, arrays)


def _check_final(store, path):
    """Read the written Dataset back and compare each chunk's checksums with its marker."""
    spec = store.spec
    with _open(path) as ds:
        for name in store.variables:
            var = ds[name].variable
            flat = _Rechunked(spec.chunk_size)
            index = 0
            for block in _blocks(var, spec.shape):
                for piece in flat.feed(np.ascontiguousarray(block, dtype=store.variables[name])):
                    if crc32(piece) != store.marker(index)["crc32"][name]:
                        raise StoreFault(errno.EIO, f"cannot finish {path}: {name} of chunk "
                                                    f"{index} differs from its marker")
                    index += 1
            tail = flat.rest()
            if tail is not None:
                if crc32(tail) != store.marker(index)["crc32"][name]:
                    raise StoreFault(errno.EIO, f"cannot finish {path}: {name} of chunk "
                                                f"{index} differs from its marker")
                index += 1
            if index != len(chunk_starts(spec)):
                raise StoreFault(errno.EIO, f"cannot finish {path}: {name} has the wrong size")


def _blocks(var, shape):
    """A variable's values block by block, in flat (C) order (blocks as in `final_chunks`)."""
    if not shape:
        yield np.asarray(var.values).reshape(-1)
        return
    chunks = final_chunks(shape)
    # Leading dims iterate one index (or one block) at a time; trailing dims are whole.
    steps = [range(0, n, c) for n, c in zip(shape, chunks)]
    for corner in np.ndindex(*[len(s) for s in steps]):
        sl = tuple(slice(steps[d][i], steps[d][i] + chunks[d]) for d, i in enumerate(corner))
        yield np.asarray(var[sl].values).reshape(-1)


class _Rechunked:
    """Cut a stream of flat pieces into pieces of exactly `size` elements."""

    def __init__(self, size):
        self.size, self.buffer = size, []
        self.held = 0

    def feed(self, piece):
        self.buffer.append(piece)
        self.held += len(piece)
        while self.held >= self.size:
            joined = np.concatenate(self.buffer) if len(self.buffer) > 1 else self.buffer[0]
            yield joined[: self.size]
            rest = joined[self.size:]
            self.buffer, self.held = ([rest] if len(rest) else []), len(rest)

    def rest(self):
        if not self.held:
            return None
        return np.concatenate(self.buffer) if len(self.buffer) > 1 else self.buffer[0]


def fsync_tree(path):
    """fsync a file, or every file and folder under a folder, the folder itself included.

    The fsyncs run on a few threads at once, so the filesystem's journal commits them together
    instead of one after another (the final Zarr store has a file per block and per variable).
    """
    from concurrent.futures import ThreadPoolExecutor

    path = Path(path)
    todo = [(path, False)] if path.is_file() else []
    for root, _, files in os.walk(path):  # nothing for a file
        todo += [(os.path.join(root, name), False) for name in files]
        todo.append((root, True))
    with ThreadPoolExecutor(max_workers=max(1, min(16, len(todo))),
                            thread_name_prefix="springwing-fsync") as pool:
        for _ in pool.map(lambda item: _fsync(*item), todo):
            pass  # re-raises the first OSError


def _same_bits(a, b):
    a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
    return a.shape == b.shape and np.array_equal(a.reshape(-1).view(np.uint8),
                                                 b.reshape(-1).view(np.uint8))


class FinalZarr:
    """The final Zarr Dataset, written block by block while the sweep runs.

    Its layout (dimensions, coordinates, attributes, empty data arrays) is written first; then
    each block of the data arrays (a contiguous range of the flat grid, `final_chunks`) is
    written as soon as every sweep chunk it covers is stored, read back and compared bit for bit
    with the stored chunks (whose checksums the markers hold). Each block's files are written
    as zarr writes them but without its array machinery (`_blockfiles`; through zarr for an
    array whose metadata it does not know). Only one block is in memory at a time. Runs on the
    writer thread, so the disk work overlaps the solving.
    Nothing is fsynced until `finish` (see the module docstring: `start` rebuilds it all).
    """

    def __init__(self, store, out):
        self.store, self.out = store, Path(out)
        self.path = store.path / "final.zarr"
        spec = store.spec
        self.chunks = final_chunks(spec.shape)
        steps = [range(0, n, c) for n, c in zip(spec.shape, self.chunks)]
        self.blocks = []  # (slices, flat start, flat stop)
        for corner in np.ndindex(*[len(r) for r in steps]):
            sl = tuple(slice(steps[d][i], min(steps[d][i] + self.chunks[d], spec.shape[d]))
                       for d, i in enumerate(corner))
            start, stop = _block_range(spec, [(x.start, x.stop) for x in sl])
            self.blocks.append((sl, start, stop))
        self.starts = [start for _, start, _ in self.blocks]
        self.pending = set(range(len(self.blocks)))
        self.done = set()
        self.group = None
        self.files = {}  # name: `BlockFiles`, or None to write that variable through zarr
        self.read_by_zarr = set()  # data types with a block file already read through zarr

    def start(self, done):
        """Write the layout, then every block the chunks `done` (stored earlier) complete."""
        from ._blockfiles import block_files
        from ._layout import write_layout

        remove(self.path)
        self.group = write_layout(self.path, self.store.spec, self.store.variables,
                                  self.chunks)
        self.files = {n: block_files(self.path / n, d) for n, d in self.store.variables.items()}
        self.chunk_done(*done)

    def _covered(self, start, stop):
        c = self.store.spec.chunk_size
        return all(i in self.done for i in range(start // c, (stop - 1) // c + 1))

    def chunk_done(self, *indices):
        """Note stored chunks; write the blocks they complete."""
        self.done.update(indices)
        c = self.store.spec.chunk_size
        for index in sorted(indices):
            lo, hi = index * c, min((index + 1) * c, self.store.spec.size)
            first = bisect.bisect_right(self.starts, lo) - 1
            for b in range(first, bisect.bisect_left(self.starts, hi)):
                sl, start, stop = self.blocks[b]
                if b in self.pending and self._covered(start, stop):
                    self._write(sl, start, stop)
                    self.pending.discard(b)

    def _write(self, sl, start, stop):
        shape = tuple(x.stop - x.start for x in sl)
        c = self.store.spec.chunk_size
        pieces = {n: [] for n in self.store.variables}
        for index in range(start // c, (stop - 1) // c + 1):
            # The block is made from chunk data that matches its marker, and only from that.
            data, marker = self.store.read_chunk(index), self.store.marker(index)
            if data is None or marker is None or any(
                    crc32(data[n]) != marker["crc32"][n] for n in self.store.variables):
                raise StoreFault(errno.EIO, f"cannot finish {self.path}: chunk {index} does not "
                                            "match its marker")
            lo, hi = max(start, index * c) - index * c, min(stop, (index + 1) * c) - index * c
            for n in pieces:
                pieces[n].append(data[n][lo:hi])
        corner = tuple(x.start for x in sl)
        for name, parts in pieces.items():
            values = np.concatenate(parts).reshape(shape)
            files = self.files[name]
            if files is not None:  # zarr's files, written without its array machinery
                stored = files.write(corner, values)
                if files.dtype not in self.read_by_zarr and _same_bits(stored, values):
                    # Once per data type (the path and the codec follow from it), the block
                    # as zarr reads it: each read through zarr costs a millisecond or two.
                    self.read_by_zarr.add(files.dtype)
                    stored = self.group[name][sl]
            else:
                # Every block written, as block files are: zarr would skip one that is NaN
                # throughout whatever the NaNs' bits, and read back other bits than stored.
                array = self.group[name].with_config({"write_empty_chunks": True})
                array[sl] = values
                stored = array[sl]
            if not _same_bits(stored, values):
                raise StoreFault(errno.EIO, f"cannot finish {self.path}: {name} at flat points "
                                            f"{start}:{stop} differs from its stored chunks")

    def finish(self):
        """Check that every block is written, make the store durable and rename it to OUT."""
        if self.pending:
            raise StoreFault(errno.EIO, f"cannot finish {self.path}: {len(self.pending)} "
                                        "blocks are missing")
        fsync_tree(self.path)
        remove(self.out)
        os.rename(self.path, self.out)
        fsync_dir(self.out.parent)


def finalize(store, out, final=None):
    """Finish the output: rename the block-by-block `final` Zarr store, or (netCDF) write the
    final Dataset block by block, check it against the markers, and rename it to `out`.

    Raises `StoreFault` (the work store is left as it was, resumable) on any filesystem fault.
    """
    out = Path(out)
    tmp = store.path / ("final" + out.suffix)
    try:
        if final is not None:
            final.finish()
            return
        import dask

        remove(tmp)
        ds = _lazy_dataset(store)
        # One block at a time: memory is bounded by a block, whatever the grid size.
        with dask.config.set(scheduler="synchronous"):
            write_dataset(ds, tmp, zarr_store=out.suffix == ".zarr")
        _check_final(store, tmp)
        fsync_tree(tmp)
        remove(out)
        os.rename(tmp, out)
        fsync_dir(out.parent)
    except OSError as err:
        try:
            remove(tmp)
        except OSError:
            pass
        if isinstance(err, StoreFault):
            raise
        raise fault(err, "write", tmp) from None


def count_true(path, name):
    """How many elements of the boolean variable `name` of a finished output are true, read
    block by block (Zarr: straight from the store, without dask; netCDF: through xarray)."""
    path = Path(path)
    if path.suffix != ".zarr":
        with _open(path) as ds:
            return int(ds[name].values.sum())
    import zarr

    array = zarr.open_group(str(path), mode="r")[name]
    if not array.shape:
        return int(np.asarray(array[...]).sum())
    step = max(1, FINAL_BLOCK * 8 // max(1, int(np.prod(array.shape[1:]))))
    return sum(int(np.count_nonzero(array[i:i + step])) for i in range(0, array.shape[0], step))


def _open(path):
    import xarray as xr

    path = Path(path)
    if path.suffix == ".zarr":
        return xr.open_zarr(str(path), consolidated=False)
    return xr.open_dataset(str(path))


def open_results(path):
    """Open a sweep's results (Zarr or netCDF) as an `xarray.Dataset` (lazily)."""
    return _open(path)
