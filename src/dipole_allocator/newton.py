"""Newton's method on the KKT conditions of an allocation, in scaled units (:class:`Scaling`).

The problem is min φ(x̂) s.t. ĉ(x̂) = 0, with φ and the constraints ĉ chosen by the objective
(:mod:`~dipole_allocator.objectives`), whose hooks supply φ's gradient and Hessian, its torque
terms of the Lagrangian Hessian, an inertia correction, a step length and what to do at a saddle.
The Lagrangian Hessian is exact (the constraints are bilinear, :mod:`~dipole_allocator.derivatives`);
a small Levenberg term regularises the flat phase direction of the (μs, μc) family of solutions.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from .derivatives import set_hessian
from .null_space import is_local_minimum
from .problem import Attempt, Problem

NEWTON_ITERATIONS = 30   # default iteration limit of one solve
LEVENBERG_DAMPING = 1e-6


def newton_kkt(problem: Problem, x0: np.ndarray, nu0: np.ndarray | None = None, *,
               max_iterations: int = NEWTON_ITERATIONS, escape: bool = True, tracking: bool = False) -> Attempt:
    """Newton-KKT from ``x0`` (6n, A·m²) and multipliers ``nu0`` of the physical constraints (or None:
    least squares at x0).

    Converged (ĉ to 1 % of the tolerance, the Lagrangian gradient to 1e-9), the point is accepted if
    the Lagrangian Hessian is positive semi-definite on null(J); at a saddle the objective may
    ``escape`` once. ``tracking``: continuing a nearby minimum (see the objective's inertia correction).
    """
    objective, scaling, n = problem.objective, problem.scaling, problem.n
    m3 = 3 * n - 3
    mu_s, row_scale = scaling.dipole, scaling.rows
    x = x0 / mu_s
    nu = None if nu0 is None else nu0 / row_scale
    n_x, n_c = 6 * n, row_scale.size
    search = objective.line_search(problem)
    K = np.zeros((n_x + n_c, n_x + n_c))
    eye = np.eye(n_x)
    for iteration in range(1, max_iterations + 1):
        s, c = problem.dipoles(x)
        res, J, f, t, Jt_all = problem.constraints(s, c)
        res_hat, J_hat = res * row_scale, J * row_scale[:, None] * mu_s
        objective_grad, local = objective.gradient(problem, x, t, Jt_all)
        if nu is None:
            nu = -np.linalg.lstsq(J_hat.T, objective_grad, rcond=None)[0]
        grad = objective_grad + J_hat.T @ nu
        converged = (np.abs(res_hat).max() <= 0.01 * problem.settings.tolerance
                     and np.abs(grad).max() <= 1e-9 * max(1.0, np.abs(x).max()))
        alpha = np.zeros((n, 3))
        phys = nu * row_scale       # multipliers of the physical constraints
        alpha[1:] = phys[:m3].reshape(n - 1, 3)
        beta = objective.torque_weights(problem, local, phys[m3:])
        Hq = 0.5 * set_hessian(problem.g, alpha, beta) * mu_s ** 2
        H = objective.hessian(local, eye)
        H[:3 * n, :3 * n] += Hq
        H[3 * n:, 3 * n:] += Hq
        if converged:
            found = Attempt(s, c, iteration, True, phys, problem.metric(f, t))
            if is_local_minimum(H, J_hat, atol=objective.flat_curvature):
                return found
            saddle = replace(found, ok=False)
            return objective.escape_saddle(problem, saddle, x, H, J_hat) if escape else saddle
        H = objective.correct_inertia(H, J_hat, eye, tracking)
        K[:n_x, :n_x] = H + LEVENBERG_DAMPING * eye
        K[:n_x, n_x:] = J_hat.T
        K[n_x:, :n_x] = J_hat
        try:
            step = np.linalg.solve(K, -np.concatenate((grad, res_hat)))
        except np.linalg.LinAlgError:
            return Attempt(s, c, iteration, False)
        if not np.all(np.isfinite(step)):
            return Attempt(s, c, iteration, False)
        dx, dnu = step[:n_x], step[n_x:]
        limit = 2.0 * max(1.0, np.abs(x).max())
        shrink = min(1.0, limit / max(np.abs(dx).max(), 1e-300))   # guard against wild steps
        shrink = search(x, dx, nu, dnu, objective_grad, local, res_hat, shrink)
        x, nu = x + shrink * dx, nu + shrink * dnu
        if np.abs(x).max() * mu_s > 1e3 * problem.settings.mu_max:
            return Attempt(s, c, iteration, False)
    return Attempt(s, c, max_iterations, False)
