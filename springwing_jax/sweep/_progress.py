"""Progress of a sweep: a rewritten line on a terminal, plain lines in a batch log.

On a terminal the line is redrawn after every chunk. Elsewhere (a cluster job's log file) a
plain line is written every 10% of the points or every 60 s, whichever comes first, so a long
sweep shows it is alive without flooding the log.
"""

import sys
import time


def _clock(seconds):
    if seconds != seconds or seconds == float("inf"):
        return "--:--:--"
    return time.strftime("%H:%M:%S", time.gmtime(seconds))


class Progress:
    """Counts points done; `enabled`: True/False forces it on/off, None = auto (on, with the
    terminal or log style chosen from the stream)."""

    def __init__(self, total, chunks, *, enabled=None, stream=None, every_s=60.0,
                 every_fraction=0.1):
        self.stream = stream or sys.stderr
        self.enabled = True if enabled is None else enabled
        try:
            self.terminal = self.stream.isatty()
        except (AttributeError, ValueError):
            self.terminal = False
        self.total, self.chunks = total, chunks
        self.done = self.chunks_done = 0
        self.start = self.last_time = time.perf_counter()
        self.started_at = self.last_done = 0
        self.every_s, self.every_fraction = every_s, every_fraction
        self.drawn = False

    def skip(self, points, chunks):
        """Work already done before this run (resumed): counted, not timed."""
        self.done += points
        self.chunks_done += chunks
        self.started_at = self.last_done = self.done

    def rate(self):
        elapsed = time.perf_counter() - self.start
        return (self.done - self.started_at) / elapsed if elapsed > 0 else 0.0

    def update(self, points):
        self.done += points
        self.chunks_done += 1
        if not self.enabled:
            return
        now = time.perf_counter()
        rate = self.rate()
        eta = _clock((self.total - self.done) / rate if rate > 0 else float("nan"))
        if self.terminal:
            self.stream.write(
                f"\r  {self.done:>{len(str(self.total))}}/{self.total} points"
                f"  {rate:10,.0f} points/s  ETA {eta}"
            )
            self.drawn = True
        elif (self.done - self.last_done >= self.every_fraction * self.total
              or now - self.last_time >= self.every_s or self.done == self.total):
            self.stream.write(
                f"  {self.chunks_done}/{self.chunks} chunks ({100 * self.done / self.total:.0f}%)"
                f"  {rate:,.0f} points/s  ETA {eta}\n"
            )
            self.last_done, self.last_time = self.done, now
        self.stream.flush()

    def close(self):
        if self.drawn:
            self.stream.write("\n")
            self.stream.flush()
            self.drawn = False
