"""One allocation problem (geometry, command, objective, settings, scales) and a solver's attempt."""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from orbit_plant.electromagnetics import PairGeometry

from .formulas import constraint_count, constraints
from .scaling import Scaling
from .settings import AllocatorSettings

if TYPE_CHECKING:
    from .objectives import MinNorm


@dataclass(frozen=True)
class Attempt:
    """A solver's end point: dipoles (n, 3) A·m², frame I; ``ok`` if it is usable — an accepted local
    minimum, or (``minimum`` False) a point meeting the constraints where the objective's descent did
    not converge — then with the multipliers of the physical constraints (KKT, or least squares) and
    the relative residual (:func:`~dipole_allocator.formulas.relative_residual`)."""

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

    def dipoles(self, x_hat: np.ndarray):
        """Physical sine and cosine sets of the scaled unknowns.

        Parameters
        ----------
        x_hat : ndarray (6n,)
            x̂ = x / μ_s, dimensionless.

        Returns
        -------
        mu_sin, mu_cos : ndarray (n, 3)
            A·m², frame I.
        """
        n, mu_s = self.n, self.scaling.dipole
        return (x_hat[:3 * n] * mu_s).reshape(n, 3), (x_hat[3 * n:] * mu_s).reshape(n, 3)

    def constraints(self, s: np.ndarray, c: np.ndarray):
        """The objective's equality constraints (:func:`~dipole_allocator.formulas.constraints`).

        Parameters
        ----------
        s, c : array_like (n, 3)
            Sine and cosine sets, A·m², frame I.

        Returns
        -------
        res, J, f, t, Jt_all : ndarray (rows,), (rows, 6n), (n, 3), (n, 3), (3n, 6n)
            Residuals (N, N·m) and their Jacobian, the averaged force (N) and torque (N·m) on all n
            satellites (frame I), the torque Jacobian of all n.
        """
        n, code = self.n, self.objective.code
        rows = constraint_count(code, n)
        res, J = np.empty(rows), np.empty((rows, 6 * n))
        f, t = np.empty((n, 3)), np.empty((n, 3))
        Jf_all, Jt_all = np.empty((3 * n, 6 * n)), np.empty((3 * n, 6 * n))
        constraints(code, self.g.r_N, np.ascontiguousarray(s, dtype=float), np.ascontiguousarray(c, dtype=float),
                    self.f_cmd, self.tau_cmd, res, J, f, t, Jf_all, Jt_all)
        return res, J, f, t, Jt_all
