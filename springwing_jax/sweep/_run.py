"""Running a sweep: chunks solved in order, written to the durable work store as they finish.

In process, `STREAMS` chunks compute at once on solver threads (dispatched in order), and a
writer thread stores finished chunks in order, so the solver computes while the disk writes.
With a dask cluster the workers solve and the client writes. Either way one process writes,
holding the output's lock, and `SIGINT`/`SIGTERM` stop the run between chunks, keeping every
finished one.
"""

import collections
import queue
import signal
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from . import _chunks
from ._distributed import run_distributed
from ._progress import Progress
from ._store import (
    FinalZarr,
    StoreFault,
    WorkStore,
    acquire,
    check_output,
    dataset,
    fault,
    finalize,
    open_results,
    remove,
    work_path,
)


class SweepInterrupted(Exception):
    """A sweep stopped by a signal; every finished chunk is kept for `--resume`."""

    def __init__(self, signum, done, total):
        self.signum, self.done, self.total = signum, done, total
        super().__init__(
            f"interrupted: {done} of {total} chunks done; run again with --resume")


class _Stop:
    """Set by SIGINT/SIGTERM: the run stops dispatching and keeps what it has finished."""

    def __init__(self):
        self.signum = None

    def __bool__(self):
        return self.signum is not None


class _stop_on_signals:
    """Turn SIGINT and SIGTERM into `stop` for the duration (main thread only). The first signal
    restores the previous handlers, so a second one acts at once."""

    def __init__(self, stop):
        self.stop, self.previous = stop, {}

    def _handler(self, signum, frame):
        self.stop.signum = signum
        self._restore()

    def _restore(self):
        for signum, handler in self.previous.items():
            signal.signal(signum, handler)
        self.previous = {}

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for signum in (signal.SIGINT, signal.SIGTERM):
                self.previous[signum] = signal.signal(signum, self._handler)
        return self

    def __exit__(self, *exc):
        self._restore()


# Chunks solved at once in process, each on a solver thread of its own. XLA:CPU splits every
# step of a chunk's batch over the cores and waits at its end for the slowest part; a second
# chunk computing beside it fills those waits (`python -m benchmarks.studies.streams`).
STREAMS = 2


class _Writer:
    """Stores finished chunks on a thread of its own; its faults are raised in the caller."""

    def __init__(self, store, progress, final=None, done=()):
        self.store, self.progress, self.final = store, progress, final
        self.queue = queue.Queue(maxsize=2)
        self.error = None  # the fault not yet raised in the caller
        self.failed = False  # set at the first fault, never cleared: nothing is stored after it
        self.first_written = None
        self.thread = threading.Thread(target=self._loop, args=(done,), name="springwing-writer",
                                       daemon=True)
        self.thread.start()

    def _loop(self, done):
        try:
            if self.final is not None:
                self.final.start(done)
        except BaseException as err:  # noqa: BLE001 - handed to the caller
            self._fail(err)
        while (item := self.queue.get()) is not None:
            # After a fault the queued chunks are dropped, even once the caller has taken the
            # fault (`_raise` clears `error`): they are recomputed on --resume.
            if self.failed:
                continue
            index, results = item
            try:
                self.store.write_chunk(index, results)
                if self.final is not None:
                    self.final.chunk_done(index)
            except OSError as err:
                self._fail(err if isinstance(err, StoreFault) else fault(
                    err, "write", self.final.path if self.final else self.store.path))
                continue
            except BaseException as err:  # noqa: BLE001 - handed to the caller
                self._fail(err)
                continue
            if self.first_written is None:
                self.first_written = time.perf_counter()
            self.progress.update(len(next(iter(results.values()))))

    def _fail(self, err):
        self.failed = True
        self.error = err

    def _raise(self):
        if self.error is not None:
            error, self.error = self.error, None
            raise error

    def __call__(self, index, results):
        while True:
            self._raise()
            try:
                self.queue.put((index, results), timeout=0.1)
                return
            except queue.Full:
                pass

    def close(self):
        """Write what is queued, stop the thread, and raise its fault if it met one."""
        if self.thread.is_alive():
            self.queue.put(None)
            self.thread.join()
        self._raise()


