"""What a little work on another thread costs the solver:
`python -m benchmarks.studies.interference`.

Times the sweep chunk function (`jit(vmap(solve_point))`, non-dimensional series, W2 box,
8,192 points a chunk, the engine's compile options) on 20 chunks in a row, alternately alone
and with a background Python thread that compresses 1 MiB buffers (`zlib`, which leaves
Python's lock free) for `--duty` of each 10 ms and sleeps the rest: about `--duty` of one of
the 2 cores, what a sweep's writer thread asks for. It prints the loop's rate alone and with
the thread, their ratio, and the process's CPU per wall second, for each of `--rounds`. With
`--idle` the thread runs at Linux's `SCHED_IDLE` priority. Nothing is asserted.

XLA:CPU splits each step of the batch over both cores and waits for the slower half, so a
thread that takes a core away for a few milliseconds stalls both: the solver loses more than
the thread's share of the machine.
"""

import argparse
import os
import threading
import time
import tomllib
import zlib


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duty", type=float, default=0.2)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--idle", action="store_true")
    args = parser.parse_args(argv)

    import jax

    from springwing_jax.sweep import _chunks, parse_sweep

    from ..w3_sweep_scaling import nondimensional_toml

    spec = parse_sweep(tomllib.loads(nondimensional_toml(100, 100, 100)))
    fn = _chunks.traced_chunk(spec.analysis, spec.model, spec.form,
                              tuple(sorted(spec.solver.items())), spec.chunk_size)
    chunks = [_chunks.chunk_values(spec, i * spec.chunk_size, spec.chunk_size)[0]
              for i in range(0, 120, 6)]
    jax.block_until_ready(fn(chunks[0]))
    points = len(chunks) * spec.chunk_size

    def loop():
        t, c = time.perf_counter(), time.process_time()
        for values in chunks:
            jax.block_until_ready(fn(values))
        wall = time.perf_counter() - t
        return points / wall, (time.process_time() - c) / wall

    stop = threading.Event()

    def busy():
        if args.idle:
            os.sched_setscheduler(threading.get_native_id(), os.SCHED_IDLE, os.sched_param(0))
        data = os.urandom(1 << 20)
        on = 0.01 * args.duty / (1 - args.duty)
        while not stop.is_set():
            t = time.perf_counter()
            while time.perf_counter() - t < on:
                zlib.compress(data, 1)
            time.sleep(0.01)

    print(f"{points:,} points in {len(chunks)} chunks; background thread: {args.duty:.0%} of a "
          f"core{' at SCHED_IDLE' if args.idle else ''}")
    for r in range(args.rounds):
        alone, cores_alone = loop()
        stop.clear()
        thread = threading.Thread(target=busy, daemon=True)
        thread.start()
        try:
            shared, cores_shared = loop()
        finally:
            stop.set()
            thread.join()
        print(f"round {r + 1}: alone {alone:,.0f} points/s ({cores_alone:.2f} cores busy), "
              f"with the thread {shared:,.0f} ({cores_shared:.2f}): x{shared / alone:.2f}",
              flush=True)


if __name__ == "__main__":
    main()
