"""A minimal progress line: points done, points per second, ETA. Quiet when not a terminal."""

import sys
import time


class Progress:
    def __init__(self, total, *, enabled=None, stream=None):
        self.stream = stream or sys.stderr
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self.total = total
        self.done = 0
        self.start = time.perf_counter()
        self.started_at = 0

    def skip(self, n):
        """Points already done before this run (resumed): counted, not timed."""
        self.done += n
        self.started_at = self.done

    def update(self, n):
        self.done += n
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self.start
        rate = (self.done - self.started_at) / elapsed if elapsed > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else float("nan")
        eta = time.strftime("%H:%M:%S", time.gmtime(left)) if left == left else "--:--:--"
        self.stream.write(
            f"\r  {self.done:>{len(str(self.total))}}/{self.total} points"
            f"  {rate:10,.0f} points/s  ETA {eta}"
        )
        self.stream.flush()

    def close(self):
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()
