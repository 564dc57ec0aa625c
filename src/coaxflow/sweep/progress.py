"""Progress of a sweep: a tqdm bar on a terminal, plain lines otherwise, or a caller's function.

``progress`` of :func:`coaxflow.sweep.sweep`: ``None`` shows the bar on a terminal and nothing
otherwise; ``True`` the bar on a terminal and plain lines otherwise (one at the start, then one
per tenth of the cases or every 10 s); ``False`` nothing; a callable is called as
``f(done, total, failed)`` after every batch.
"""

from __future__ import annotations

import enum
import math
import sys
import time

__all__ = ["Progress"]

#: Seconds between two plain progress lines at the most (a line also marks every tenth of the cases).
LINE_INTERVAL = 10.0


class _Show(enum.Enum):
    NOTHING = "nothing"
    BAR = "bar"
    LINES = "lines"
    CALL = "call"


def _duration(s: float) -> str:
    """A time left as a person says it: seconds below 90 s, minutes below 90 min, else hours."""
    if s < 90:
        return f"{s:.0f} s"
    if s < 5400:
        return f"{s / 60:.0f} min"
    return f"{s / 3600:.1f} h"


class Progress:
    """Counts finished cases (``total`` in all, ``initial`` already done) and shows them per ``mode``."""

    def __init__(self, mode, total: int, initial: int, intro: str | None = None):
        self.total, self.done, self.failed = total, initial, 0
        self._initial, self._t0 = initial, time.monotonic()
        self._last_line, self._last_decile = self._t0, initial * 10 // max(total, 1)
        stream = sys.stderr
        tty = stream is not None and stream.isatty()
        self._call = None
        if callable(mode) and not isinstance(mode, bool):
            self._show, self._call = _Show.CALL, mode
        elif mode in (None, True) and tty:
            self._show = _Show.BAR
        elif mode is True:
            self._show = _Show.LINES
        else:
            self._show = _Show.NOTHING
        if mode is True and intro:
            self._line(intro + (f"; {initial} already done" if initial else ""))
        self._bar = None
        if self._show is _Show.BAR:
            from tqdm import tqdm

            self._bar = tqdm(total=total, initial=initial, unit="case", desc="sweep", file=stream, dynamic_ncols=True, smoothing=0.1)

    def _line(self, text):
        print(f"sweep: {text}", file=sys.stderr, flush=True)

    def update(self, n: int = 1, failed: int = 0):
        """``n`` more cases finished, ``failed`` of them failed."""
        self.done += n
        self.failed += failed
        if self._bar is not None:
            self._bar.update(n)
            if self.failed:
                self._bar.set_postfix(failed=self.failed, refresh=False)
        elif self._call is not None:
            self._call(self.done, self.total, self.failed)
        elif self._show is _Show.LINES:
            self._maybe_line()

    def _maybe_line(self):
        now = time.monotonic()
        decile = self.done * 10 // max(self.total, 1)
        if self.done == self.total or decile > self._last_decile or now - self._last_line >= LINE_INTERVAL:
            self._last_decile, self._last_line = decile, now
            elapsed = now - self._t0
            rate = (self.done - self._initial) / elapsed if elapsed > 0 else float("nan")
            left = (self.total - self.done) / rate if rate > 0 else float("nan")
            fail = f", {self.failed} failed" if self.failed else ""
            eta = f", about {_duration(left)} left" if self.done < self.total and math.isfinite(left) else ""
            self._line(f"{self.done}/{self.total} cases ({100 * self.done / max(self.total, 1):.0f} %){fail}, {rate:.3g} cases/s{eta}")

    def close(self):
        if self._bar is not None:
            self._bar.close()
