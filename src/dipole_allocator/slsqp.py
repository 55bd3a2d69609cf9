"""Globalised cold start of both objectives: SLSQP on the minimum norm subject to the constraints."""
from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from .problem import Attempt, Problem


def slsqp_min_norm(problem: Problem, x0: np.ndarray) -> Attempt:
    """SLSQP on min |x̂|² s.t. ĉ(x̂) = 0, scaled, analytic Jacobian.

    Parameters
    ----------
    problem : Problem
        The allocation (frame I).
    x0 : ndarray (6n,)
        Start ``[μs; μc]``, A·m², frame I.

    Returns
    -------
    Attempt
        The end point's sets (n, 3), A·m², frame I; ``ok`` if finite (not necessarily feasible:
        the objective's Newton refines it).
    """
    mu_s, row_scale = problem.scaling.dipole, problem.scaling.rows

    def fun(xh):
        return problem.constraints(*problem.dipoles(xh))[0] * row_scale

    def jac(xh):
        return problem.constraints(*problem.dipoles(xh))[1] * row_scale[:, None] * mu_s

    result = minimize(lambda xh: (xh @ xh, 2.0 * xh), x0 / mu_s, jac=True, method="SLSQP",
                      constraints=[{"type": "eq", "fun": fun, "jac": jac}],
                      options={"maxiter": 300, "ftol": 1e-12})
    s, c = problem.dipoles(result.x)
    return Attempt(s, c, int(result.nit), bool(np.all(np.isfinite(result.x))))
