"""The Python front ends of the compiled solves: Newton's method on the KKT conditions
(:func:`~dipole_allocator.kkt.newton`: the iteration, both objectives' terms, the second-order check
and objective 1's escape from a saddle) and the globalised path (:func:`~dipole_allocator.feasibility.globalised`:
feasibility, descent along the constraints, Newton's acceptance)."""
from __future__ import annotations

import numpy as np

from .feasibility import DESCENT_ITERATIONS, FEASIBLE, RESTORE_ITERATIONS, globalised
from .kkt import LINALG, MINIMUM, NEWTON_ITERATIONS, SADDLE, KktEnd, KktProblem, newton
from .problem import Attempt, Problem


def _compiled(problem: Problem) -> tuple[KktProblem, KktEnd]:
    """The problem as the compiled solves take it, and an end point for them to write."""
    n, scaling, objective, unknowns = problem.n, problem.scaling, problem.objective, problem.unknowns
    end = KktEnd(np.empty((unknowns.column.shape[0], n, 3)), np.empty(scaling.rows.size))
    p = KktProblem(objective.code, objective.regularisation, problem.g.r_N, problem.f_cmd, problem.tau_cmd,
                   scaling.length, scaling.force, scaling.dipole, scaling.rows, problem.settings.tolerance,
                   problem.settings.mu_max, unknowns.column)
    return p, end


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
    p, end = _compiled(problem)
    known = nu0 is not None
    x0 = np.ascontiguousarray(x0, dtype=float)
    nu0 = np.ascontiguousarray(nu0, dtype=float) if known else np.zeros(problem.scaling.rows.size)
    status, iterations, residual = newton(p, x0, nu0, known, max_iterations, escape, tracking, end)
    if status == LINALG:
        raise np.linalg.LinAlgError("LAPACK failed on a Newton-KKT iterate")
    s, c = problem.unknowns.rows_of(end.sets_I)
    if status in (MINIMUM, SADDLE):
        return Attempt(s, c, int(iterations), status == MINIMUM, end.nu, float(residual))
    return Attempt(s, c, int(iterations), False)


def globalised_kkt(problem: Problem, x0: np.ndarray, *, max_restore: int = RESTORE_ITERATIONS,
                   max_descent: int = DESCENT_ITERATIONS, escape: bool = True) -> Attempt:
    """The globalised path from a start point (:func:`~dipole_allocator.feasibility.globalised`).

    Parameters
    ----------
    problem : Problem
        The allocation (frame I).
    x0 : ndarray (6M,)
        Start ``[sine rows; cosine rows]``, A·m², frame I.
    max_restore : int
        Levenberg–Marquardt iterations onto the constraints first (0: a Gauss–Newton projection only).
    max_descent : int
        Steps of the descent along the constraints.
    escape : bool
        Objective 1 may escape a saddle.

    Returns
    -------
    Attempt
        The end point's rows (M, 3), A·m², frame I; ``ok`` at a minimum, or meeting the constraints
        (``minimum`` False) where the descent did not reach one.
    """
    p, end = _compiled(problem)
    status, iterations, residual = globalised(p, np.ascontiguousarray(x0, dtype=float), max_restore, max_descent,
                                              escape, end)
    if status == LINALG:
        raise np.linalg.LinAlgError("LAPACK failed on a globalised iterate")
    s, c = problem.unknowns.rows_of(end.sets_I)
    if status == MINIMUM:
        return Attempt(s, c, int(iterations), True, end.nu, float(residual))
    if status == FEASIBLE:
        _, _, f, t, _ = problem.constraints(s, c)
        return Attempt(s, c, int(iterations), True, end.nu,
                       problem.objective.metric(problem.g, f, t, problem.f_cmd, problem.tau_cmd), minimum=False)
    return Attempt(s, c, int(iterations), False)
