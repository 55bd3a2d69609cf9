"""The allocation's two objectives (paper eqs. 3-2-1-2, 4-1): what each asks of the compiled Newton-KKT
(:mod:`~dipole_allocator.kkt`; their formulas are :mod:`~dipole_allocator.formulas`) and how each starts cold.

* :class:`MinNorm` (objective 0, proposed law): min ½|x̂|² s.t. the forces and torques of
  satellites 2..n;
* :class:`MinTorque` (objective 1, conventional law): min ½|τ̂|² + ½ε|x̂|² over all n satellites
  s.t. the forces of satellites 2..n.

A warm start (continuing the previous minimum) is Newton. A cold start, or a warm one that failed,
is SLSQP on the minimum norm (:mod:`~dipole_allocator.slsqp`) refined by Newton for n ≤
SLSQP_MAX_SATELLITES (the allocator ends with the globalised path where all its starts fail), and
for larger n the globalised path (:mod:`~dipole_allocator.feasibility`: Levenberg–Marquardt onto the
constraints, descent along them, Newton's acceptance).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from orbit_plant.electromagnetics import PairGeometry

from .formulas import command_scale, relative_residual
from .kkt import HOMOTOPY_ITERATIONS
from .feasibility import DESCENT_ITERATIONS, RESTORE_ITERATIONS, RETRY_DESCENT, RETRY_RESTORE
from .newton import globalised_kkt, newton_kkt
from .problem import Attempt, Problem
from .settings import MIN_NORM, MIN_TORQUE
from .slsqp import slsqp_min_norm

# objective 1 minimises Σ|τ̂|² + ε|x̂|² (scaled units): the minimum-torque solutions form a manifold,
# and ε picks the smallest dipoles on it; a cold start reaches ε along this homotopy
MIN_TORQUE_REGULARISATION = 3e-3
MIN_TORQUE_HOMOTOPY = (1.0, 0.3, 0.1, 0.03, 0.01, MIN_TORQUE_REGULARISATION)
# SLSQP then Newton is the globalisation of each start up to this n (the minima found before the
# globalised path existed, so the paper's n = 5 runs are unchanged); a start costs 0.02-2 s, and from
# n = 12 on it fails (300 iterations)
SLSQP_MAX_SATELLITES = 10


@dataclass(frozen=True)
class MinNorm:
    """Objective 0: minimum |x|² subject to the forces and torques of satellites 2..n."""

    code = MIN_NORM
    regularisation = 0.0   # (objective 1's ε; none here)

    def command_scale(self, g: PairGeometry, f_cmd, tau_cmd) -> float:
        """Size of the constrained command, :func:`~dipole_allocator.formulas.command_scale`.

        Parameters
        ----------
        g : PairGeometry
            The positions (frame I).
        f_cmd, tau_cmd : ndarray (n, 3)
            Commanded forces (N) and torques (N·m), frame I.

        Returns
        -------
        float
            N·m.
        """
        return float(command_scale(self.code, g.mean_separation, f_cmd, tau_cmd))

    def metric(self, g: PairGeometry, f, t, f_cmd, tau_cmd) -> float:
        """Relative residual over satellites 2..n (:func:`~dipole_allocator.formulas.relative_residual`).

        Parameters
        ----------
        g : PairGeometry
            The positions (frame I).
        f, t, f_cmd, tau_cmd : array_like (n, 3)
            Averaged and commanded forces (N) and torques (N·m), frame I.

        Returns
        -------
        float
            Dimensionless.
        """
        return float(relative_residual(self.code, g.mean_separation, *(np.ascontiguousarray(a, dtype=float)
                                                                       for a in (f, t, f_cmd, tau_cmd))))

    def solve_from(self, problem: Problem, x0: np.ndarray, nu0: np.ndarray | None, warm: bool,
                   retrying: bool = False) -> Attempt:
        """A solve from a start point: ``warm`` (continuing the previous minimum), Newton first; else,
        or if that fails, SLSQP on the minimum norm then :meth:`refine` if :meth:`uses_slsqp`, else
        :meth:`globalise`.

        Parameters
        ----------
        problem : Problem
            The allocation (frame I).
        x0 : ndarray (6n,)
            Start ``[μs; μc]``, A·m², frame I.
        nu0 : ndarray (constraints,) or None
            Its multipliers (warm).
        warm : bool
            Continuing the previous minimum.
        retrying : bool
            The step after a failed one: the globalised path, with short feasibility and descent phases.

        Returns
        -------
        Attempt
            Sets (n, 3), A·m², frame I.
        """
        if warm:  # fast path: Newton on the KKT conditions from the previous minimum
            attempt = newton_kkt(problem, x0, nu0, tracking=True)
            if attempt.ok:
                return attempt
            attempt = self.retry_warm(problem, x0, nu0, attempt)
            if attempt is not None:
                return attempt
        if not self.uses_slsqp(problem, retrying):
            return self.globalise(problem, x0, retrying)
        start = slsqp_min_norm(problem, x0)
        if not start.ok:
            return start
        return self.refine(problem, start)

    @staticmethod
    def uses_slsqp(problem: Problem, retrying: bool) -> bool:
        """Whether a start is globalised by SLSQP then Newton (n ≤ SLSQP_MAX_SATELLITES, not retrying)."""
        return not retrying and problem.n <= SLSQP_MAX_SATELLITES

    def globalise(self, problem: Problem, x0: np.ndarray, retrying: bool) -> Attempt:
        """The globalised path from x0 (:func:`~dipole_allocator.newton.globalised_kkt`), short when ``retrying``."""
        return globalised_kkt(problem, x0, max_restore=RETRY_RESTORE if retrying else RESTORE_ITERATIONS,
                              max_descent=RETRY_DESCENT if retrying else DESCENT_ITERATIONS)

    def retry_warm(self, problem: Problem, x0, nu0, failed: Attempt) -> Attempt | None:
        """A second try from the warm start after ``failed``, or None (go cold)."""
        return None

    def refine(self, problem: Problem, start: Attempt) -> Attempt:
        """Newton from the SLSQP minimum-norm point ``start``."""
        attempt = newton_kkt(problem, start.x)
        return replace(attempt, iterations=start.iterations + attempt.iterations)


@dataclass(frozen=True)
class MinTorque(MinNorm):
    """Objective 1: min φ = ½|τ̂|² + ½ε|x̂|², τ̂ = τ/T_s on all n satellites, subject to the forces.

    A cold start follows the homotopy MIN_TORQUE_HOMOTOPY in ε; a warm Newton that fails is retried
    globalised from the same start (the compiled :func:`~dipole_allocator.kkt.warm_solve` does the same).
    """

    code = MIN_TORQUE
    regularisation: float = MIN_TORQUE_REGULARISATION   # ε

    def retry_warm(self, problem, x0, nu0, failed) -> Attempt | None:
        """The minimum moved far or vanished: globalised Newton from the same start."""
        attempt = newton_kkt(problem, x0, nu0, max_iterations=HOMOTOPY_ITERATIONS)
        return replace(attempt, iterations=failed.iterations + attempt.iterations) if attempt.ok else None

    def refine(self, problem, start) -> Attempt:
        """Homotopy ε = 1 → MIN_TORQUE_REGULARISATION from the minimum norm subject to the forces; an
        intermediate stage's last iterate seeds the next."""
        s, c, total = start.mu_sin, start.mu_cos, start.iterations
        for regularisation in MIN_TORQUE_HOMOTOPY:
            attempt = newton_kkt(problem.with_objective(replace(self, regularisation=regularisation)),
                                 np.concatenate((s.ravel(), c.ravel())), max_iterations=HOMOTOPY_ITERATIONS)
            s, c, total = attempt.mu_sin, attempt.mu_cos, total + attempt.iterations
        return replace(attempt, iterations=total)

    def globalise(self, problem, x0, retrying) -> Attempt:
        """The homotopy MIN_TORQUE_HOMOTOPY with the globalised path at each ε (onto the force
        constraints at the first): each stage's end point starts the next."""
        total = 0
        restore = RETRY_RESTORE if retrying else RESTORE_ITERATIONS
        for regularisation in MIN_TORQUE_HOMOTOPY:
            attempt = globalised_kkt(problem.with_objective(replace(self, regularisation=regularisation)), x0,
                                     max_restore=restore, max_descent=RETRY_DESCENT if retrying else DESCENT_ITERATIONS)
            total += attempt.iterations
            if not attempt.ok:
                break
            x0, restore = attempt.x, 0
        return replace(attempt, iterations=total)


OBJECTIVES = {MIN_NORM: MinNorm, MIN_TORQUE: MinTorque}
