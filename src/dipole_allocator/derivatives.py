"""Derivatives of the dipole sets' force and torque, for the allocator's Newton-KKT steps.

The force and torque of one dipole set ``s`` (n, 3) on satellite j are bilinear in the set,
``f_j = Σ_k Γ_jk[s_k, s_j]`` and ``τ_j = s_j × Σ_k Φ_jk s_k``, with the forms Φ, Γ of
:mod:`orbit_plant.electromagnetics` (evaluated by its compiled primitives ``phi_matrix`` and
``gamma_times``): the Jacobians are linear in ``s`` and the Hessians constant. The allocation's
unknowns ``x = [μs; μc]`` (6n, A·m², frame I) enter the averaged force and torque as
``½ (f(μs) + f(μc))``, ``½ (τ(μs) + τ(μc))``. With K AC frequencies (:mod:`orbit_plant.multiplexing`)
there are S = 2K sets (the sines of frequencies 1..K, then their cosines), each acting among its
member satellites only, and x holds the members' 3-vectors set after set (``column``); K = 1 is
``[μs; μc]``.
"""
from __future__ import annotations

import math

import numpy as np

from modelbase.compiled import jit
from orbit_plant.electromagnetics import PairGeometry, gamma_times, pair_geometry, phi_matrix


@jit
def set_jacobians_loop(r, sets, Jf, Jt):
    """Jacobians of each dipole set's force and torque on every satellite:
    ``∂f_j/∂s_k = Γ_jk[·, ·, s_j]`` (k ≠ j), ``∂f_j/∂s_j = Σ_k Γ_jk[·, s_k, ·]``,
    ``∂τ_j/∂s_k = s~_j Φ_jk`` (k ≠ j), ``∂τ_j/∂s_j = −B~_j`` with ``B_j = Σ_k Φ_jk s_k``.

    Parameters
    ----------
    r : ndarray (n, 3)
        Positions, m, frame I.
    sets : ndarray (S, n, 3)
        Dipole sets, A·m², frame I.
    Jf, Jt : ndarray (S, n, 3, n, 3)
        Receive ``[s, j, i, k, p] = ∂(·)_j,i / ∂s_k,p``, N/(A·m²) and N·m/(A·m²).
    """
    n = r.shape[0]
    Jf[:] = 0.0
    Jt[:] = 0.0
    G = np.empty((3, 3))
    P = np.empty((3, 3))
    B = np.empty(3)
    for s in range(sets.shape[0]):
        for j in range(n):
            b = sets[s, j]
            B[:] = 0.0
            for k in range(n):
                if k == j:
                    continue
                a = sets[s, k]
                R0, R1, R2, i2, i3, i5 = pair_geometry(r, j, k)
                gamma_times(R0, R1, R2, i2, i5, b, G)
                Jf[s, j, :, k, :] = G
                gamma_times(R0, R1, R2, i2, i5, a, G)
                Jf[s, j, :, j, :] += G
                phi_matrix(R0, R1, R2, i3, i5, P)
                for p in range(3):   # s~_j Φ_jk: column p is s_j × Φ_jk[:, p]
                    Jt[s, j, 0, k, p] = b[1] * P[2, p] - b[2] * P[1, p]
                    Jt[s, j, 1, k, p] = b[2] * P[0, p] - b[0] * P[2, p]
                    Jt[s, j, 2, k, p] = b[0] * P[1, p] - b[1] * P[0, p]
                    B[p] += P[p, 0] * a[0] + P[p, 1] * a[1] + P[p, 2] * a[2]
            Jt[s, j, 0, j, 1], Jt[s, j, 0, j, 2] = B[2], -B[1]    # −B~_j
            Jt[s, j, 1, j, 0], Jt[s, j, 1, j, 2] = -B[2], B[0]
            Jt[s, j, 2, j, 0], Jt[s, j, 2, j, 1] = B[1], -B[0]


