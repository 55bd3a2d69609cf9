"""Reading named variables of a running system, and recordings of them over time."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import MasterError
from ..fmi.instance import Instance


class Probe:
    """The values of ``"component.base"`` variables (an array base expands to its elements in
    model-description order), read with one get call per component and type. ``clock()`` is the
    system's time (s), for error messages."""

    def __init__(self, components: dict[str, Instance], specs: list[str], clock: Callable[[], float]):
        self.clock = clock
        self.names: list[str] = []      # "component.variable", in the order of the values
        self.sizes: list[int] = []      # elements per spec
        self._reads: list[tuple[Instance, list[str]]] = []
        for spec in specs:
            element, _, base = spec.partition(".")
            if element not in components:
                raise MasterError(f"cannot read {spec!r}: no component {element!r}")
            full = components[element].names(base)
            self.names += [f"{element}.{name}" for name in full]
            self.sizes.append(len(full))
            if self._reads and self._reads[-1][0] is components[element]:
                self._reads[-1][1].extend(full)
            else:
                self._reads.append((components[element], list(full)))

    def read(self) -> np.ndarray:
        """The current values as floats, in the order of :attr:`names`."""
        values = []
        for instance, names in self._reads:
            values += instance.get_values(names, self.clock())
        return np.array(values, dtype=float)

    def arrays(self) -> list[np.ndarray]:
        """The current values, one flat array per spec."""
        return np.split(self.read(), np.cumsum(self.sizes)[:-1])


PARTIAL = ".partial"   # suffix of a CSV being written


class Recording:
    """Samples of a :class:`Probe`, the time (s) in the first column, kept in memory and, with
    ``csv``, streamed to disk as they come: the header and each row go to ``<csv>.partial`` in one
    unbuffered write each (on disk even if the process dies next); :meth:`close` syncs it and renames
    it to ``csv`` atomically (:meth:`keep`), also when the run stopped early (then :attr:`complete` is False and
    :attr:`reason` says why). The CSV: a header of quoted names, then one row per sample (``%.17g``)."""

    def __init__(self, probe: Probe, csv: Path | None = None):
        self.probe = probe
        self.rows: list[np.ndarray] = []
        self.csv = csv
        self.complete: bool | None = None   # None while recording
        self.reason: str | None = None
        self._file = None
        if csv is not None:
            self.partial = csv.with_name(csv.name + PARTIAL)
            self._file = open(self.partial, "wb", buffering=0)
            self._file.write((",".join(f'"{name}"' for name in self.names) + "\n").encode())

    @property
    def names(self) -> list[str]:
        return ["time"] + self.probe.names

    @property
    def last_time(self) -> float | None:
        """Time (s) of the last sample, None before the first."""
        return float(self.rows[-1][0]) if self.rows else None

    def sample(self) -> None:
        row = np.concatenate(([self.probe.clock()], self.probe.read()))
        self.rows.append(row)
        if self._file is not None:
            self._file.write((",".join("%.17g" % value for value in row) + "\n").encode())

    def array(self) -> np.ndarray:
        """(samples, variables) array in the order of ``names``."""
        return np.array(self.rows) if self.rows else np.zeros((0, len(self.names)))

    def column(self, name: str) -> np.ndarray:
        return self.array()[:, self.names.index(name)]

    def close(self, reason: str | None = None) -> None:
        """End the recording, complete unless ``reason`` says why it stopped early; the CSV (every
        row so far) is synced and renamed to its name (:meth:`keep`). A second call changes nothing."""
        if self.complete is not None:
            return
        self.complete, self.reason = reason is None, reason
        if self._file is not None:
            os.fsync(self._file.fileno())
            self._file.close()
            self.keep()

    def abandon(self, reason: str) -> None:
        """End the recording at once, from a signal handler while a step or a write may be under way:
        the CSV as written so far (whole rows) renamed to its name (:meth:`keep`), incomplete,
        without syncing."""
        if self.complete is not None:
            return
        self.complete, self.reason = False, reason
        self.keep()

    def keep(self) -> None:
        """Rename ``<csv>.partial`` to the CSV's name if it is still there: at every end of a run
        (normal, failed, interrupted by signals however close together), so that the rows written
        end up under the name the messages give. Idempotent: call it again (e.g. in a ``finally``)
        safely."""
        if self._file is None:
            return
        try:
            os.replace(self.partial, self.csv)
        except FileNotFoundError:   # renamed already
            pass
