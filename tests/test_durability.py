"""Sweeps that survive real faults: concurrent writers, full, read-only or forbidden disks,
signals, torn or truncated chunk files, and a final Dataset that does not match its chunks.

The faults are real where the machine allows: two `springwing sweep` processes race for one
output; the ENOSPC and read-only cases run on a small tmpfs mounted for the test (skipped, with
the reason, where mounting is not permitted); permission denied runs a sweep as user `nobody`;
SIGTERM is sent to a running sweep. Every sweep is the tiny one of `test_sweep.py` (dimensional
series, `chunk_size = 16`), so the chunk function is compiled once per process and the
subprocesses share one compilation cache in pytest's temporary folder.
"""

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import cli, compile_cache_in_tmp, file_tree
from test_sweep import CHUNK, assert_same_results, sweep_toml

from springwing_jax.sweep import (
    StoreBusy,
    StoreFault,
    SweepInterrupted,
    _chunks,
    _store,
    load_sweep,
    open_results,
    run_sweep,
)
from springwing_jax.sweep._progress import Progress

# 2 x 2 x 15 x 16 = 960 points, 60 chunks of 16.
BIG = {"motor_amplitude": "{ linspace = [10.0, 80.0, 15] }",
       "frequency": "{ linspace = [0.5, 4.0, 16] }"}
N_CHUNKS = 60


cache_dir = pytest.fixture(scope="module", autouse=True,
                        name="cache_dir")(
    compile_cache_in_tmp)


@pytest.fixture(scope="module")
def big_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("big") / "big.toml"
    path.write_text(sweep_toml(BIG))
    return path


@pytest.fixture(scope="module")
def big_reference(big_file):
    return run_sweep(load_sweep(big_file), progress=False)


def springwing(*args):
    script = Path(sys.executable).parent / "springwing"
    command = [str(script)] if script.exists() else [sys.executable, "-m", "springwing_jax.cli"]
    return [*command, *map(str, args)]


def start(*args, log, **kw):
    with open(log, "w") as stderr:
        return subprocess.Popen(springwing(*args), stdout=subprocess.DEVNULL, stderr=stderr,
                                env=os.environ.copy(), **kw)


def wait_for_markers(proc, out, log, at_least=1):
    done = _store.work_path(out) / "done"
    deadline = time.monotonic() + 300
    while not (done.is_dir() and len([p for p in done.iterdir() if p.name.isdigit()])
               >= at_least):
        assert proc.poll() is None, f"sweep exited early:\n{Path(log).read_text()}"
        assert time.monotonic() < deadline, "no chunk finished within 300 s"
        time.sleep(0.002)


def markers(out):
    return {int(p.name) for p in (_store.work_path(out) / "done").iterdir() if p.name.isdigit()}


def one_error_line(err):
    lines = err.strip().splitlines()
    errors = [line for line in lines if line.startswith("springwing: error: ")]
    assert "Traceback" not in err, err
    assert errors == [lines[-1]], err
    return errors[0]


# ------------------------------------------------------------------------------ one writer


def test_two_concurrent_writers(tmp_path, big_file, big_reference):
    """Two sweeps started at once on one output: one writes it, the other exits 2 at once naming
    the winner's pid, and the result equals a clean run bit for bit."""
    out = tmp_path / "cc.zarr"
    logs = [tmp_path / "a.txt", tmp_path / "b.txt"]
    procs = [start("sweep", big_file, "--out", out, "--no-progress", log=log) for log in logs]
    for p in procs:
        p.wait(timeout=600)
    codes = [p.returncode for p in procs]
    assert sorted(codes) == [0, 2], [log.read_text() for log in logs]
    winner, loser = (0, 1) if codes[0] == 0 else (1, 0)
    line = one_error_line(logs[loser].read_text())
    assert line == (f"springwing: error: {out} is being written by another sweep "
                    f"(pid {procs[winner].pid})"), line
    assert_same_results(open_results(out), big_reference)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.txt", "cc.zarr"]