@jit
def set_hessian_loop(r, alpha, beta, H):
    """Hessian of ``Σ_j α_j·f_j(s) + β_j·τ_j(s)`` for one dipole set.

    The sum is ``Σ_{j,k} s_kᵀ W_jk s_j`` with ``W_jk = Γ_jk[α_j, ·, ·] + Φ_jk β~_j``; W_jk enters
    block (k, j) and its transpose block (j, k).

    Parameters
    ----------
    r : ndarray (n, 3)
        Positions, m, frame I.
    alpha, beta : ndarray (n, 3)
        Weights of the forces (1/N) and torques (1/(N·m)), frame I.
    H : ndarray (3n, 3n)
        Receives the Hessian, 1/(A·m²)².
    """
    n = r.shape[0]
    H[:] = 0.0
    G = np.empty((3, 3))
    P = np.empty((3, 3))
    W = np.empty((3, 3))
    for j in range(n):
        bt = beta[j]
        for k in range(n):
            if k == j:
                continue
            R0, R1, R2, i2, i3, i5 = pair_geometry(r, j, k)
            gamma_times(R0, R1, R2, i2, i5, alpha[j], G)
            phi_matrix(R0, R1, R2, i3, i5, P)
            for p in range(3):   # W = G + P β~
                W[p, 0] = G[p, 0] + P[p, 1] * bt[2] - P[p, 2] * bt[1]
                W[p, 1] = G[p, 1] + P[p, 2] * bt[0] - P[p, 0] * bt[2]
                W[p, 2] = G[p, 2] + P[p, 0] * bt[1] - P[p, 1] * bt[0]
            for p in range(3):
                for q in range(3):
                    H[3 * k + p, 3 * j + q] += W[p, q]
                    H[3 * j + q, 3 * k + p] += W[p, q]


def set_force_torque(g: PairGeometry, s: np.ndarray):
    """Force ``Σ_k F(s_k, s_j)`` and torque ``s_j × B_j`` of dipole sets on every satellite.

    Parameters
    ----------
    g : PairGeometry
        The positions (frame I).
    s : ndarray (..., n, 3)
        Dipole sets, A·m², frame I.

    Returns
    -------
    f, tau : ndarray (..., n, 3)
        N and N·m, frame I.
    """
    return g.force_torque(s, s)


def set_jacobians(g: PairGeometry, s: np.ndarray):
    """Jacobians of the sets' force and torque (:func:`set_jacobians_loop`).

    Parameters
    ----------
    g : PairGeometry
        The positions (frame I).
    s : ndarray (..., n, 3)
        Dipole sets, A·m², frame I.

    Returns
    -------
    Jf, Jt : ndarray (..., n, 3, n, 3)
        ``[j, i, k, p] = ∂(·)_j,i / ∂s_k,p``, N/(A·m²) and N·m/(A·m²), frame I.
    """
    n = s.shape[-2]
    sets = np.ascontiguousarray(np.reshape(s, (-1, n, 3)), dtype=float)
    Jf, Jt = np.empty((sets.shape[0], n, 3, n, 3)), np.empty((sets.shape[0], n, 3, n, 3))
    set_jacobians_loop(g.r_N, sets, Jf, Jt)
    batch = s.shape[:-2]
    return Jf.reshape(batch + (n, 3, n, 3)), Jt.reshape(batch + (n, 3, n, 3))


