"""Newton's method on the KKT conditions of an allocation: the Python front end of the compiled
:func:`~dipole_allocator.kkt.newton` (the iteration, both objectives' terms, the second-order check
and objective 1's escape from a saddle live there)."""
from __future__ import annotations

import numpy as np

from .kkt import LINALG, MINIMUM, NEWTON_ITERATIONS, SADDLE, KktEnd, KktProblem, newton
from .problem import Attempt, Problem


def newton_kkt(problem: Problem, x0: np.ndarray, nu0: np.ndarray | None = None, *,
               max_iterations: int = NEWTON_ITERATIONS, escape: bool = True, tracking: bool = False) -> Attempt:
    """Newton-KKT from a start point.

    Converged (ĉ to 1 % of the tolerance, the Lagrangian gradient to 1e-9), the point is accepted if
    the Lagrangian Hessian is positive semi-definite on null(J); at a saddle objective 1 may
    ``escape`` once. Raises ``numpy.linalg.LinAlgError`` if LAPACK fails on the iterates
    (non-finite values).

    Parameters
    ----------
    problem : Problem
        The allocation (positions, commands, objective, settings, scales; frame I).
    x0 : ndarray (6M,)
        Start ``[μs; μc]`` (the rows of :mod:`~dipole_allocator.unknowns`), A·m², frame I.
    nu0 : ndarray (constraints,), optional
        Start multipliers of the physical constraints; None: least squares at x0.
    max_iterations : int
        Iteration limit.
    escape, tracking : bool
        Escape a saddle of objective 1; continuing a nearby minimum (objective 1's inertia margin).

    Returns
    -------
    Attempt
        The end point's rows (M, 3), A·m², frame I; ``ok`` at a minimum.
    """
    n, scaling, objective, unknowns = problem.n, problem.scaling, problem.objective, problem.unknowns
    end = KktEnd(np.empty((unknowns.column.shape[0], n, 3)), np.empty(scaling.rows.size))
    known = nu0 is not None
    x0 = np.ascontiguousarray(x0, dtype=float)
    nu0 = np.ascontiguousarray(nu0, dtype=float) if known else np.zeros(scaling.rows.size)
    p = KktProblem(objective.code, objective.regularisation, problem.g.r_N, problem.f_cmd, problem.tau_cmd,
                   scaling.length, scaling.force, scaling.dipole, scaling.rows, problem.settings.tolerance,
                   problem.settings.mu_max, unknowns.column)
    status, iterations, residual = newton(p, x0, nu0, known, max_iterations, escape, tracking, end)
    if status == LINALG:
        raise np.linalg.LinAlgError("LAPACK failed on a Newton-KKT iterate")
    s, c = unknowns.rows_of(end.sets_I)
    if status in (MINIMUM, SADDLE):
        return Attempt(s, c, int(iterations), status == MINIMUM, end.nu, float(residual))
    return Attempt(s, c, int(iterations), False)
