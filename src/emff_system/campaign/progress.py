"""A campaign's progress on stderr: samples done of those to run, failed and diverged counts, the
wall time elapsed and the time left (the bar or plain lines of :class:`~cosim.observer.progress.Progress`)."""
from __future__ import annotations

from cosim.observer.progress import BAR_WIDTH, Progress, clock


class CampaignProgress(Progress):
    """``begin(0, samples)``, then :meth:`count` and ``update(done)`` per finished sample."""

    def __init__(self, stream=None, tty: bool | None = None, resumed: int = 0):
        super().__init__(stream, tty)
        self.resumed = resumed
        self.counts = {"ok": 0, "diverged": 0, "failed": 0}

    def count(self, status: str) -> None:
        self.counts[status] += 1

    def line(self, t: float, done: float, now: float) -> str:
        elapsed = now - self.began
        left = f"ETA {clock(elapsed * (1.0 - done) / done)}" if done > 0 else "ETA -"
        resumed = f" (+{self.resumed} before)" if self.resumed else ""
        text = (f"{int(round(t))}/{int(round(self.stop))} samples{resumed}  failed {self.counts['failed']}  "
                f"diverged {self.counts['diverged']}  elapsed {clock(elapsed)}  {left if done < 1.0 else 'done'}")
        if self.tty:
            return f"[{'#' * int(BAR_WIDTH * done):<{BAR_WIDTH}}] {text}"
        return "campaign " + text
