"""The minimum-norm Newton-KKT step by blocks, for K > 1 AC frequencies (compiled).

With objective 0 the Lagrangian Hessian is block diagonal: one block per dipole set, each the
single-set constraint Hessian (it depends only on the multipliers) restricted to the set's members
plus the identity, and a frequency's sine and cosine blocks are equal (:mod:`~dipole_allocator.kkt`).
With ``A = H + δE`` the KKT system ``[A, Ĵᵀ; Ĵ, 0] [dx; dν] = −[g; ĉ]`` is solved through the Schur
complement ``S = Ĵ A⁻¹ Ĵᵀ`` (constraints × constraints): ``S dν = ĉ − Ĵ A⁻¹ g``, ``dx = −A⁻¹(g + Ĵᵀ dν)``,
one factorisation per frequency (3m × 3m, m its members: 6 × 6 per pair) instead of one of the
whole (6M + constraints)² matrix. The same blocks and S decide the second-order check by inertia
(:func:`block_local_minimum`) instead of the reduced Hessian on null(Ĵ).
"""
from __future__ import annotations

import numpy as np

from modelbase.compiled import jit

EPSILON = np.finfo(np.float64).eps


@jit
def frequency_blocks(column):
    """First columns of each frequency's sine and cosine block and its size.

    Parameters
    ----------
    column : ndarray (2K, n) int
        First column of member (set s, satellite j) in x, −1 off the assignment (sets: the K
        frequencies' sines, then their cosines; a set's members are consecutive columns).

    Returns
    -------
    sine, cosine, size : ndarray (K,) int each
        Columns ``sine[q] … sine[q] + size[q] − 1`` (and cosine's) hold frequency q's unknowns.
    """
    K = column.shape[0] // 2
    sine, cosine, size = np.zeros(K, np.int64), np.zeros(K, np.int64), np.zeros(K, np.int64)
    for q in range(K):
        for j in range(column.shape[1]):   # members in ascending order: the first holds the block's start
            if column[q, j] >= 0:
                if size[q] == 0:
                    sine[q], cosine[q] = column[q, j], column[K + q, j]
                size[q] += 3
    return sine, cosine, size


@jit
def block_kkt_step(H, J_hat, grad, res_hat, column, damping):
    """(finite, step): ``[dx̂; dν̂]`` of the KKT system of a block-diagonal H (module docstring);
    finite False if a block or S is singular or the step is not finite.

    Parameters
    ----------
    H : ndarray (nx, nx)
        The Lagrangian Hessian, block diagonal by set, equal sine and cosine blocks (scaled).
    J_hat : ndarray (nc, nx)
        The scaled constraint Jacobian.
    grad, res_hat : ndarray (nx,), (nc,)
        The Lagrangian gradient and the scaled residuals.
    column : ndarray (2K, n) int
        As in :func:`frequency_blocks`.
    damping : float
        δ.
    """
    nx, nc = H.shape[0], J_hat.shape[0]
    step = np.empty(nx + nc)
    ainv_g, ainv_jt = np.empty(nx), np.empty((nx, nc))
    sine, cosine, size = frequency_blocks(column)
    try:
        for q in range(sine.shape[0]):
            a, b, m = sine[q], cosine[q], size[q]
            A = H[a:a + m, a:a + m].copy()
            for i in range(m):
                A[i, i] += damping
            rhs = np.empty((m, 2 + 2 * nc))
            rhs[:, 0], rhs[:, 1] = grad[a:a + m], grad[b:b + m]
            rhs[:, 2:2 + nc] = J_hat[:, a:a + m].T
            rhs[:, 2 + nc:] = J_hat[:, b:b + m].T
            X = np.linalg.solve(A, rhs)
            ainv_g[a:a + m], ainv_g[b:b + m] = X[:, 0], X[:, 1]
            ainv_jt[a:a + m], ainv_jt[b:b + m] = X[:, 2:2 + nc], X[:, 2 + nc:]
        nu = np.linalg.solve(J_hat @ ainv_jt, res_hat - J_hat @ ainv_g)
    except Exception:
        return False, step
    step[:nx] = -ainv_g - ainv_jt @ nu
    step[nx:] = nu
    return bool(np.all(np.isfinite(step))), step


@jit
def block_local_minimum(H, J_hat, column, shift):
    """Second-order condition by blocks: ``Zᵀ(H + shift·E)Z`` positive definite on null(Ĵ) (Z an
    orthonormal basis), the test :func:`~dipole_allocator.null_space.is_local_minimum` makes on the
    reduced Hessian, here by inertia: with ``A = H + shift·E`` nonsingular, it holds iff the KKT
    matrix ``[A, Ĵᵀ; Ĵ, 0]`` has exactly nc negative eigenvalues, and by Haynsworth's inertia formula
    those are A's (counted block by block) plus the positive ones of ``S = Ĵ A⁻¹ Ĵᵀ`` (nc × nc).

    Returns 1 (a minimum), 0 (not), or −1 if a block or S is singular to rounding (an eigenvalue
    within size·ε of the largest, numpy's rank tolerance: undecided, the dense test decides). (At a
    minimum each frequency's phase rotation is a null direction of its blocks, lifted to ``shift``:
    S's largest eigenvalues are then of order 1/shift, and a tolerance relative to them is that one.)

    Parameters
    ----------
    H, J_hat, column
        As in :func:`block_kkt_step`.
    shift : float
        The test's tolerance (H's unit).
    """
    nx, nc = H.shape[0], J_hat.shape[0]
    ainv_jt = np.empty((nx, nc))
    sine, cosine, size = frequency_blocks(column)
    negative = 0
    for q in range(sine.shape[0]):
        a, b, m = sine[q], cosine[q], size[q]
        A = H[a:a + m, a:a + m].copy()
        for i in range(m):
            A[i, i] += shift
        values, vectors = np.linalg.eigh(A)
        if np.abs(values).min() <= m * EPSILON * np.abs(values).max():
            return -1
        negative += 2 * int(np.sum(values < 0.0))   # the sine and the cosine block
        inverse = np.ascontiguousarray((vectors / values) @ vectors.T)
        ainv_jt[a:a + m] = inverse @ np.ascontiguousarray(J_hat[:, a:a + m].T)
        ainv_jt[b:b + m] = inverse @ np.ascontiguousarray(J_hat[:, b:b + m].T)
    values = np.linalg.eigvalsh(J_hat @ ainv_jt)
    if np.abs(values).min() <= nc * EPSILON * np.abs(values).max():
        return -1
    return 1 if negative + int(np.sum(values > 0.0)) == nc else 0
