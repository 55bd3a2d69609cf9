"""One allocation problem (geometry, command, objective, settings, scales) and a solver's attempt."""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from orbit_plant.electromagnetics import PairGeometry

from .kkt import constraint_count, constraints
from .scaling import Scaling
from .settings import AllocatorSettings

if TYPE_CHECKING:
    from .objectives import MinNorm


@dataclass(frozen=True)
class Attempt:
    """A solver's end point: dipoles (n, 3) A·m², frame I; ``ok`` if it is an accepted local minimum,
    then with the KKT multipliers of the physical constraints and the relative residual
    (:func:`~dipole_allocator.kkt.relative_residual`)."""

    mu_sin: np.ndarray
    mu_cos: np.ndarray
    iterations: int
    ok: bool
    multipliers: np.ndarray | None = None
    residual: float | None = None


@dataclass(frozen=True)
class Problem:
    """The command ``f_cmd``, ``tau_cmd`` (n, 3; N, N·m; frame I) to allocate at geometry ``g``."""

    g: PairGeometry
    f_cmd: np.ndarray
    tau_cmd: np.ndarray
    objective: MinNorm
    settings: AllocatorSettings
    scaling: Scaling

    @classmethod
    def of(cls, g: PairGeometry, f_cmd: np.ndarray, tau_cmd: np.ndarray, objective: MinNorm,
           settings: AllocatorSettings) -> Problem:
        f_cmd, tau_cmd = (np.ascontiguousarray(a, dtype=float) for a in (f_cmd, tau_cmd))
        return cls(g, f_cmd, tau_cmd, objective, settings, Scaling.of(g, objective, f_cmd, tau_cmd))

    def with_objective(self, objective: MinNorm) -> Problem:
        """The same command under another objective with the same constraints (same scales)."""
        return replace(self, objective=objective)

    @property
    def n(self) -> int:
        return self.f_cmd.shape[0]

    def dipoles(self, x_hat: np.ndarray):
        """Physical sine and cosine sets (n, 3) of the scaled unknowns ``x̂`` (6n)."""
        n, mu_s = self.n, self.scaling.dipole
        return (x_hat[:3 * n] * mu_s).reshape(n, 3), (x_hat[3 * n:] * mu_s).reshape(n, 3)

    def constraints(self, s: np.ndarray, c: np.ndarray):
        """Residuals and Jacobian (rows × 6n) of the objective's equality constraints, physical units;
        the averaged force and torque on all n satellites, and the torque Jacobian of all n (3n × 6n)
        (:func:`~dipole_allocator.kkt.constraints`)."""
        n, code = self.n, self.objective.code
        rows = constraint_count(code, n)
        res, J = np.empty(rows), np.empty((rows, 6 * n))
        f, t = np.empty((n, 3)), np.empty((n, 3))
        Jf_all, Jt_all = np.empty((3 * n, 6 * n)), np.empty((3 * n, 6 * n))
        constraints(code, self.g.r_N, np.ascontiguousarray(s, dtype=float), np.ascontiguousarray(c, dtype=float),
                    self.f_cmd, self.tau_cmd, res, J, f, t, Jf_all, Jt_all)
        return res, J, f, t, Jt_all
