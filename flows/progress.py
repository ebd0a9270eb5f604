"""Progress bars on a terminal (stderr), silent when piped or asked to be quiet."""

import contextlib
import sys
import time


class Progress:
    """A one-line bar: ``update(done)`` with done in [0, total]; ``close()`` ends the line."""

    def __init__(self, total, label="", quiet=False, stream=None, min_interval=0.1):
        self.stream = stream or sys.stderr
        self.enabled = (not quiet) and getattr(self.stream, "isatty", lambda: False)()
        self.total = float(total) if total else 1.0
        self.label = label
        self.t0 = time.perf_counter()
        self._last = 0.0
        self.min_interval = min_interval
        self.suffix = ""

    def update(self, done, suffix=None):
        if not self.enabled:
            return
        if suffix is not None:
            self.suffix = suffix
        now = time.perf_counter()
        if now - self._last < self.min_interval and done < self.total:
            return
        self._last = now
        frac = min(max(done / self.total, 0.0), 1.0)
        width = 30
        fill = int(round(frac * width))
        el = now - self.t0
        eta = el / frac - el if frac > 0 else 0.0
        self.stream.write(f"\r{self.label} [{'#' * fill}{'.' * (width - fill)}] {frac * 100:5.1f}% "
                          f"{el:6.1f}s elapsed, {eta:6.1f}s left {self.suffix}   ")
        self.stream.flush()

    def close(self):
        if self.enabled:
            self.update(self.total)
            self.stream.write("\n")
            self.stream.flush()


@contextlib.contextmanager
def progress_bar(label, total, quiet=False):
    """Yield ``update(done, total)`` driving a Progress bar; the line is ended on exit."""
    bar = Progress(total, label=label, quiet=quiet)

    def update(done, n):
        bar.total = float(n) if n else 1.0
        bar.update(done)

    try:
        yield update
    finally:
        bar.close()
