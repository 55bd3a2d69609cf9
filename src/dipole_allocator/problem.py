"""One allocation problem (geometry, command, objective, settings, scales) and a solver's attempt."""
from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from orbit_plant.electromagnetics import PairGeometry

from .formulas import constraint_count, constraints
from .scaling import Scaling
from .settings import AllocatorSettings
from .unknowns import Unknowns

if TYPE_CHECKING:
    from .objectives import MinNorm


@dataclass(frozen=True)
class Attempt:
    """A solver's end point: dipoles (M, 3) A·m², frame I, one row per satellite and frequency it uses
    (:mod:`~dipole_allocator.unknowns`; one frequency: (n, 3)); ``ok`` if it is usable — an accepted
    local minimum, or (``minimum`` False) a point meeting the constraints where the objective's descent
    did not converge — then with the multipliers of the physical constraints (KKT, or least squares)
    and the relative residual (:func:`~dipole_allocator.formulas.relative_residual`)."""

    mu_sin: np.ndarray
    mu_cos: np.ndarray
    iterations: int
    ok: bool
    multipliers: np.ndarray | None = None
    residual: float | None = None
    minimum: bool = True

    @property
    def x(self) -> np.ndarray:
        """The end point as ``[μs; μc]`` (6n, A·m², frame I)."""
        return np.concatenate((self.mu_sin.ravel(), self.mu_cos.ravel()))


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

    @cached_property
    def unknowns(self) -> Unknowns:
        """The unknowns of the settings' frequency assignment."""
        return Unknowns.of(self.n, self.settings.multiplexing)

    def dipoles(self, x_hat: np.ndarray):
        """Physical sine and cosine rows of the scaled unknowns.

        Parameters
        ----------
        x_hat : ndarray (6M,)
            x̂ = x / μ_s, dimensionless.

        Returns
        -------
        mu_sin, mu_cos : ndarray (M, 3)
            A·m², frame I (one frequency: M = n).
        """
        m, mu_s = self.unknowns.count, self.scaling.dipole
        return (x_hat[:3 * m] * mu_s).reshape(m, 3), (x_hat[3 * m:] * mu_s).reshape(m, 3)

    def constraints(self, s: np.ndarray, c: np.ndarray):
        """The objective's equality constraints (:func:`~dipole_allocator.formulas.constraints`).

        Parameters
        ----------
        s, c : array_like (M, 3)
            Sine and cosine rows, A·m², frame I.

        Returns
        -------
        res, J, f, t, Jt_all : ndarray (rows,), (rows, 6M), (n, 3), (n, 3), (3n, 6M)
            Residuals (N, N·m) and their Jacobian, the averaged force (N) and torque (N·m) on all n
            satellites (frame I), the torque Jacobian of all n.
        """
        n, code, unknowns = self.n, self.objective.code, self.unknowns
        rows, nx = constraint_count(code, n), 6 * unknowns.count
        res, J = np.empty(rows), np.empty((rows, nx))
        f, t = np.empty((n, 3)), np.empty((n, 3))
        Jf_all, Jt_all = np.empty((3 * n, nx)), np.empty((3 * n, nx))
        sets = unknowns.sets(np.asarray(s, dtype=float), np.asarray(c, dtype=float))
        constraints(code, self.g.r_N, sets, unknowns.column, self.f_cmd, self.tau_cmd, res, J, f, t, Jf_all, Jt_all)
        return res, J, f, t, Jt_all
