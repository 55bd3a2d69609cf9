"""Progress of a run on stderr, for the master's :meth:`~cosim.algorithm.master.Master.run`.

On a terminal one line redrawn in place (at most 5 times a second): a bar, the fraction done,
the simulated time, the wall time elapsed and the estimated time left. Elsewhere (a pipe, a log
file, CI) one plain line every 10 % of the run or every 30 s of wall time, whichever comes first,
but not within 2 s of the last (a short run prints its last line only).
:func:`echo` prints a message on a line of its own without breaking a bar being drawn.
"""
from __future__ import annotations

import sys
import time

BAR_WIDTH = 30
REDRAW_S = 0.2          # wall time between redraws on a terminal
LINE_EVERY = 0.1        # fraction of the run between plain lines
LINE_AT_MOST_S = 30.0   # wall time between plain lines, at most
ETA_AFTER = 0.01        # fraction done before the first estimate of the time left (the first steps are slow)
LINE_AT_LEAST_S = 2.0   # wall time between plain lines, at least (a short run: the last line only)

_live: "Progress | None" = None   # the bar drawn on the terminal now, if any


def clock(seconds: float) -> str:
    """Wall time as m:ss or h:mm:ss."""
    minutes, s = divmod(int(round(seconds)), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}:{minutes:02d}:{s:02d}" if hours else f"{minutes}:{s:02d}"


def echo(text: str) -> None:
    """Print ``text`` on its own line to stderr; a bar being drawn is redrawn below it."""
    if _live is not None:
        print("\r\033[K" + text, file=_live.stream, flush=True)
        _live.drawn = 0.0   # redraw at the next update
    else:
        print(text, file=sys.stderr, flush=True)


class Progress:
    """Progress from ``start`` to ``stop`` (simulated s) on ``stream`` (default stderr); ``tty``
    chooses the redrawn bar (default: whether ``stream`` is a terminal) or plain lines."""

    def __init__(self, stream=None, tty: bool | None = None):
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty() if tty is None else tty
        self.start = self.stop = 0.0
        self.began = self.drawn = 0.0
        self.next_fraction, self.printed = LINE_EVERY, -1.0   # plain lines: the next due, the last printed

    def begin(self, start: float, stop: float) -> None:
        """The run goes from ``start`` to ``stop`` (s); the wall clock starts now."""
        global _live
        self.start, self.stop = float(start), float(stop)
        self.began = self.drawn = time.perf_counter()
        self.next_fraction, self.printed = LINE_EVERY, -1.0
        if self.tty:
            _live = self

    def update(self, t: float) -> None:
        """The run reached simulated time ``t`` (s); draw if it is time to."""
        now = time.perf_counter()
        done = (t - self.start) / (self.stop - self.start)
        if self.tty:
            if now - self.drawn >= REDRAW_S:
                self.drawn = now
                print("\r" + self.line(t, done, now), end="", file=self.stream, flush=True)
        elif now - self.drawn >= LINE_AT_MOST_S or (done >= self.next_fraction and now - self.drawn >= LINE_AT_LEAST_S):
            self.drawn = now
            self.next_fraction = (int(done / LINE_EVERY + 1e-9) + 1) * LINE_EVERY
            self.printed = done
            print(self.line(t, done, now), file=self.stream, flush=True)

    def end(self, t: float) -> None:
        """The run stopped at ``t`` (s): the final state, and the bar's line is left."""
        global _live
        now = time.perf_counter()
        done = (t - self.start) / (self.stop - self.start)
        if self.tty:
            print("\r\033[K" + self.line(t, done, now), file=self.stream, flush=True)
            _live = None
        elif done > self.printed:
            print(self.line(t, done, now), file=self.stream, flush=True)

    def line(self, t: float, done: float, now: float) -> str:
        elapsed = now - self.began
        left = f"ETA {clock(elapsed * (1.0 - done) / done)}" if done >= ETA_AFTER else "ETA -"
        text = (f"{100 * done:5.1f} %  t = {t:.1f} of {self.stop:.1f} s  elapsed {clock(elapsed)}  "
                f"{left if done < 1.0 else 'done'}")
        if self.tty:
            return f"[{'#' * int(BAR_WIDTH * done):<{BAR_WIDTH}}] {text}"
        return "progress " + text
