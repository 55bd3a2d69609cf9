"""Newton's method on the KKT conditions of an allocation: the Python front end of the compiled
:func:`~dipole_allocator.kkt.newton` (the iteration, both objectives' terms, the second-order check
and objective 1's escape from a saddle live there)."""
from __future__ import annotations

import numpy as np

from .kkt import LINALG, MINIMUM, NEWTON_ITERATIONS, SADDLE, newton
from .problem import Attempt, Problem


def newton_kkt(problem: Problem, x0: np.ndarray, nu0: np.ndarray | None = None, *,
               max_iterations: int = NEWTON_ITERATIONS, escape: bool = True, tracking: bool = False) -> Attempt:
    """Newton-KKT from ``x0`` (6n, A·m²) and multipliers ``nu0`` of the physical constraints (or None:
    least squares at x0).

    Converged (ĉ to 1 % of the tolerance, the Lagrangian gradient to 1e-9), the point is accepted if
    the Lagrangian Hessian is positive semi-definite on null(J); at a saddle objective 1 may
    ``escape`` once. ``tracking``: continuing a nearby minimum (objective 1's inertia margin).
    Raises ``numpy.linalg.LinAlgError`` if LAPACK fails on the iterates (non-finite values).
    """
    n, scaling, objective = problem.n, problem.scaling, problem.objective
    s, c, nu = np.empty((n, 3)), np.empty((n, 3)), np.empty(scaling.rows.size)
    known = nu0 is not None
    x0 = np.ascontiguousarray(x0, dtype=float)
    nu0 = np.ascontiguousarray(nu0, dtype=float) if known else np.zeros(scaling.rows.size)
    status, iterations, residual = newton(
        objective.code, objective.regularisation, problem.g.r_N, problem.f_cmd, problem.tau_cmd, scaling.length,
        scaling.force, scaling.dipole, scaling.rows, problem.settings.tolerance, problem.settings.mu_max, x0, nu0,
        known, max_iterations, escape, tracking, s, c, nu)
    if status == LINALG:
        raise np.linalg.LinAlgError("LAPACK failed on a Newton-KKT iterate")
    if status in (MINIMUM, SADDLE):
        return Attempt(s, c, int(iterations), status == MINIMUM, nu, float(residual))
    return Attempt(s, c, int(iterations), False)