def _run_local(spec, todo, on_result, stop):
    """Solve `todo` in this process, up to `STREAMS` chunks at once on solver threads, handing
    each chunk's results to `on_result` in order, on this thread. Chunks are dispatched in the
    order of `todo` (each solver thread waits for the previous chunk's dispatch, so the first
    one also compiles the chunk function alone). Once `stop` is set nothing more is dispatched,
    and chunks still in flight are dropped, as after a kill."""

    def solve(start, previous, dispatched):
        previous.wait()
        try:
            handle = _chunks.dispatch(spec, start)
        finally:
            dispatched.set()
        return _chunks.collect(spec, handle)

    pending = collections.deque()
    previous = threading.Event()
    previous.set()
    # The pool starts tasks in the order they were submitted, so every started task's
    # predecessor has started too, and the chain of events cannot stall.
    with ThreadPoolExecutor(STREAMS, thread_name_prefix="springwing-solver") as pool:
        try:
            for index, start in todo:
                if stop:
                    return
                dispatched = threading.Event()
                pending.append((index, pool.submit(solve, start, previous, dispatched)))
                previous = dispatched
                if len(pending) > STREAMS:
                    i, future = pending.popleft()
                    on_result(i, future.result())
            while pending and not stop:
                i, future = pending.popleft()
                on_result(i, future.result())
        finally:
            # Latest first: a task can only start once every earlier one has, so no started
            # task then waits for the dispatch of a cancelled one.
            for _, future in reversed(pending):
                future.cancel()


def _run_chunks(spec, todo, on_result, stop, scheduler, workers):
    if scheduler is None and workers is None:
        _run_local(spec, todo, on_result, stop)
    else:
        run_distributed(spec, todo, on_result, stop, scheduler=scheduler, workers=workers)


def _discard(final):
    """Remove a half-written final store after a fault (it is rewritten on `--resume`)."""
    if final is not None:
        try:
            remove(final.path)
        except OSError:
            pass


def _stderr(message):
    print(message, file=sys.stderr, flush=True)


def run_sweep(spec, out=None, *, resume=False, overwrite=False, progress=None,
              scheduler=None, workers=None, log=None, timings=None, open_result=True):
    """Run a validated sweep; return the labelled `xarray.Dataset`.

    **Arguments:**

    - `spec`: a `SweepSpec` (from `load_sweep` / `parse_sweep`).
    - `out`: optional output path ending in `.zarr` or `.nc`; results are stored durably chunk
      by chunk and the Dataset returned is opened from it. Without `out` everything stays in
      memory.
    - `resume`: finish an interrupted sweep at `out`, recomputing only unfinished or damaged
      chunks; on a finished `out`, do nothing.
    - `overwrite`: replace an existing output (once the new one is complete).
    - `progress`: `True`/`False` to force progress reports on or off; default on (a redrawn
      line on a terminal, a line every 10% or 60 s otherwise).
    - `scheduler`, `workers`: farm chunks to a dask.distributed cluster at that address, or to
      a local cluster of `workers` processes.
    - `log`: where one-line notes go (`recomputed 1 damaged chunk`, ...); default stderr.
    - `timings`: optional dict, filled with seconds since the call: `first_chunk` (the first
      chunk stored: start-up and compilation), `chunks` (all stored), `total`.
    - `open_result`: with `out`, return the Dataset opened (lazily) from it; False returns
      None instead, and a Zarr sweep then never imports xarray or dask (the CLI reads its
      summary straight from the store).

    **Raises:** `StoreError` (bad output path, exit 2 in the CLI), `StoreBusy` (another sweep
    is writing `out`), `StoreFault` (a filesystem fault while running; finished chunks are
    kept), `SweepInterrupted` (SIGINT or SIGTERM; finished chunks are kept).
    """
    log = log or _stderr
    timings = {} if timings is None else timings
    t0 = time.perf_counter()
    if spec.analysis == "hysteresis":  # branches, not chunks (`_hysteresis.py`)
        from ._hysteresis import run_hysteresis

        if out is not None:
            check_output(Path(out), resume=resume, overwrite=overwrite)
        ds = run_hysteresis(spec, out, overwrite=overwrite, progress=progress, resume=resume,
                            scheduler=scheduler, workers=workers)
        timings["total"] = time.perf_counter() - t0
        return (open_results(out) if open_result else None) if out is not None else ds
    todo = _chunks.chunk_starts(spec)
    bar = Progress(spec.size, len(todo), enabled=progress)
    if out is None:
        parts = {}

        def keep(index, results):
            parts[index] = results
            bar.update(len(next(iter(results.values()))))

        try:
            _run_chunks(spec, todo, keep, _Stop(), scheduler, workers)
        finally:
            bar.close()
        names = _chunks.output_variables(spec)
        return dataset(spec, {n: np.concatenate([parts[i][n] for i, _ in todo]) for n in names})

    out = Path(out)
    check_output(out, resume=resume, overwrite=overwrite)
    lock, created = acquire(out)
    try:
        _run_stored(spec, out, todo, bar, log, lock, created, resume, overwrite,
                    scheduler, workers, timings, t0)
    finally:
        lock.release()
        timings["total"] = time.perf_counter() - t0
    return open_results(out) if open_result else None


