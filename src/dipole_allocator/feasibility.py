"""The allocation's globalised path (compiled): reach the constraints, then descend along them.

The Newton-KKT iteration (:mod:`~dipole_allocator.kkt`) converges only near a minimum; from a
random start or a point SLSQP leaves it wanders (n ≥ 12: it never converges). This module gets
there in two phases, in the scaled units of :mod:`~dipole_allocator.formulas`:

* :func:`restore` — the constraints ĉ(x̂) = 0 by Levenberg–Marquardt with minimum-norm steps
  ``dx̂ = −Ĵᵀ (ĴĴᵀ + λ σ E)⁻¹ ĉ`` (σ the mean diagonal of ĴĴᵀ), accepted when |ĉ|₂ decreases;
  λ = 0 is the Gauss–Newton projection onto the constraints that :func:`descend` uses;
* :func:`descend` — the objective along the constraint manifold (Riemannian Levenberg–Marquardt):
  the step d solves ``[H + μE, Ĵᵀ; Ĵ, 0] [d; ·] = [−∇L; 0]`` with H the Lagrangian Hessian at the
  least-squares multipliers, the trial point is projected back (:func:`restore`, λ = 0) and
  accepted where the objective decreased; μ shrinks after a success and grows after a failure, so
  the steps become Newton's near a minimum. It stops at a stationary point (the Lagrangian
  gradient to 1e-9, as the Newton-KKT, or a step below STEP_FLOOR or a change of the objective below
  VALUE_FLOOR: stationary to rounding) or when no step decreases the objective (μ > MU_MAX).

:func:`globalised` chains them, steps off a saddle the descent converged to along its negative
curvature and descends again (at most ESCAPES times), and hands the end point to the Newton-KKT for
its second-order acceptance; a point that meets the constraints where the descent did not converge
to a minimum is returned as FEASIBLE (the allocator uses it, under its own status).
"""
from __future__ import annotations

import numpy as np

from modelbase.compiled import jit

from .blocks import block_kkt_step
from .derivatives import sets_from
from .kkt import ESCAPE_STEP, FAILED, LINALG, MINIMUM, NEWTON_ITERATIONS, SECOND_ORDER_TOLERANCE, _by_blocks, \
    _evaluate, _lagrangian_hessian, _min_torque_value, _work, newton
from .null_space import lowest_curvature_direction, reduced_min_eigenvalue
from .null_space_step import null_space_step, uses_normal_equations
from .settings import MIN_TORQUE

FEASIBLE = 4                  # globalised's end: constraints met, the objective not at a minimum
RESTORE_ITERATIONS = 1000     # Levenberg–Marquardt iterations of a feasibility phase from a far start
RETRY_RESTORE = 50            # the same, retrying near the last point after a failed step
PROJECTION_ITERATIONS = 12    # Gauss–Newton iterations of a projection back onto the constraints
DESCENT_ITERATIONS = 60       # Riemannian steps of one descent
RETRY_DESCENT = 10            # the same, retrying after a failed step (a failing step stays cheap)
MU_START, MU_MIN, MU_MAX = 1.0, 1e-6, 1e10   # the descent's shift: start, floor, give-up
STEP_FLOOR = 1e-12            # a descent step below this (relative to max(1, |x̂|∞)) ends it as stationary
VALUE_FLOOR = 1e-14           # so does a trial whose objective differs by less than this (relative)
ESCAPES = 3                   # saddles of the descent stepped off, at most


@jit
def _feasible(p, res_hat):
    """Whether the scaled residuals meet the constraints as the Newton-KKT's convergence test does."""
    return np.abs(res_hat).max() <= 0.01 * p.tolerance


