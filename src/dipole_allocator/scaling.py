"""Scale factors of one allocation: they make the Newton-KKT quantities O(1)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from orbit_plant.electromagnetics import PairGeometry
from orbit_plant.electromagnetics import MU0_OVER_4PI


@dataclass(frozen=True)
class Scaling:
    """Scaled unknowns ``x̂ = x / dipole``, constraints ``ĉ = c · rows``, torques ``τ̂ = τ / torque``."""

    length: float       # d̄, mean separation of the satellites, m
    force: float        # F_s = (command scale)/d̄, N
    dipole: float       # μ_s, the dipole whose pair force at d̄ is F_s: F_s = 3 (μ0/4π) μ_s²/d̄⁴, A·m²
    rows: np.ndarray    # per constraint row: 1/F_s (forces), 1/(F_s d̄) (torques)

    @property
    def torque(self) -> float:
        """T_s = F_s d̄ (N·m)."""
        return self.force * self.length

    @classmethod
    def of(cls, g: PairGeometry, objective, f_cmd: np.ndarray, tau_cmd: np.ndarray) -> Scaling:
        """The scales of ``objective``'s constraints (:class:`~dipole_allocator.objectives.Objective`)
        for the command ``f_cmd``, ``tau_cmd`` (n, 3) at geometry ``g``."""
        length = g.mean_separation
        force = max(objective.command_scale(g, f_cmd, tau_cmd) / length, 1e-300)
        dipole = np.sqrt(force * length ** 4 / (3.0 * MU0_OVER_4PI))
        return cls(length, force, dipole, objective.row_scale(force, length, 3 * f_cmd.shape[0] - 3))
