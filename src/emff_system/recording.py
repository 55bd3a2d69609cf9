"""Reading named variables of a running system, and recordings of them over time."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from .errors import MasterError
from .instance import Instance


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


@dataclass
class Recording:
    """Samples of a :class:`Probe`, the time (s) in the first column."""

    probe: Probe
    rows: list[np.ndarray] = field(default_factory=list)

    @property
    def names(self) -> list[str]:
        return ["time"] + self.probe.names

    def sample(self) -> None:
        self.rows.append(np.concatenate(([self.probe.clock()], self.probe.read())))

    def array(self) -> np.ndarray:
        """(samples, variables) array in the order of ``names``."""
        return np.array(self.rows) if self.rows else np.zeros((0, len(self.names)))

    def column(self, name: str) -> np.ndarray:
        return self.array()[:, self.names.index(name)]

    def write_csv(self, path: Path) -> None:
        data = np.array(self.rows)
        header = ",".join(f'"{name}"' for name in self.names)
        np.savetxt(path, data, delimiter=",", header=header, comments="", fmt="%.17g")