@jit
def restore(p, x, lam, max_iterations, end, w):
    """Levenberg–Marquardt (``lam`` > 0, adapted) or Gauss–Newton (``lam`` = 0) on ĉ(x̂) = 0.

    Parameters
    ----------
    p : KktProblem
        The allocation.
    x : ndarray (6n,)
        Start x̂ (scaled), overwritten with the end point.
    lam : float
        Initial λ; 0: plain Gauss–Newton (a projection; fails when |ĉ| stops decreasing).
    max_iterations : int
        Iteration limit.
    end, w : KktEnd, KktWork
        Receive the end point's sets and the evaluation there (w.res, w.J_hat, …).

    Returns
    -------
    feasible, iterations : bool, int
    """
    nc = p.rows.shape[0]
    res_hat, _ = _evaluate(p, x, end, w)
    size = res_hat @ res_hat
    A = np.empty((nc, nc))
    for iteration in range(max_iterations):
        if _feasible(p, res_hat):
            return True, iteration
        J = w.J_hat.copy()
        A[:] = J @ J.T
        sigma = max(np.trace(A) / nc, 1e-300)
        while True:
            M = A.copy()
            for i in range(nc):
                M[i, i] += lam * sigma
            try:
                y = np.linalg.solve(M, res_hat)
            except Exception:
                y = np.full(nc, np.nan)
            x_try = x - J.T @ y
            if np.all(np.isfinite(x_try)):
                res_try, _ = _evaluate(p, x_try, end, w)
                size_try = res_try @ res_try
                if size_try < size:
                    x[:] = x_try
                    res_hat, size = res_try, size_try
                    lam = lam / 3.0
                    break
            if lam == 0.0 or lam > 1e12:
                _evaluate(p, x, end, w)
                return False, iteration
            lam *= 4.0
    return _feasible(p, res_hat), max_iterations


@jit
def _value(p, x, w):
    """The objective at x̂ as last evaluated into w: ½|x̂|², or objective 1's φ."""
    if p.objective == MIN_TORQUE:
        return _min_torque_value(w.tau_hat, x, p.regularisation)
    return 0.5 * (x @ x)


@jit
def _shifted_step(p, H, J, grad, mu):
    """d of ``[H + μE, Ĵᵀ; Ĵ, 0] [d; ·] = [−∇L; 0]`` (NaN where singular), by the Newton-KKT's own
    method: blocks with several frequencies, the null-space method for large n, else dense LU."""
    nx, nc = H.shape[0], J.shape[0]
    zero = np.zeros(nc)
    if _by_blocks(p):
        finite, step = block_kkt_step(H, J, grad, zero, p.column, mu)
    elif uses_normal_equations(nc, nx):
        finite, step = null_space_step(H, J, grad, zero, mu)
    else:
        K = np.zeros((nx + nc, nx + nc))
        K[:nx, :nx] = H
        K[:nx, nx:] = J.T
        K[nx:, :nx] = J
        for i in range(nx):
            K[i, i] += mu
        rhs = np.zeros(nx + nc)
        rhs[:nx] = -grad
        try:
            step = np.linalg.solve(K, rhs)
            finite = True
        except Exception:
            step, finite = np.zeros(nx + nc), False
    return step[:nx] if finite else np.full(nx, np.nan)


