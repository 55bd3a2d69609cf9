"""The Newton-KKT step and the null-space basis of large allocations by the normal equations (compiled).

For nx unknowns and nc constraints the dense KKT matrix has nx + nc rows (12n − 6 for objective 0)
and its LU costs ⅔(nx + nc)³; the Householder basis of null(Ĵ) costs 2nc²nx in loops. Beyond
DENSE_UNKNOWNS unknowns the allocation works instead with the Cholesky factor L of ĴĴᵀ (a BLAS
product and nc³/3) and a basis Z of null(Ĵ) with m = nx − nc columns (6 for objective 0):

    Z = orth(P V),  P = E − Ĵᵀ(ĴĴᵀ)⁻¹Ĵ,  V fixed generic vectors (:func:`_generic`),
    d = d_r + Z w,  d_r = −Ĵᵀ(ĴĴᵀ)⁻¹ĉ,  (ZᵀHZ + δE) w = −Zᵀ(∇L + (H + δE) d_r),
    dν = −(ĴĴᵀ)⁻¹Ĵ(∇L + (H + δE) d),

the same step as ``[H + δE, Ĵᵀ; Ĵ, 0] [d; dν] = −[∇L; ĉ]`` (:func:`~dipole_allocator.kkt._kkt_step`)
to rounding, about 3× cheaper at n = 20 and 50. Squaring Ĵ squares its condition number (≈ 1e4 for
the allocations here, so 1e8): each projection is applied twice, and d_r refined once. Up to
DENSE_UNKNOWNS (n ≤ 10) the dense methods stay, so the paper's five-satellite results are those of
the dense LU bit for bit.
"""
from __future__ import annotations

import math

import numpy as np

from modelbase.compiled import jit

DENSE_UNKNOWNS = 60   # nx up to this (n ≤ 10): dense LU of the KKT matrix and Householder null spaces
RANK_FLOOR = 1e-6     # a projected generic vector shorter than this (relative) means Ĵ is rank deficient


@jit
def uses_normal_equations(rows, columns):
    """Whether a Jacobian of ``rows`` × ``columns`` takes the normal-equations route: beyond
    DENSE_UNKNOWNS columns with a null space smaller than its row space (objective 0: 6 columns;
    objective 1's 3n + 3 and the multiplexed ones are cheaper by Householder and dense LU)."""
    return columns > DENSE_UNKNOWNS and columns - rows < rows


@jit
def _generic(nx, m):
    """m fixed generic vectors (nx, m) in [−½, ½) (Weyl sequences of distinct irrational steps):
    deterministic, and never all near a proper subspace."""
    V = np.empty((nx, m))
    for k in range(m):
        step = 0.6180339887498949 * (k + 1) + 0.4142135623730951 * math.sqrt(k + 1)
        step -= math.floor(step)
        for i in range(nx):
            value = step * (i + 1) + 0.5 * k / m
            V[i, k] = value - math.floor(value) - 0.5
    return V


@jit
def _solve_normal(L, b):
    """(LLᵀ)⁻¹ b by forward and back substitution (L lower triangular, nc × nc)."""
    nc = L.shape[0]
    y = np.empty(nc)
    for i in range(nc):
        s = b[i]
        for q in range(i):
            s -= L[i, q] * y[q]
        y[i] = s / L[i, i]
    for i in range(nc - 1, -1, -1):
        s = y[i]
        for q in range(i + 1, nc):
            s -= L[q, i] * y[q]
        y[i] = s / L[i, i]
    return y


@jit
def _project(J, L, v):
    """P v (nx,): v less its part in the row space of J, applied twice."""
    for _ in range(2):
        v = v - J.T @ _solve_normal(L, J @ v)
    return v


@jit
def null_basis(J):
    """An orthonormal basis of null(J) for a full-row-rank J, and the Cholesky factor of JJᵀ.

    Parameters
    ----------
    J : ndarray (rows, columns)
        Full row rank.

    Returns
    -------
    ok : bool
        False if J is rank deficient to RANK_FLOOR (then Zt and L are not valid).
    Zt : ndarray (columns − rows, columns)
        Zᵀ (orthonormal rows).
    L : ndarray (rows, rows)
        Lower Cholesky factor of JJᵀ.
    """
    rows, columns = J.shape
    m = columns - rows
    Zt = np.zeros((m, columns))
    try:
        L = np.linalg.cholesky(J @ J.T)
    except Exception:
        return False, Zt, np.zeros((rows, rows))
    V = _generic(columns, m)
    for k in range(m):
        v = V[:, k].copy()
        size = np.sqrt(v @ v)
        z = _project(J, L, v)
        for _ in range(2):   # Gram–Schmidt against the basis so far, twice
            for q in range(k):
                z -= (Zt[q] @ z) * Zt[q]
        norm = np.sqrt(z @ z)
        if not norm > RANK_FLOOR * size:
            return False, Zt, L
        Zt[k] = z / norm
    return True, Zt, L


@jit
def null_space_step(H, J, grad, res_hat, damping):
    """The Newton-KKT step by the null-space method (module docstring).

    Parameters
    ----------
    H : ndarray (nx, nx)
        Lagrangian Hessian (scaled).
    J : ndarray (nc, nx)
        Scaled constraint Jacobian Ĵ.
    grad, res_hat : ndarray (nx,), (nc,)
        ∇L and ĉ.
    damping : float
        δ.

    Returns
    -------
    finite, step : bool, ndarray (nx + nc,)
        ``[d; dν]``; finite False if Ĵ is rank deficient, ZᵀHZ + δE singular or a value not finite.
    """
    nx, nc = H.shape[0], J.shape[0]
    step = np.zeros(nx + nc)
    ok, Zt, L = null_basis(J)
    if not ok:
        return False, step
    d_r = -(J.T @ _solve_normal(L, res_hat))
    d_r -= J.T @ _solve_normal(L, res_hat + J @ d_r)   # one refinement
    Hd = H @ d_r + damping * d_r
    M = Zt @ H @ Zt.T
    for i in range(M.shape[0]):
        M[i, i] += damping
    try:
        w = np.linalg.solve(M, -(Zt @ (grad + Hd)))
    except Exception:
        return False, step
    d = d_r + Zt.T @ w
    step[:nx] = d
    target = -(grad + H @ d + damping * d)   # Ĵᵀ dν = target (consistent: Zᵀ target = 0)
    dnu = _solve_normal(L, J @ target)
    dnu += _solve_normal(L, J @ (target - J.T @ dnu))   # one refinement
    step[nx:] = dnu
    return bool(np.all(np.isfinite(step))), step
