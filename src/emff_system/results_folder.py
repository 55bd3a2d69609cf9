"""The folder a command writes its results into: a new ``<results>/<name>_<YYYYmmdd-HHMMSS>`` with
``<results>/latest`` pointing to the newest, or the ``--output`` folder itself; its
``summary.json``, written atomically; and the lines saying what was written where."""
from __future__ import annotations

import json
import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from cosim.observer.recording import PARTIAL

from .errors import CommandError, UsageError
from .report import UNITS

SUMMARY = "summary.json"
LATEST = "latest"


def shown(path: Path) -> str:
    """``path`` relative to the working folder when inside it."""
    try:
        return str(Path(os.path.abspath(path)).relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def discard(folder: Path, made: bool) -> None:
    """Remove a folder this command made if the command wrote nothing into it."""
    if made:
        try:
            folder.rmdir()
        except OSError:
            pass


def write_atomically(path: Path, data: str | bytes) -> None:
    """Write ``data`` to ``path`` through a file beside it and one rename, so that a reader (or a
    process stopped while writing) never sees part of it; safe from several processes and threads."""
    staged = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_native_id()}")
    if isinstance(data, bytes):
        staged.write_bytes(data)
    else:
        staged.write_text(data)
    os.replace(staged, path)


def write_summary(folder: Path, content: dict) -> None:
    """``folder/summary.json``: ``content`` and the units of its figures, replaced atomically."""
    write_atomically(folder / SUMMARY, json.dumps({**content, "units": UNITS}, indent=2) + "\n")


def kept(folder: Path, summary: dict, what: str) -> str:
    """``what`` happened at the time the run of ``summary`` stopped; the rows kept, where."""
    rows, last = summary["rows"], summary["last_time"]
    rows_kept = f"{rows} row{'s' * (rows != 1)}" + (f" (to t = {last:g} s)" if last is not None else "")
    return (f"{what} at t = {summary['stopped_at']:g} s; {rows_kept} kept in {shown(folder / summary['csv'])}; "
            f"{shown(folder / SUMMARY)} marks the result incomplete")


def _point_latest(results: Path, folder: Path) -> bool:
    """Make ``results/latest`` a symbolic link to ``folder`` (replaced atomically); False where the
    file system or the user's rights allow no link (then there is no pointer)."""
    link, staged = results / LATEST, results / f".{LATEST}-{os.getpid()}"
    try:
        staged.unlink(missing_ok=True)
        staged.symlink_to(folder.name, target_is_directory=True)
        os.replace(staged, link)
        return True
    except OSError:
        staged.unlink(missing_ok=True)
        return False


@dataclass(frozen=True)
class Destination:
    """Where a command writes (its ``--results``, ``--output``, ``--force``): a new folder under
    ``results``, or ``output`` itself (``force``: over an older result)."""

    results: Path
    output: Path | None
    force: bool

    @classmethod
    def of(cls, args) -> "Destination":
        return cls(args.results, args.output, args.force)

    def make(self, name: str, files: list[str]) -> tuple[Path, bool]:
        """The folder a command writes ``files`` into, and whether it made it: ``output`` (refused if
        it holds any of them, unless ``force``: then they are removed before the run, so that none of
        an older result is left looking like this run's), else a new
        ``<results>/<name>_<YYYYmmdd-HHMMSS>`` (with ``-2``, ``-3``, … when that exists)."""
        output, results = self.output, self.results
        if output is not None:
            held = [f for f in files if (output / f).exists()]
            if held and not self.force:
                raise UsageError(f"{shown(output)} already holds results ({', '.join(held)}): choose another "
                                 f"folder, leave out --output for a new one, or pass --force to overwrite them")
            for file in files + [f + PARTIAL for f in files if f.endswith(".csv")]:
                (output / file).unlink(missing_ok=True)
            made = not output.exists()
            output.mkdir(parents=True, exist_ok=True)
            return output, made
        base = results / f"{name}_{time.strftime('%Y%m%d-%H%M%S')}"
        results.mkdir(parents=True, exist_ok=True)
        for k in range(1, 1000):
            folder = base if k == 1 else base.with_name(f"{base.name}-{k}")
            try:
                folder.mkdir()
                return folder, True
            except FileExistsError:
                continue
        raise CommandError(f"{shown(results)}: cannot make a new folder {base.name}")

    def finish(self, folder: Path, written: list[str], note: str = "") -> None:
        """Say where the results are (``note``: e.g. "incomplete"); point ``results/latest`` at a new
        folder under ``results`` (also for an incomplete result: the newest run, whatever its state)."""
        print(f"wrote {shown(folder)}{os.sep}: {', '.join(written)}" + (f" ({note})" if note else ""))
        if self.output is None and _point_latest(self.results, folder):
            print(f"      {shown(self.results / LATEST)} points to it")
