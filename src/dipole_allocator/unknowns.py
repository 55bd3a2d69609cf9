"""The allocation's unknowns with K AC frequencies (:mod:`orbit_plant.multiplexing`): the amplitudes
of the member satellites only.

A *membership row* is one (frequency q, satellite j) of the assignment, in the order of its
membership matrix (frequency after frequency, satellites ascending); there are M of them (M = n for
one frequency, rows = satellites). An allocation's ``mu_sin`` and ``mu_cos`` are (M, 3) arrays of
these rows (A·m², frame I), and the unknowns are ``x = [μs rows; μc rows]`` (6M): for one frequency
exactly the paper's ``[μs_1 … μs_n, μc_1 … μc_n]``, so the strategy above sees only a longer x.

The compiled layer (:mod:`~dipole_allocator.derivatives`, :mod:`~dipole_allocator.formulas`,
:mod:`~dipole_allocator.kkt`) works on S = 2K dipole sets (n, 3), the sines of frequencies 1..K, then
their cosines, and the map ``column`` (S, n): the first column of member (s, j) in x, −1 off the
assignment.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from orbit_plant.electromagnetics import PairGeometry
from orbit_plant.multiplexing import Multiplexing

from .derivatives import peak_dipole, set_force_torque


@dataclass(frozen=True, eq=False)
class Unknowns:
    """The unknowns of an assignment (module docstring)."""

    multiplexing: Multiplexing

    @classmethod
    def of(cls, n: int, multiplexing: Multiplexing | None) -> Unknowns:
        """For n satellites; ``multiplexing`` None is one frequency."""
        plan = Multiplexing.one(n) if multiplexing is None else multiplexing
        plan.validate(n)
        return cls(plan)

    @cached_property
    def rows(self) -> tuple[np.ndarray, np.ndarray]:
        """(frequency, satellite) of each membership row, 0-based, (M,) int each."""
        q, j = np.nonzero(self.multiplexing.members)
        return q, j

    @property
    def count(self) -> int:
        """M, the membership rows."""
        return int(self.rows[0].size)

    @cached_property
    def column(self) -> np.ndarray:
        """(2K, n) int64: the first column of each set's member in x, −1 elsewhere."""
        plan = self.multiplexing
        K, M = plan.frequencies, self.count
        column = np.full((2 * K, plan.n), -1, dtype=np.int64)
        q, j = self.rows
        column[q, j] = 3 * np.arange(M)
        column[K + q, j] = 3 * M + 3 * np.arange(M)
        return column

    def sets(self, mu_sin: np.ndarray, mu_cos: np.ndarray) -> np.ndarray:
        """The dipole sets (2K, n, 3) of the rows ``mu_sin``, ``mu_cos`` (M, 3), A·m², frame I."""
        plan = self.multiplexing
        K = plan.frequencies
        sets = np.zeros((2 * K, plan.n, 3))
        q, j = self.rows
        sets[q, j] = mu_sin
        sets[K + q, j] = mu_cos
        return sets

    def rows_of(self, sets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(mu_sin, mu_cos)`` (M, 3) of the sets (2K, n, 3); inverse of :meth:`sets` on the members."""
        K = self.multiplexing.frequencies
        q, j = self.rows
        return sets[q, j], sets[K + q, j]

    def per_frequency(self, rows: np.ndarray) -> np.ndarray:
        """(K, n, 3): the amplitudes of rows (M, 3) by frequency and satellite, zero off the assignment."""
        plan = self.multiplexing
        out = np.zeros((plan.frequencies, plan.n, 3))
        out[self.rows] = rows
        return out

    def averaged(self, g: PairGeometry, mu_sin: np.ndarray, mu_cos: np.ndarray):
        """Averaged force and torque of the rows on every satellite, ``½ Σ_s`` of the sets' (N, N·m,
        frame I; one frequency: ``½ (f(μs) + f(μc))``)."""
        f, t = set_force_torque(g, self.sets(mu_sin, mu_cos))
        return 0.5 * f.sum(axis=0), 0.5 * t.sum(axis=0)

    def peak(self, mu_sin: np.ndarray, mu_cos: np.ndarray) -> float:
        """Largest peak of a coil axis, summed over the frequencies (A·m²)."""
        return float(peak_dipole(self.sets(mu_sin, mu_cos)))