def test_second_writer_touches_nothing(tmp_path, big_file, capsys):
    """While a lock is held (here by this process), a second sweep, `--resume`, `--overwrite`
    and the dask backend all refuse at once, without changing the work store."""
    out = tmp_path / "held.nc"
    lock, created = _store.acquire(out)
    try:
        assert created
        before = sorted(os.listdir(_store.work_path(out)))
        for extra in ([], ["--resume"], ["--overwrite"], ["--workers", "1"]):
            code, stdout, err = cli(["sweep", big_file, "--out", out, *extra], capsys)
            assert code == 2 and stdout == "", err
            assert one_error_line(err) == (f"springwing: error: {out} is being written by "
                                           f"another sweep (pid {os.getpid()})")
        with pytest.raises(StoreBusy):
            run_sweep(load_sweep(big_file), out, resume=True, workers=1, progress=False)
        assert sorted(os.listdir(_store.work_path(out))) == before
        assert not out.exists()
    finally:
        lock.release()
    assert _store.lock_holder(_store.work_path(out)) is None


# ---------------------------------------------------------------------------------- signals


def test_sigterm_then_resume(tmp_path, big_file, big_reference, capsys):
    """SIGTERM mid-run: the sweep stops between chunks, keeps them, says how many, exits 143;
    `--resume` finishes it equal to a clean run; `--resume` again says it is complete."""
    out = tmp_path / "term.zarr"
    log = tmp_path / "log.txt"
    proc = start("sweep", big_file, "--out", out, "--no-progress", log=log)
    try:
        wait_for_markers(proc, out, log)
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=120)
    finally:
        proc.kill()
        proc.wait()
    err = log.read_text()
    assert proc.returncode == 128 + signal.SIGTERM, err
    m = re.fullmatch(r"interrupted: (\d+) of (\d+) chunks done; run again with --resume",
                     err.strip().splitlines()[-1])
    assert m, err
    done = markers(out)
    assert int(m[1]) == len(done) and 1 <= len(done) < N_CHUNKS and int(m[2]) == N_CHUNKS
    assert "Traceback" not in err and not out.exists()
    assert _store.lock_holder(_store.work_path(out)) is None

    code, _, err = cli(["sweep", big_file, "--out", out, "--resume", "--no-progress"], capsys)
    assert code == 0, err
    assert_same_results(open_results(out), big_reference)
    assert not _store.work_path(out).exists()

    code, _, err = cli(["sweep", big_file, "--out", out, "--resume"], capsys)
    assert code == 0 and err.strip() == f"{out} is already complete; nothing to do"


def test_sigint_in_process_keeps_chunks(tmp_path, monkeypatch, big_file):
    """SIGINT (Ctrl-C) delivered while chunks are written: `SweepInterrupted` with signal 2."""
    spec = load_sweep(big_file)
    out = tmp_path / "int.zarr"
    real = _store.WorkStore.write_chunk
    calls = []

    def write_then_signal(self, index, results):
        real(self, index, results)
        calls.append(index)
        if len(calls) == 3:
            os.kill(os.getpid(), signal.SIGINT)

    monkeypatch.setattr(_store.WorkStore, "write_chunk", write_then_signal)
    # The handler in force before the run (SIG_IGN where the test runner was started in the
    # background by a non-interactive shell) must be the one in force after it.
    before = signal.getsignal(signal.SIGINT)
    with pytest.raises(SweepInterrupted) as raised:
        run_sweep(spec, out, progress=False)
    assert raised.value.signum == signal.SIGINT
    assert 3 <= raised.value.done == len(markers(out)) < N_CHUNKS
    assert signal.getsignal(signal.SIGINT) is before


# ---------------------------------------------------------------- damaged and torn chunks


def _interrupted_store(tmp_path, monkeypatch, spec, after):
    """A work store with chunks 0 ... after-1 marked (the sweep interrupted on the next)."""
    out = tmp_path / "torn.zarr"
    real = _store.WorkStore.write_chunk
    calls = []

    def flaky(self, index, results):
        calls.append(index)
        if len(calls) > after:
            raise KeyboardInterrupt
        return real(self, index, results)

    monkeypatch.setattr(_store.WorkStore, "write_chunk", flaky)
    with pytest.raises(SweepInterrupted):
        run_sweep(spec, out, progress=False)
    monkeypatch.setattr(_store.WorkStore, "write_chunk", real)
    assert markers(out) == set(range(after))
    return out