def _run_stored(spec, out, todo, bar, log, lock, created, resume, overwrite, scheduler,
                workers, timings, t0):
    partial = work_path(out)
    if resume and out.exists():
        remove(partial)  # ours (just made), or left by a run stopped after its final rename
        log(f"{out} is already complete; nothing to do")
        return
    store = None
    if not created and not overwrite:
        store = WorkStore.open(partial, spec)  # a different sweep's store: StoreError
        if store is not None and not resume:
            check_output(out, resume=False, overwrite=False)  # appeared meanwhile: refuse
    damaged = []
    if store is None:
        store = WorkStore.create(partial, spec)
        done = set()
    else:
        marked = store.marked_chunks()
        damaged = [i for i in sorted(marked) if i < len(todo) and not store.verify_chunk(i)]
        for i in damaged:
            store.discard_marker(i)
        done = marked - set(damaged)
    remaining = [(i, s) for i, s in todo if i not in done]
    bar.skip(sum(store._size(i) for i in done), len(done))
    stop = _Stop()
    with _stop_on_signals(stop):
        final = FinalZarr(store, out) if out.suffix == ".zarr" else None
        # In process, the chunk function is lowered before the writer thread starts and
        # compiled (loaded from the cache) while it starts: the two overlap instead of taking
        # turns at Python's global lock (`python -m benchmarks.studies.sweep_startup`).
        compile_chunk = (_chunks.prepare(spec) if remaining and scheduler is None
                         and workers is None else None)
        try:
            writer = _Writer(store, bar, final, done)
            try:
                try:
                    if compile_chunk is not None:
                        compile_chunk()
                    _run_chunks(spec, remaining, writer, stop, scheduler, workers)
                except KeyboardInterrupt:
                    stop.signum = signal.SIGINT
            finally:
                bar.close()
                writer.close()
        except KeyboardInterrupt:
            stop.signum = signal.SIGINT
        except StoreFault as err:
            _discard(final)
            saved = len(store.marked_chunks())
            raise StoreFault(err.errno, f"{err}; {saved} of {len(todo)} chunks are saved in "
                                        f"{partial}: fix this and run again with --resume"
                             ) from None
        if writer.first_written is not None:
            timings["first_chunk"] = writer.first_written - t0
        timings["chunks"] = time.perf_counter() - t0
        if stop:
            raise SweepInterrupted(stop.signum, len(store.marked_chunks()), len(todo))
        # A signal from here on is noted and ignored: finishing takes seconds, not chunks.
        try:
            finalize(store, out, final)
        except StoreFault as err:
            _discard(final)
            raise StoreFault(err.errno, f"{err}; all {len(todo)} chunks are saved in "
                                        f"{partial}: fix this and run again with --resume"
                             ) from None
    try:
        remove(partial)
    except OSError as err:
        log(f"warning: {out} is complete but {partial} could not be removed ({err.strerror})")
    if damaged:
        log(f"recomputed {len(damaged)} damaged chunk{'s' if len(damaged) > 1 else ''} "
            "(data that did not match its checksum)")
