"""SIGINT (Ctrl-C) and SIGTERM on the command line, and the exit statuses they give.

Outside a run (:func:`unwinding`) SIGTERM raises :class:`Terminated` and SIGINT KeyboardInterrupt,
so that clean-up runs. While a command runs FMUs (:class:`Stop`) the first signal asks the master
to stop between two steps; a second one while a step is under way ends the process at once, after
``abort`` kept the rows; a second one at any other time (loading, closing the FMUs, writing the
summary, removing the folders) raises nothing and ends nothing: the stop under way finishes.
"""
from __future__ import annotations

import os
import signal
import sys
from typing import Callable

from cosim.observer.progress import echo

EXIT_INTERRUPTED, EXIT_TERMINATED = 130, 143   # 128 + the signal's number


class Terminated(Exception):
    """SIGTERM outside a run (exit status 143); its text is what the command line prints."""

    exit_status = EXIT_TERMINATED

    def __init__(self, said: str = "\nterminated"):
        super().__init__(said)


def _terminate(signum, frame):
    raise Terminated()


def unwinding() -> None:
    """Outside a run: SIGTERM raises :class:`Terminated`, SIGINT KeyboardInterrupt (also in a
    process started with SIGINT ignored, e.g. a background job)."""
    signal.signal(signal.SIGTERM, _terminate)
    signal.signal(signal.SIGINT, signal.default_int_handler)


class Stop:
    """SIGINT and SIGTERM while a command runs FMUs: the first asks the master to stop between two
    steps (:meth:`reason` is the master's ``stop``), never inside an FMU call. A second one while
    :attr:`abort` is set (by :func:`emff_system.runs.run_case`, while the master runs) ends the
    process at once, inside the step under way, after ``abort(reason)`` (it keeps the rows written
    so far and returns what to print); at any other time it changes nothing (the process is
    stopping already: the summary is written, the folders removed, then it exits). Leaving
    after a signal runs ``clean_up`` (e.g. remove the masters' extraction folders: the process is
    about to end) before the handlers are restored, so that no signal lands in it."""

    SIGNALS = {signal.SIGINT: ("interrupted (SIGINT)", "Ctrl-C", EXIT_INTERRUPTED),
               signal.SIGTERM: ("terminated (SIGTERM)", "SIGTERM", EXIT_TERMINATED)}

    def __init__(self, clean_up: Callable[[], None]):
        self.clean_up = clean_up
        self.signum: int | None = None
        self.abort: Callable[[str], str] | None = None
        self._aborting = False
        self._saved = {}

    def __enter__(self):
        self._saved = {signum: signal.signal(signum, self._handle) for signum in self.SIGNALS}
        return self

    def __exit__(self, *exc):
        if self.signum is not None:
            self.clean_up()
        for signum, handler in self._saved.items():
            signal.signal(signum, handler)

    def _handle(self, signum, frame):
        if self.signum is None:
            self.signum = signum
            echo(f"{self.SIGNALS[signum][0]}: stopping after the current step ({self.SIGNALS[signum][1]} again "
                 f"to abort at once)")
            return
        if self.abort is None or self._aborting:   # not inside a step: the stop under way finishes
            return
        self._aborting = True
        said = f"{self.reason()}, then aborted inside a step"
        try:
            said = self.abort(said)
        finally:
            print(f"\n{said}", file=sys.stderr, flush=True)
            os._exit(self.status)

    def reason(self) -> str | None:
        """Why the run must stop (a signal came), or None."""
        return None if self.signum is None else self.SIGNALS[self.signum][0]

    @property
    def status(self) -> int:
        """The exit status of the signal that came, 0 without one."""
        return self.SIGNALS[self.signum][2] if self.signum is not None else 0
