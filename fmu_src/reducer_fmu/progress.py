"""The one progress display of the command-line tools: a line on stderr,
rewritten at most twice a second, for runs longer than ``after`` seconds."""
from __future__ import annotations

import sys
import time


class Progress:
    """``bar(done, note="")`` shows ``done`` of ``total`` as a bar, or with
    ``total=None`` as a count (e.g. a fit's evaluations), with an optional
    note; ``close()`` ends the line if one was shown. A context manager."""

    def __init__(self, total: float | None, label: str, after: float = 2.0, stream=None):
        self.total, self.label, self.after = total, label, after
        self.stream = stream or sys.stderr
        self.t0 = time.perf_counter()
        self.last = self.t0
        self.shown = False

    def __call__(self, done: float, note: str = "") -> None:
        now = time.perf_counter()
        finished = self.total is not None and done >= self.total
        if now - self.t0 < self.after or (now - self.last < 0.5 and not finished):
            return
        self.last, self.shown = now, True
        if self.total is None:
            line = f"{self.label} {done:g}"
        else:
            frac = min(done / self.total, 1.0) if self.total > 0 else 1.0
            line = f"{self.label} [{'#' * int(30 * frac):<30}] {100 * frac:5.1f}%"
        self.stream.write(f"\r{line}  {now - self.t0:6.1f} s{'  ' + note if note else ''}    ")
        self.stream.flush()

    def close(self) -> None:
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()
            self.shown = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
