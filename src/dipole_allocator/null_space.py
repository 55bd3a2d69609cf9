"""Second-order checks on the null space of the constraint Jacobian (the reduced Hessian ZᵀHZ), compiled."""
from __future__ import annotations

import math

import numpy as np

from modelbase.compiled import jit

from .null_space_step import null_basis, uses_normal_equations


@jit
def null_space_rows(J):
    """An orthonormal basis of null(J) for a full-row-rank J (from the normal equations where
    :func:`~dipole_allocator.null_space_step.uses_normal_equations` and J has full rank:
    :func:`~dipole_allocator.null_space_step.null_basis`).

    Householder QR of Jᵀ, worked on J's rows (contiguous): reflector k maps row k's part from k on
    to ``β e_k`` with ``β = −sign(α)|x|`` (LAPACK's convention), and Z = H_1 … H_rows [0; E_m] are
    the last columns of the complete Q (those of ``numpy.linalg.qr(Jᵀ, mode="complete")`` to
    rounding), computed without forming Q.

    Parameters
    ----------
    J : ndarray (rows, columns)
        Full row rank (any units).

    Returns
    -------
    Zt : ndarray (columns − rows, columns)
        Zᵀ.
    """
    rows, columns = J.shape
    if uses_normal_equations(rows, columns):
        ok, Zt, _ = null_basis(J)
        if ok:
            return Zt
    B = J.copy()
    tau = np.zeros(rows)
    for k in range(rows):
        alpha = B[k, k]
        tail = 0.0
        for i in range(k + 1, columns):
            tail += B[k, i] * B[k, i]
        if tail == 0.0:   # (H_k = E)
            continue
        beta = -math.copysign(math.sqrt(alpha * alpha + tail), alpha)
        tau[k] = (beta - alpha) / beta
        scale = 1.0 / (alpha - beta)
        B[k, k] = 1.0   # row k now holds the reflector's vector v (v_k = 1)
        for i in range(k + 1, columns):
            B[k, i] *= scale
        for j in range(k + 1, rows):   # row j ← H_k row j (inline: a helper costs 30 %)
            d = 0.0
            for i in range(k, columns):
                d += B[k, i] * B[j, i]
            d *= tau[k]
            for i in range(k, columns):
                B[j, i] -= d * B[k, i]
    m = columns - rows
    Zt = np.zeros((m, columns))
    for j in range(m):
        Zt[j, rows + j] = 1.0
    for k in range(rows - 1, -1, -1):
        if tau[k] == 0.0:
            continue
        for j in range(m):   # row j of Zt ← H_k row j
            d = 0.0
            for i in range(k, columns):
                d += B[k, i] * Zt[j, i]
            d *= tau[k]
            for i in range(k, columns):
                Zt[j, i] -= d * B[k, i]
    return Zt


@jit
def reduced_hessian(H, J):
    """The reduced Hessian on null(J).

    Parameters
    ----------
    H : ndarray (columns, columns)
        Symmetric.
    J : ndarray (rows, columns)
        Full row rank.

    Returns
    -------
    ZtHZ, Z : ndarray (m, m), (columns, m)
        m = columns − rows; Z of :func:`null_space_rows`.
    """
    Zt = null_space_rows(J)
    Z = np.ascontiguousarray(Zt.T)
    return Zt @ H @ Z, Z


@jit
def reduced_min_eigenvalue(H, J):
    """Smallest eigenvalue (float, H's unit) of the reduced Hessian ZᵀHZ on null(J).

    Parameters
    ----------
    H, J : ndarray (columns, columns), (rows, columns)
        As in :func:`reduced_hessian`.
    """
    return np.linalg.eigvalsh(reduced_hessian(H, J)[0])[0]


@jit
def lowest_curvature_direction(H, J):
    """Unit vector (columns,) in null(J) along the reduced Hessian's lowest eigenvalue.

    Parameters
    ----------
    H, J : ndarray (columns, columns), (rows, columns)
        As in :func:`reduced_hessian`.
    """
    R, Z = reduced_hessian(H, J)
    return Z @ np.ascontiguousarray(np.linalg.eigh(R)[1][:, 0])


@jit
def is_local_minimum(H, J, tol=1e-8, atol=0.0):
    """Second-order condition (bool): the Lagrangian Hessian is positive semi-definite on null(J),
    to ``tol·max(1, |H|) + atol`` (a Cholesky factorisation of the shifted ZᵀHZ exists).

    Parameters
    ----------
    H, J : ndarray (columns, columns), (rows, columns)
        As in :func:`reduced_hessian`.
    tol, atol : float
        Relative and absolute tolerance (H's unit).
    """
    R = reduced_hessian(H, J)[0]
    shift = tol * max(1.0, np.abs(H).max()) + atol
    for i in range(R.shape[0]):
        R[i, i] += shift
    try:
        np.linalg.cholesky(R)
    except Exception:
        return False
    return True