def _truncate(path):
    with open(path, "r+b") as f:
        f.truncate(path.stat().st_size // 2)


def _flip_byte(path):
    data = bytearray(path.read_bytes())
    data[len(data) // 3] ^= 0x40
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("damage", [_truncate, _flip_byte, Path.unlink],
                         ids=["truncated", "bit-flip", "deleted"])
def test_damaged_chunk_is_recomputed(tmp_path, monkeypatch, capsys, big_file, big_reference,
                                     damage):
    """A chunk file whose data no longer matches its marker's checksum (torn, corrupted or
    lost) is found by `--resume`, reported, and recomputed; the result equals a clean run."""
    spec = load_sweep(big_file)
    out = _interrupted_store(tmp_path, monkeypatch, spec, after=4)
    damage(_store.work_path(out) / "chunks" / "2")
    starts = []
    real = _chunks.dispatch
    monkeypatch.setattr(_chunks, "dispatch", lambda s, i: starts.append(i) or real(s, i))
    code, _, err = cli(["sweep", big_file, "--out", out, "--resume", "--no-progress"], capsys)
    assert code == 0, err
    assert "recomputed 1 damaged chunk (" in err
    assert sorted(starts) == [i * CHUNK for i in [2, *range(4, N_CHUNKS)]]
    assert_same_results(open_results(out), big_reference)


def test_writer_stores_nothing_after_its_first_fault():
    """The writer thread drops every chunk queued after a fault, also once the caller has taken
    (and raised) that fault: the durable chunks are exactly those before it, the rest are
    recomputed on `--resume`. (The fault used to be cleared when it was raised, and a chunk
    queued behind the failed one was then stored: a race `test_sweep.py`'s
    `test_resume_of_a_different_sweep_refused` lost once in a fresh-clone CI run.)"""
    from springwing_jax.sweep._run import _Writer

    class Store:
        written = []

        def write_chunk(self, index, results):
            if index == 1:
                raise RuntimeError("chunk 1 cannot be stored")
            self.written.append(index)

    class Quiet:
        def update(self, n):
            pass

    results = {"x": np.zeros(4)}
    writer = _Writer(Store(), Quiet())
    writer(0, results)
    writer(1, results)
    deadline = time.monotonic() + 30
    while writer.error is None and time.monotonic() < deadline:
        time.sleep(0.01)
    with pytest.raises(RuntimeError, match="chunk 1"):
        writer._raise()  # what the sweep's next call does: the fault is taken
    writer.queue.put((2, results))  # a chunk that was queued behind the failed one
    writer.close()
    assert Store.written == [0]


def test_torn_marker_is_not_done(tmp_path, monkeypatch, big_file, big_reference):
    """A marker cut short (power lost while it was written) counts as not done."""
    spec = load_sweep(big_file)
    out = _interrupted_store(tmp_path, monkeypatch, spec, after=3)
    marker = _store.work_path(out) / "done" / "1"
    marker.write_text(marker.read_text()[:10])
    (_store.work_path(out) / "done" / "2.tmp").write_text("{")  # an unrenamed temporary
    assert_same_results(run_sweep(spec, out, resume=True, progress=False), big_reference)


def test_final_zarr_in_many_blocks(tmp_path, monkeypatch, big_file, big_reference):
    """A final Zarr store of many blocks, some cut short by the grid's edge (blocks of 6 x 16
    points on the last two axes, so each third block along the 15 amplitudes holds 3): its
    block files, written without zarr's array machinery, are byte for byte the files of the
    same sweep with every block written through zarr, and it opens as the in-memory sweep."""
    from springwing_jax.sweep import _blockfiles

    real_chunks, real_write = _store.final_chunks, _blockfiles.BlockFiles.write
    monkeypatch.setattr(_store, "final_chunks", lambda shape: real_chunks(shape, limit=100))
    written = []

    def write(self, corner, values):
        written.append(corner)
        return real_write(self, corner, values)

    monkeypatch.setattr(_blockfiles.BlockFiles, "write", write)
    spec = load_sweep(big_file)
    direct = run_sweep(spec, tmp_path / "direct.zarr", progress=False)
    assert direct["gain"].encoding["chunks"] == (1, 1, 6, 16)
    assert len(written) == 2 * 2 * 3 * len(direct.data_vars)
    assert_same_results(direct, big_reference)
    monkeypatch.setattr(_blockfiles, "block_files", lambda root, dtype: None)
    through = run_sweep(spec, tmp_path / "zarr.zarr", progress=False)
    assert_same_results(through, big_reference)
    assert file_tree(tmp_path / "direct.zarr") == file_tree(tmp_path / "zarr.zarr")


@pytest.mark.parametrize("way", ["block files", "through zarr"])
def test_final_zarr_keeps_the_bits_of_other_nans(tmp_path, monkeypatch, big_file, way):
    """A variable that is `-NaN` throughout (the NaN of `0 / 0` on x86, whose bits are not the
    fill value's) reaches the output with its bits, whichever way its blocks are written: zarr
    by default skips a block it finds NaN throughout and reads the fill value back, which the
    bitwise check would refuse on every `--resume`."""
    from springwing_jax.sweep import _blockfiles

    real = _chunks.collect

    def collect(spec, handle):
        results = real(spec, handle)
        results["phase"] = -np.full_like(results["phase"], np.nan)
        return results

    monkeypatch.setattr(_chunks, "collect", collect)
    if way == "through zarr":
        monkeypatch.setattr(_blockfiles, "block_files", lambda root, dtype: None)
    ds = run_sweep(load_sweep(big_file), tmp_path / "nan.zarr", progress=False)
    phase = ds["phase"].values
    assert phase.tobytes() == (-np.full_like(phase, np.nan)).tobytes()


def test_block_files_read_back_through_zarr(tmp_path, monkeypatch, big_file):
    """The first block of one variable per data type is also read back through zarr: a block
    file put where zarr does not look (a wrong path, which the block files' own read-back
    cannot see) stops the sweep before OUT appears, the chunks kept."""
    from springwing_jax.sweep import _blockfiles

    monkeypatch.setattr(_blockfiles.BlockFiles, "path",
                        lambda self, corner: self.root / "c" / "misplaced")
    spec = load_sweep(big_file)
    out = tmp_path / "misplaced.zarr"
    with pytest.raises(StoreFault, match="differs from its stored chunks"):
        run_sweep(spec, out, progress=False)
    assert not out.exists() and markers(out) == set(range(N_CHUNKS))


@pytest.mark.parametrize("suffix", [".zarr", ".nc"])
def test_final_checked_against_markers(tmp_path, monkeypatch, big_file, big_reference, suffix):
    """If the final Dataset read back differs from the stored chunks (whose checksums the
    markers hold), nothing is renamed to OUT, the chunks stay, and `--resume` (without the
    fault) finishes it correctly. The fault: one value changed on its way to the final store."""
    import zarr

    spec = load_sweep(big_file)
    out = tmp_path / f"final{suffix}"
    if suffix == ".zarr":
        from springwing_jax.sweep import _blockfiles

        def changed(values):
            values = np.array(values, copy=True)
            values.reshape(-1)[-1] += 1e-9
            return values

        # Both ways a block reaches the store: its files written directly, or through zarr.
        real_files, real_zarr = _blockfiles.BlockFiles.write, zarr.Array.__setitem__

        def corrupt_files(self, corner, values):
            if self.root.name == "efficiency":
                values = changed(values)
            return real_files(self, corner, values)

        def corrupt_zarr(self, key, values):
            if self.name.endswith("efficiency"):
                values = changed(values)
            return real_zarr(self, key, values)

        monkeypatch.setattr(_blockfiles.BlockFiles, "write", corrupt_files)
        monkeypatch.setattr(zarr.Array, "__setitem__", corrupt_zarr)
        match = "efficiency at flat points .* differs from its stored chunks"
    else:
        real = _store.WorkStore.read_flat

        def corrupt(self, name, start, stop):
            values = real(self, name, start, stop).copy()
            if name == "efficiency":
                values[-1] += 1e-9
            return values

        monkeypatch.setattr(_store.WorkStore, "read_flat", corrupt)
        match = "efficiency of chunk .* differs from its marker"
    with pytest.raises(StoreFault, match=match):
        run_sweep(spec, out, progress=False)
    assert not out.exists() and markers(out) == set(range(N_CHUNKS))
    assert not (_store.work_path(out) / f"final{suffix}").exists()
    monkeypatch.undo()
    assert_same_results(run_sweep(spec, out, resume=True, progress=False), big_reference)


@pytest.mark.parametrize("suffix", [".zarr", ".nc"])
def test_output_is_durable_before_it_appears(tmp_path, monkeypatch, big_file, suffix):
    """Every file and folder of the output is fsynced before the rename that makes it `OUT`,
    and the folder holding `OUT` after it: a power cut after the rename cannot lose a block."""
    synced, renames = [], []
    real_fsync, real_rename = _store._fsync, os.rename

    def fsync(path, folder):
        synced.append(os.path.abspath(path))
        return real_fsync(path, folder)

    def rename(src, dst):
        renames.append((os.path.abspath(src), os.path.abspath(dst), len(synced)))
        return real_rename(src, dst)

    monkeypatch.setattr(_store, "_fsync", fsync)
    monkeypatch.setattr(os, "rename", rename)
    out = tmp_path / f"durable{suffix}"
    run_sweep(load_sweep(big_file), out, progress=False, open_result=False)
    monkeypatch.undo()
    src, _, before = next(r for r in renames if r[1] == str(out))
    if suffix == ".zarr":
        tree = [str(out)] + [os.path.join(root, name) for root, dirs, files in os.walk(out)
                             for name in dirs + files]
        assert len(tree) > 20  # the layout's arrays, their metadata and blocks
    else:
        tree = [str(out)]
    missing = [p for p in tree if p.replace(str(out), src, 1) not in synced[:before]]
    assert not missing, f"not fsynced before the rename: {missing[:5]}"
    assert str(tmp_path) in synced[before:]  # the rename itself


def test_final_made_only_from_chunks_that_match_their_markers(tmp_path, monkeypatch,
                                                              big_file, big_reference):
    """A chunk damaged after it was stored and checked (between resume's check and the final
    write) stops the final Zarr store instead of entering it."""
    spec = load_sweep(big_file)
    out = tmp_path / "late.zarr"
    real = _store.WorkStore.write_chunk

    def write_then_damage(self, index, results):
        real(self, index, results)
        if index == 7:
            _flip_byte(self.chunks / "7")

    monkeypatch.setattr(_store.WorkStore, "write_chunk", write_then_damage)
    with pytest.raises(StoreFault, match="chunk 7 does not match its marker"):
        run_sweep(spec, out, progress=False)
    monkeypatch.undo()
    assert not out.exists()
    assert_same_results(run_sweep(spec, out, resume=True, progress=False), big_reference)


# -------------------------------------------------------------------------- filesystem faults


@pytest.fixture
def tmpfs(tmp_path):
    """A 256 KiB tmpfs, unmounted afterwards; skipped where mounting is not permitted."""
    mount = shutil.which("mount")
    point = tmp_path / "small"
    point.mkdir()
    if mount is None:
        pytest.skip("no mount command: the disk-full and read-only tests need a small tmpfs")
    run = subprocess.run([mount, "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(point)],
                         capture_output=True, text=True)
    if run.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({run.stderr.strip() or 'not permitted'}): "
                    "the disk-full and read-only tests need one (run as root)")
    yield point
    subprocess.run(["umount", "-l", str(point)], capture_output=True)


def test_disk_full_mid_run_then_resume(tmpfs, big_file, big_reference, capsys):
    """ENOSPC while chunks are written (a real full tmpfs): one line naming the path and the
    cause, exit 1, the finished chunks kept; after space is freed `--resume` equals a clean run."""
    out = tmpfs / "full.zarr"
    log = tmpfs.parent / "log.txt"
    proc = start("sweep", big_file, "--out", out, "--no-progress", log=log)
    proc.wait(timeout=600)
    err = log.read_text()
    assert proc.returncode == 1, err
    line = one_error_line(err)
    m = re.fullmatch(rf"springwing: error: cannot write {re.escape(str(tmpfs))}/\S+: No space "
                     rf"left on device; (\d+) of {N_CHUNKS} chunks are saved in "
                     rf"{re.escape(str(_store.work_path(out)))}: fix this and run again with "
                     r"--resume", line)
    assert m, line
    assert 1 <= int(m[1]) == len(markers(out)) < N_CHUNKS
    assert not out.exists()

    subprocess.run(["mount", "-o", "remount,size=16m", str(tmpfs)], check=True)
    code, _, err = cli(["sweep", big_file, "--out", out, "--resume", "--no-progress"], capsys)
    assert code == 0, err
    assert_same_results(open_results(out), big_reference)


def test_read_only_filesystem(tmpfs, big_file, capsys):
    subprocess.run(["mount", "-o", "remount,ro", str(tmpfs)], check=True)
    out = tmpfs / "ro.zarr"
    code, stdout, err = cli(["sweep", big_file, "--out", out], capsys)
    assert code == 1 and stdout == ""
    assert one_error_line(err) == (f"springwing: error: cannot create {out}.partial: "
                                   "Read-only file system")
    assert list(tmpfs.iterdir()) == []


def test_permission_denied(tmp_path, monkeypatch, capsys, big_file, big_reference):
    """Permission denied creating the work folder, then writing a chunk: one line each, exit 1.

    Root bypasses file permissions (and this machine's interpreter is not reachable by other
    users), so the error is injected where the operating system would raise it."""
    out = tmp_path / "x.zarr"
    real_mkdir = os.mkdir

    def forbidden(path, *args, **kw):
        if str(path).startswith(str(out)):
            raise PermissionError(13, "Permission denied", str(path))
        return real_mkdir(path, *args, **kw)

    monkeypatch.setattr(os, "mkdir", forbidden)
    code, stdout, err = cli(["sweep", big_file, "--out", out], capsys)
    assert code == 1 and stdout == ""
    assert one_error_line(err) == (
        f"springwing: error: cannot create {out}.partial: Permission denied")
    assert list(tmp_path.iterdir()) == []
    monkeypatch.setattr(os, "mkdir", real_mkdir)

    real_open = os.open
    chunk_files = []

    def forbid_fourth_chunk(path, flags, *args, **kw):
        if Path(path).parent.name == "chunks":
            chunk_files.append(path)
            if len(chunk_files) == 4:
                raise PermissionError(13, "Permission denied")
        return real_open(path, flags, *args, **kw)

    monkeypatch.setattr(os, "open", forbid_fourth_chunk)
    code, stdout, err = cli(["sweep", big_file, "--out", out, "--no-progress"], capsys)
    monkeypatch.setattr(os, "open", real_open)
    assert code == 1, err
    m = re.fullmatch(
        rf"springwing: error: cannot write {re.escape(str(chunk_files[3]))}: Permission denied; "
        rf"(\d+) of {N_CHUNKS} chunks are saved in {re.escape(str(out))}\.partial: fix this and "
        r"run again with --resume", one_error_line(err))
    # The writer thread keeps storing the chunks queued behind the failed one, so at least the
    # three before it are saved; the message counts exactly what is on disk.
    assert m and int(m[1]) == len(markers(out)) >= 3, err
    assert_same_results(run_sweep(load_sweep(big_file), out, resume=True, progress=False),
                        big_reference)


@pytest.mark.parametrize("where, code, fragment", [
    ("/proc/x.zarr", 1, "cannot create /proc/x.zarr.partial: "),
    ("{file}/x.zarr", 2, "is not a folder"),
    ("{file}", 2, "must end in .zarr"),
    ("{zfile}", 2, "exists (use --resume to finish it or --overwrite)"),
    ("{zpartial}", 2, "is not a work folder"),
], ids=["proc", "parent-is-a-file", "output-is-a-file", "zarr-named-file",
        "partial-is-a-file"])
def test_unwritable_places(tmp_path, capsys, big_file, where, code, fragment):
    """An output where none can be written: one line naming the path and the cause."""
    (tmp_path / "file").write_text("x")
    (tmp_path / "z.zarr").write_text("x")
    (tmp_path / "p.zarr.partial").write_text("x")
    out = where.format(file=tmp_path / "file", zfile=tmp_path / "z.zarr",
                       zpartial=tmp_path / "p.zarr")
    before = sorted(tmp_path.iterdir())
    got, stdout, err = cli(["sweep", big_file, "--out", out], capsys)
    assert got == code and stdout == "", err
    assert fragment in one_error_line(err)
    assert sorted(tmp_path.iterdir()) == before


# ---------------------------------------------------------------------------- batch progress


def test_progress_lines_in_a_log():
    """Off a terminal: a plain line every 10% of the points (or 60 s), never a redrawn one."""
    import io

    stream = io.StringIO()
    bar = Progress(1000, 100, stream=stream)
    for _ in range(100):
        bar.update(10)
    bar.close()
    lines = stream.getvalue().splitlines()
    assert "\r" not in stream.getvalue()
    assert len(lines) == 10, lines
    assert lines[-1].startswith("  100/100 chunks (100%)") and "points/s" in lines[-1]

    stream = io.StringIO()
    bar = Progress(1000, 100, stream=stream, every_s=0.0)  # the time limit reached each chunk
    for _ in range(5):
        bar.update(10)
    assert len(stream.getvalue().splitlines()) == 5
    assert np.all([" ETA " in line for line in stream.getvalue().splitlines()])

    stream = io.StringIO()
    Progress(1000, 100, stream=stream, enabled=False).update(1000)
    assert stream.getvalue() == ""


def test_cli_summary_has_wall_time(tmp_path, capsys):
    path = tmp_path / "one.toml"
    path.write_text(sweep_toml())
    code, _, err = cli(["sweep", path, "--out", tmp_path / "o.nc"], capsys)
    assert code == 0, err
    assert re.search(r"wrote .*o\.nc: \d+/60 points converged; wall time \d+\.\d s", err), err
    assert re.search(r"4/4 chunks \(100%\)", err), err  # progress is on in a log by default
