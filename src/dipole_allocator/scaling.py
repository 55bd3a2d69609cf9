"""Scale factors of one allocation: they make the Newton-KKT quantities O(1) (:func:`~dipole_allocator.formulas.scales`)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from orbit_plant.electromagnetics import PairGeometry

from .formulas import row_scales, scales


@dataclass(frozen=True)
class Scaling:
    """Scaled unknowns ``x̂ = x / dipole``, constraints ``ĉ = c · rows``, torques ``τ̂ = τ / (force · length)``."""

    length: float       # d̄, mean separation of the satellites, m
    force: float        # F_s = (command scale)/d̄, N
    dipole: float       # μ_s, the dipole whose pair force at d̄ is F_s: F_s = 3 (μ0/4π) μ_s²/d̄⁴, A·m²
    rows: np.ndarray    # per constraint row: 1/F_s (forces), 1/(F_s d̄) (torques)

    @classmethod
    def of(cls, g: PairGeometry, objective, f_cmd: np.ndarray, tau_cmd: np.ndarray) -> Scaling:
        """The scales of ``objective``'s constraints (:class:`~dipole_allocator.objectives.MinNorm` or ``MinTorque``)
        for the command ``f_cmd``, ``tau_cmd`` (n, 3, C-contiguous) at geometry ``g``."""
        length, force, dipole = scales(objective.code, g.r_N, f_cmd, tau_cmd)
        return cls(length, force, dipole, row_scales(objective.code, force, length, f_cmd.shape[0]))
