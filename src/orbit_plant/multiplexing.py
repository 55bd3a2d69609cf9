"""Frequency multiplexing: K AC frequencies and which satellites drive their coils at each.

Frequency q = 1 … K is ``ω_q = q ω_f`` (``ω_f`` = ``ac_frequency``): distinct, non-zero harmonics of
one common period 2π/ω_f, so that over that period every product of two different frequencies, and
of a frequency with the DC part, averages to zero. Satellite j's dipole (frame I) is

    μ_j(t) = μdc_j + Σ_q (μs_qj sin ω_q t + μc_qj cos ω_q t)

and, averaged over the common period, two satellites interact only through the frequencies they
share (:mod:`orbit_plant.electromagnetics`). The assignment (:class:`Multiplexing`) is the K × n
membership matrix: satellite j uses frequency q if ``members[q, j]`` (its amplitudes at the other
frequencies are zero). Three assignments have names (:meth:`Multiplexing.parse`):

* ``one``: K = 1, every satellite on ω_f (the paper's, the default);
* ``groups:G``: the satellites split into G groups of consecutive indices (sizes differing by at
  most one); one frequency for every unordered pair of groups {g, g'}, g ≤ g', its members the
  satellites of both (a group of one satellite has no frequency {g, g} of its own). Two satellites
  of different groups share exactly one frequency, two of one group all G of theirs, so every pair
  can still exchange forces; each satellite uses G frequencies (G − 1 alone in its group) and
  K = G(G + 1)/2 (fewer with single-satellite groups);
* ``pairs``: ``groups:n``, one frequency per pair of satellites, K = n(n − 1)/2 (as the EMFF3AC
  simulator): each pair's force and torques come from its own two dipoles alone.

Frequency q's amplitudes of satellite j are the unknowns ``(sin, cos)`` of the allocator's sets
2q − 2 and 2q − 1 (0-based: set 2(q−1) is the sine, 2(q−1) + 1 the cosine amplitude).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from modelbase.errors import ModelInputError

ONE, PAIRS, GROUPS = "one", "pairs", "groups"
SINE, COSINE = "mu_sin", "mu_cos"   # the amplitudes' names: frequency 1, then mu_sin_2 … mu_sin_K


def amplitude_name(kind: str, q: int) -> str:
    """The name of frequency q's (1-based) sine or cosine amplitudes (``kind`` SINE or COSINE), an
    (n, 3) array in frame I: ``mu_sin`` for q = 1 (the single-frequency name), ``mu_sin_<q>`` beyond."""
    return kind if q == 1 else f"{kind}_{q}"


@dataclass(frozen=True, eq=False)
class Multiplexing:
    """The AC frequencies ``ω_q = q ω_f`` (q = 1 … K) and the satellites on each.

    ``members`` (K, n) bool: satellite j (0-based column) drives frequency q (0-based row).
    """

    members: np.ndarray

    @classmethod
    def one(cls, n: int) -> Multiplexing:
        """Every satellite on the single frequency ω_f (K = 1)."""
        return cls(np.ones((1, n), dtype=bool))

    @classmethod
    def groups(cls, n: int, count: int) -> Multiplexing:
        """``count`` groups of consecutive satellites, one frequency per unordered pair of groups
        (module docstring); ``groups(n, 1)`` is :meth:`one`, ``groups(n, n)`` :meth:`pairs`."""
        if not 1 <= count <= n:
            raise ModelInputError(f"the number of frequency groups {count} must lie in 1..{n} (the satellites)")
        group = (np.arange(n) * count) // n
        rows = []
        for g in range(count):
            for h in range(g, count):
                row = (group == g) | (group == h)
                if row.sum() >= 2:
                    rows.append(row)
        return cls(np.array(rows, dtype=bool))

    @classmethod
    def pairs(cls, n: int) -> Multiplexing:
        """One frequency per pair of satellites (j, k), j < k, in lexicographic order."""
        return cls.groups(n, n)

    @classmethod
    def parse(cls, spec: str, n: int) -> Multiplexing:
        """The assignment named ``one``, ``pairs`` or ``groups:G`` for n satellites.

        Raises :class:`~modelbase.errors.ModelInputError` for any other text.
        """
        if spec == ONE:
            return cls.one(n)
        if spec == PAIRS:
            return cls.pairs(n)
        name, _, count = spec.partition(":")
        if name == GROUPS and count.isdigit():
            return cls.groups(n, int(count))
        raise ModelInputError(f"frequency assignment {spec!r}: expected 'one', 'pairs' or 'groups:G' "
                              f"(G in 1..{n})")

    @property
    def frequencies(self) -> int:
        """K."""
        return int(self.members.shape[0])

    @property
    def n(self) -> int:
        return int(self.members.shape[1])

    @property
    def harmonics(self) -> np.ndarray:
        """``q`` of ``ω_q = q ω_f``, (K,) float."""
        return np.arange(1.0, self.frequencies + 1.0)

    @property
    def set_members(self) -> np.ndarray:
        """(2K, n) bool: the members of each amplitude set (sine and cosine of frequency 1, then 2, …)."""
        return np.ascontiguousarray(np.repeat(self.members, 2, axis=0))

    def validate(self, n: int) -> None:
        """Raise :class:`~modelbase.errors.ModelInputError` unless this is an assignment for n satellites
        in which every satellite uses at least one frequency."""
        members = self.members
        if members.dtype != bool or members.ndim != 2 or members.shape[0] < 1 or members.shape[1] != n:
            raise ModelInputError(f"frequency membership has shape {members.shape} ({members.dtype}), expected "
                                  f"(K, {n}) bool with K >= 1")
        idle = np.flatnonzero(~members.any(axis=0))
        if idle.size:
            raise ModelInputError(f"satellite {idle[0] + 1} uses no AC frequency in the frequency assignment")
