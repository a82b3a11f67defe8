"""A text progress bar for long runs, as a step hook of the execution.

Drawn on a stream (default ``sys.stderr``) only if that stream is a tty, and only once the
run has taken ``delay`` seconds of wall time; redrawn at most every ``interval`` seconds.
"""
from __future__ import annotations

import sys
import time as _time
from typing import Callable, TextIO

from .execution import NEVER


class ProgressBar:
    """``[#####-----]  42%  t = 2.52 / 6 s  ETA 3 s`` on one line, erased by a final newline.

    Args:
        stream: where to draw (default ``sys.stderr`` at start of the run).
        delay: wall time [s] before the bar first appears.
        interval: minimum wall time [s] between redraws.
        width: bar width in characters.
        clock: wall clock [s] (``time.monotonic``).
    """

    def __init__(self, stream: TextIO | None = None, delay: float = 2.0, interval: float = 0.2,
                 width: int = 30, clock: Callable[[], float] = _time.monotonic):
        self.stream = stream
        self.delay = delay
        self.interval = interval
        self.width = width
        self.clock = clock
        self.drawn = False

    def start(self, execution, k: int, k_end: int) -> int:
        """Begin a run from grid index ``k`` to ``k_end``; wake about 500 times during it."""
        self._out = self.stream if self.stream is not None else sys.stderr
        self._k0, self._k_end = k, k_end
        self._t_end = execution.start_time + k_end * execution.step_size
        self._t0 = self._last = self.clock()
        self.drawn = False
        isatty = getattr(self._out, "isatty", None)
        self._stride = max(1, (k_end - k) // 500)
        return k + self._stride if isatty is not None and isatty() and k_end > k else NEVER

    def commence(self, k: int, t: float) -> int:
        """Redraw if due; return the next grid index to be called at."""
        now = self.clock()
        if now - self._t0 >= self.delay and now - self._last >= self.interval:
            self._last = now
            self._draw(k, t, now)
        return k + self._stride

    def _draw(self, k: int, t: float, now: float):
        fraction = (k - self._k0) / (self._k_end - self._k0)
        filled = int(round(fraction * self.width))
        eta = (now - self._t0) * (1 - fraction) / fraction if fraction > 0 else float("nan")
        self._out.write(f"\r[{'#' * filled}{'-' * (self.width - filled)}] {fraction:4.0%}  "
                        f"t = {t:.4g} / {self._t_end:.4g} s  ETA {eta:.0f} s ")
        self._out.flush()
        self.drawn = True

    def finish(self, k: int, t: float):
        """Draw the state the run ended in (grid index ``k``, time ``t`` [s]) and end the line,
        if the bar was drawn."""
        if self.drawn:
            self._draw(k, t, self.clock())
            self._out.write("\n")
            self._out.flush()
