"""The in-process chunk loop (`sweep._run._run_local`): several chunks at once on solver threads,
dispatched in order and handed on in order, whatever order they finish in; a stop or a fault in
the caller ends it without waiting on chunks that never start.

The chunk functions are stand-ins (no JAX): `dispatch` and `collect` are replaced so that the
tests choose which chunk is slow. What the loop does with real chunks (results, resume,
interrupt, kill -9) is tested end to end in test_sweep.py and test_durability.py.
"""

import threading
import time

import pytest

from springwing_jax.sweep import _chunks, _run


class _Spec:
    chunk_size = 1


@pytest.fixture
def fake_chunks(monkeypatch):
    """`dispatch` records its order; `collect` sleeps `delays[start]` seconds, then returns the
    chunk's start."""
    log = {"dispatched": [], "delays": {}, "running": 0, "most": 0}
    lock = threading.Lock()

    def dispatch(spec, start):
        with lock:
            log["dispatched"].append(start)
        return start

    def collect(spec, start):
        with lock:
            log["running"] += 1
            log["most"] = max(log["most"], log["running"])
        time.sleep(log["delays"].get(start, 0.001))
        with lock:
            log["running"] -= 1
        return {"start": start}

    monkeypatch.setattr(_chunks, "dispatch", dispatch)
    monkeypatch.setattr(_chunks, "collect", collect)
    return log


def _todo(n):
    return [(i, 10 * i) for i in range(n)]


@pytest.mark.parametrize("streams", [1, 2, 3])
def test_results_in_order_when_later_chunks_finish_first(fake_chunks, monkeypatch, streams):
    monkeypatch.setattr(_run, "STREAMS", streams)
    # The first chunk (and the fourth) finish last; every chunk lasts long enough (20 ms) for
    # `streams` of them to overlap even when a busy machine starts the threads late.
    fake_chunks["delays"] = {10 * i: 0.02 for i in range(8)} | {0: 0.2, 30: 0.1}
    got = []
    _run._run_local(_Spec(), _todo(8), lambda i, r: got.append((i, r["start"])), _run._Stop())
    assert got == [(i, 10 * i) for i in range(8)]
    assert fake_chunks["dispatched"] == [10 * i for i in range(8)]
    assert fake_chunks["most"] == streams  # that many chunks did compute at once


def test_dispatched_in_order_under_concurrency(fake_chunks, monkeypatch):
    """Each solver thread waits for the previous chunk's dispatch, so even when one thread is
    held up the chunks are dispatched in the order of `todo`."""
    monkeypatch.setattr(_run, "STREAMS", 3)
    real = _chunks.dispatch

    def slow_every_other(spec, start):
        if start % 20 == 0:
            time.sleep(0.02)
        return real(spec, start)

    monkeypatch.setattr(_chunks, "dispatch", slow_every_other)
    _run._run_local(_Spec(), _todo(12), lambda i, r: None, _run._Stop())
    assert fake_chunks["dispatched"] == [10 * i for i in range(12)]


def test_stop_ends_dispatching(fake_chunks, monkeypatch):
    monkeypatch.setattr(_run, "STREAMS", 2)
    stop = _run._Stop()
    got = []

    def on_result(i, r):
        got.append(i)
        if i == 2:
            stop.signum = 2

    _run._run_local(_Spec(), _todo(20), on_result, stop)
    assert got == [0, 1, 2]
    # Chunks 3 and 4 may have been in flight (2 streams and 1 queued); nothing after them.
    assert fake_chunks["dispatched"][:3] == [0, 10, 20]
    assert len(fake_chunks["dispatched"]) <= 6


@pytest.mark.parametrize("streams", [1, 2, 4])
def test_a_fault_in_the_caller_ends_the_loop(fake_chunks, monkeypatch, streams):
    """A writer fault raised in `on_result` comes out of the loop at once, the queued chunks
    cancelled, and the loop does not hang. (The race that cancelling latest first closes, a
    solver thread starting between two cancels, is too narrow to provoke here.)"""
    monkeypatch.setattr(_run, "STREAMS", streams)
    fake_chunks["delays"] = {10 * i: 0.01 for i in range(40)}

    def on_result(i, r):
        if i == 1:
            raise OSError("disk full")

    done = []

    def run():
        with pytest.raises(OSError, match="disk full"):
            _run._run_local(_Spec(), _todo(40), on_result, _run._Stop())
        done.append(True)

    thread = threading.Thread(target=run)
    thread.start()
    thread.join(timeout=10)
    assert done == [True], "the loop hung after a fault"
    assert len(fake_chunks["dispatched"]) <= 2 + streams + 1