def set_hessian(g: PairGeometry, alpha: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """Hessian of ``Σ_j α_j·f_j(s) + β_j·τ_j(s)`` for one set (constant: bilinear), by
    :func:`set_hessian_loop`.

    Parameters
    ----------
    g : PairGeometry
        The positions (frame I).
    alpha, beta : ndarray (n, 3)
        Weights of the forces (1/N) and torques (1/(N·m)), frame I.

    Returns
    -------
    ndarray (3n, 3n)
        1/(A·m²)².
    """
    n = alpha.shape[0]
    H = np.empty((3 * n, 3 * n))
    set_hessian_loop(g.r_N, np.ascontiguousarray(alpha, dtype=float), np.ascontiguousarray(beta, dtype=float), H)
    return H


@jit
def sets_from(x, column, scale, sets):
    """The dipole sets of the unknowns: ``sets[s, j] = scale · x[column[s, j] : +3]`` for the members
    (``column[s, j] ≥ 0``), zero for the others.

    Parameters
    ----------
    x : ndarray (columns,)
        The unknowns (any unit).
    column : ndarray (S, n) int
        First column of each member's 3-vector in x, −1 off the assignment.
    scale : float
        Unit of x in A·m².
    sets : ndarray (S, n, 3)
        Receives the sets, A·m², frame I.
    """
    for s in range(column.shape[0]):
        for j in range(column.shape[1]):
            q = column[s, j]
            for i in range(3):
                sets[s, j, i] = x[q + i] * scale if q >= 0 else 0.0


@jit
def peak_dipole(sets):
    """Largest peak of a coil axis, ``max_{j,i} Σ_q √(μs_qji² + μc_qji²)`` over the K frequencies.

    Parameters
    ----------
    sets : ndarray (2K, n, 3)
        Sine sets of frequencies 1..K, then their cosine sets, A·m², frame I.

    Returns
    -------
    float
        A·m².
    """
    K = sets.shape[0] // 2
    peak = 0.0
    for j in range(sets.shape[1]):
        for i in range(3):
            total = math.sqrt(sets[0, j, i] * sets[0, j, i] + sets[K, j, i] * sets[K, j, i])
            for q in range(1, K):
                total += math.sqrt(sets[q, j, i] * sets[q, j, i] + sets[K + q, j, i] * sets[K + q, j, i])
            if math.isnan(total):
                return math.inf
            peak = max(peak, total)
    return peak


@jit
def averaged_derivatives_loop(r, sets, column, f, t, Jf_all, Jt_all):
    """Averaged force and torque of the dipole sets on all n satellites and their Jacobians with
    respect to the unknowns x (``column``: each set's members). Force and torque are homogeneous
    quadratics of each set, so ``f_set = ½ J_f x_set`` (Euler); a set acts only among its members.

    Parameters
    ----------
    r : ndarray (n, 3)
        Positions, m, frame I.
    sets : ndarray (S, n, 3)
        The sets (A·m², frame I): sine and cosine amplitudes of each frequency, zero off the members.
    column : ndarray (S, n) int
        First column of member (s, j) in x, −1 off the assignment.
    f, t : ndarray (n, 3)
        Receive the force (N) and torque (N·m), frame I.
    Jf_all, Jt_all : ndarray (3n, columns)
        Receive their Jacobians, N/(A·m²) and N·m/(A·m²).
    """
    n = r.shape[0]
    n3 = 3 * n
    if column.shape[0] > 2 or column.min() < 0:   # pairs sharing no set contribute nothing
        Jf_all[:] = 0.0
        Jt_all[:] = 0.0
    fo, to = f.reshape(n3), t.reshape(n3)
    started = np.zeros(n3, dtype=np.bool_)
    for s in range(column.shape[0]):
        members = np.flatnonzero(column[s] >= 0)
        m = members.shape[0]
        sub = np.empty((1, m, 3))
        for a in range(m):
            sub[0, a] = sets[s, members[a]]
        Jf, Jt = np.empty((1, m, 3, m, 3)), np.empty((1, m, 3, m, 3))
        set_jacobians_loop(r[members], sub, Jf, Jt)
        for a in range(m):
            for i in range(3):
                row = 3 * members[a] + i
                fs = ts = 0.0
                for b in range(m):
                    q0 = column[s, members[b]]
                    for p in range(3):
                        fs += Jf[0, a, i, b, p] * sub[0, b, p]
                        ts += Jt[0, a, i, b, p] * sub[0, b, p]
                        Jf_all[row, q0 + p] = 0.5 * Jf[0, a, i, b, p]
                        Jt_all[row, q0 + p] = 0.5 * Jt[0, a, i, b, p]
                if started[row]:
                    fo[row] += fs
                    to[row] += ts
                else:
                    fo[row], to[row], started[row] = fs, ts, True
    for row in range(n3):
        fo[row] = 0.25 * fo[row] if started[row] else 0.0
        to[row] = 0.25 * to[row] if started[row] else 0.0