@jit
def descend(p, x, max_iterations, end, w):
    """The objective along the constraints from ``x`` (projected onto them first).

    Parameters
    ----------
    p : KktProblem
        The allocation.
    x : ndarray (6n,)
        Start x̂ (scaled), overwritten with the end point.
    max_iterations : int
        Riemannian steps.
    end, w : KktEnd, KktWork
        Receive the end point's sets and multipliers (end.nu, physical) and the evaluation there.

    Returns
    -------
    stationary, feasible, iterations : bool, bool, int
        Stationary: the Lagrangian gradient to 1e-9 at a feasible point; feasible: the end point meets
        the constraints.
    """
    nx, nc = x.shape[0], p.rows.shape[0]
    feasible, iterations = restore(p, x, 0.0, PROJECTION_ITERATIONS, end, w)
    if not feasible:
        return False, False, iterations
    mu = MU_START
    for step in range(max_iterations):
        res_hat, objective_grad = _evaluate(p, x, end, w)
        value = _value(p, x, w)
        J = w.J_hat.copy()
        try:
            nu = -np.linalg.solve(J @ J.T, J @ objective_grad)
        except Exception:
            return False, True, iterations + step
        grad = objective_grad + J.T @ nu
        if np.abs(grad).max() <= 1e-9 * max(1.0, np.abs(x).max()):
            _lagrangian_hessian(p, nu, end, w)   # (end.nu: the physical multipliers)
            return True, True, iterations + step
        _lagrangian_hessian(p, nu, end, w)
        nu_x = end.nu.copy()
        while True:
            d = _shifted_step(p, w.H, J, grad, mu)
            if np.abs(d).max() <= STEP_FLOOR * max(1.0, np.abs(x).max()):   # stationary to rounding
                _evaluate(p, x, end, w)
                end.nu[:] = nu_x
                return True, True, iterations + step
            x_try = x + d
            if np.all(np.isfinite(x_try)):
                projected, more = restore(p, x_try, 0.0, PROJECTION_ITERATIONS, end, w)
                iterations += more
                if projected:
                    value_try = _value(p, x_try, w)
                    if value_try < value:
                        x[:] = x_try
                        mu = max(0.25 * mu, MU_MIN)
                        break
                    if value_try - value <= VALUE_FLOOR * abs(value):   # no change beyond rounding
                        _evaluate(p, x, end, w)
                        end.nu[:] = nu_x
                        return True, True, iterations + step
            mu *= 4.0
            if mu > MU_MAX:   # no step decreases the objective: x (feasible) is where the descent ends
                _evaluate(p, x, end, w)
                end.nu[:] = nu_x
                return False, True, iterations + step
    _evaluate(p, x, end, w)
    return False, True, iterations + max_iterations


@jit
def globalised(p, x0, max_restore, max_descent, escape, end):
    """From ``x0``: the constraints (:func:`restore`, ``max_restore`` iterations), the descent
    (:func:`descend`, ``max_descent`` steps) and the Newton-KKT's second-order acceptance.

    Parameters
    ----------
    p : KktProblem
        The allocation.
    x0 : ndarray (6n,)
        Start ``[μs; μc]``, A·m², frame I.
    max_restore : int
        Levenberg–Marquardt iterations from x0 (0: only the descent's projection, x0 near the constraints).
    max_descent : int
        Riemannian steps.
    escape : bool
        Objective 1 may escape a saddle (:func:`~dipole_allocator.kkt.newton`).
    end : KktEnd
        Receives the end point: sets (n, 3), A·m², frame I, and multipliers.

    Returns
    -------
    status, iterations, residual : int, int, float
        MINIMUM, FEASIBLE, FAILED or LINALG (of :mod:`~dipole_allocator.kkt`); the relative residual
        at a MINIMUM (FEASIBLE: evaluate it from ``end``).
    """
    w = _work(p.r_I.shape[0], x0.shape[0], p.rows.shape[0], p.column.shape[0], True)
    x = x0 / p.mu_s
    total = 0
    if max_restore > 0:
        feasible, total = restore(p, x, 1e-3, max_restore, end, w)
        if not feasible:
            return FAILED, total, 0.0
    for escape_count in range(ESCAPES + 1):
        stationary, feasible, more = descend(p, x, max_descent, end, w)
        total += more
        if not feasible:
            return FAILED, total, 0.0
        if not stationary or escape_count == ESCAPES or _by_blocks(p):   # (blocks: a large null space)
            break
        try:   # (w.H, w.J_hat: the Lagrangian Hessian and the Jacobian at the stationary x̂)
            lowest = reduced_min_eigenvalue(w.H, w.J_hat)
            if lowest >= -SECOND_ORDER_TOLERANCE * max(1.0, np.abs(w.H).max()):
                break
            x += ESCAPE_STEP * max(1.0, np.abs(x).max()) * lowest_curvature_direction(w.H, w.J_hat)
        except Exception:
            break
    x_feasible, nu_feasible = x * p.mu_s, end.nu.copy()
    status, more, residual = newton(p, x_feasible, nu_feasible, True, NEWTON_ITERATIONS if stationary else 3,
                                    escape, True, end)
    total += more
    if status == MINIMUM or status == LINALG:
        return status, total, residual
    sets_from(x_feasible, p.column, 1.0, end.sets_I)   # Newton did not confirm a minimum: the descent's end point
    end.nu[:] = nu_feasible
    return FEASIBLE, total, 0.0
