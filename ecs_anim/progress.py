"""A long run of steps says how far it is on stderr (``App.step``; docs/architecture.md, time)."""

from __future__ import annotations

import sys as _sys
import time as _time

PROGRESS_AFTER = 2.0
"""Seconds a run of steps goes on before it says how far it is on stderr (None: never)."""


class StepProgress:
    """The progress of ``App.step(n)`` on stderr, once it has run PROGRESS_AFTER seconds: the
    simulated time reached, the share of the steps and the time left, rewritten in place on a
    terminal (every few seconds as a line of its own elsewhere). ``close()`` ends the line, so
    Ctrl-C's message starts on a line of its own."""

    def __init__(self, total: int, end: float):
        self.total, self.end = total, end
        self.start = _time.perf_counter()
        self.shown = 0.0  # when it last wrote (0: never)

    def __call__(self, done: int, time: float) -> None:
        if PROGRESS_AFTER is None:
            return
        now = _time.perf_counter()
        elapsed = now - self.start
        tty = _sys.stderr.isatty()
        if elapsed < PROGRESS_AFTER or now - self.shown < (0.25 if tty else 5.0):
            return
        left = elapsed * (self.total - done) / max(done, 1)
        text = (f"simulating: t = {time:.4g} of {self.end:.4g} s, {100 * done / self.total:.0f}% "
                f"({done:,} of {self.total:,} steps), about {left:.0f} s left")
        _sys.stderr.write(f"\r{text}\x1b[K" if tty else text + "\n")
        _sys.stderr.flush()
        self.shown = now

    def close(self) -> None:
        if self.shown and _sys.stderr.isatty():
            _sys.stderr.write("\n")
            _sys.stderr.flush()
