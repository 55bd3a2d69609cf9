"""Near-field model of the coils (``em_model = 2``): three orthogonal circular loops per satellite.

Satellite j carries three circular coils of radius a_j centred at its centre of mass, fixed in
B_j, with axes along the body axes b_1, b_2, b_3. Coil i carries the ampere-turns
``N I_i = μ_i / (π a_j²)``, with ``μ_i`` the body-frame component i of the dipole μ_j: its far-field
moment is exactly μ_j. The force and torque between two satellites are the loops' exact
magnetostatic interaction (Biot–Savart on current elements ``J = N I dl``, frame I):

    dF_p = (μ0/4π) Σ_q J_p × (J_q × R_pq) / |R_pq|³,   R_pq = x_p − x_q
    f_j = Σ_{p ∈ j} dF_p,    τ_j = Σ_{p ∈ j} (x_p − r_j) × dF_p      (about the centre of mass)

integrated with the M-point midpoint (trapezoidal) rule on both loops, which converges
geometrically for periodic analytic integrands: the error of a pair is about C q^M with q of
:func:`convergence_ratio` (C measured; docs/model.md). Each pair gets the M of
:func:`points_per_loop` for a relative error below :data:`QUADRATURE_TOLERANCE`.

The interaction is bilinear in the coils' moments: per pair, :func:`coil_corrections` tabulates
the force and torque on j for each unit coil moment of j and of k (body axes a, b; 1 A·m²) minus
the far-field dipole model's, ``D[j, k, 0|1, a, b]``; :func:`add_corrections` adds
``Σ_ab μ_ja μ_kb D`` to the far-field force and torque. The plant tabulates D once per
communication step, at the state the step starts from, and evaluates the far-field part and the
coils' moments (μ_B = C^{B/I} μ_I(t) with that step's attitude) at every instant (see
:mod:`orbit_plant.dynamics`).

Conservation: the force on k is −f_j and the torque on k is −τ_j − (r_j − r_k) × f_j, so
Σ f = 0 and Σ (r_j × f_j + τ_j) = 0 hold to rounding; integrated from k's own elements instead
(:func:`pair_quadrature` with the roles swapped) they agree to the quadrature's accuracy. Loops of
two satellites must not reach into each other's bounding sphere: ``d_jk > a_j + a_k``
(:func:`overlapping_pair`).
"""
from __future__ import annotations

import math

import numpy as np

from modelbase.compiled import jit

from .attitude import dcm_from_mrp
from .electromagnetics import MU0_OVER_4PI, pair_force_torque

QUADRATURE_TOLERANCE = 1e-12   # relative error of a pair's force sought from the quadrature
QUADRATURE_CONSTANT = 3e4      # C of the error model C q^M (largest measured over random geometries)
MIN_POINTS = 8                 # fewest quadrature points per loop
MAX_POINTS = 128               # most (reached for q ≥ 0.74: closer pairs get a larger error)


@jit
def convergence_ratio(a_j, a_k, d):
    """Geometric convergence ratio q of the M-point rule: seen from a point of loop j (at least
    d − a_j from k's centre), the integrand over loop k is analytic in a strip of half-width v,
    e^v = (d − a_j)/a_k; q is the larger of the two loops' e^−v (≈ max(a)/d far away, → 1 as the
    bounding spheres touch).

    Parameters
    ----------
    a_j, a_k, d : float
        Coil radii and the distance of their centres, m.

    Returns
    -------
    float
        q, dimensionless.
    """
    return max(a_k / (d - a_j), a_j / (d - a_k))


@jit
def points_per_loop(a_j, a_k, d):
    """Quadrature points M per loop: the least M ≥ MIN_POINTS with C q^M ≤ tolerance, with q =
    :func:`convergence_ratio` (at most MAX_POINTS).

    Parameters
    ----------
    a_j, a_k, d : float
        Coil radii and the distance of their centres (d > a_j + a_k), m.

    Returns
    -------
    int
        M.
    """
    if d <= a_j + a_k:
        return MAX_POINTS
    q = convergence_ratio(a_j, a_k, d)
    m = math.ceil(math.log(QUADRATURE_TOLERANCE / QUADRATURE_CONSTANT) / math.log(q))
    return min(MAX_POINTS, max(MIN_POINTS, int(m)))


@jit
def loop_elements(r_I, e1, e2, radius, moment, cosines, sines, x, J):
    """Quadrature points and current elements of one coil in the plane of e1, e2 (axis e1 × e2).

    Parameters
    ----------
    r_I, e1, e2 : ndarray (3,)
        The coil's centre (m) and two orthonormal vectors, frame I.
    radius, moment : float
        m and A·m².
    cosines, sines : ndarray (M,)
        Of the M midpoint angles.
    x, J : ndarray (M, 3)
        Receive the points (m) and the elements J = N I dl (A·m), frame I.
    """
    M = cosines.shape[0]
    current = moment / (math.pi * radius * radius)     # N I, A
    scale = current * radius * 2.0 * math.pi / M
    for p in range(M):
        c, s = cosines[p], sines[p]
        for m in range(3):
            x[p, m] = r_I[m] + radius * (c * e1[m] + s * e2[m])
            J[p, m] = scale * (c * e2[m] - s * e1[m])


@jit
def loop_pair(xj, Jj, xk, Jk, rj, out):
    """Biot–Savart force of the elements (xk, Jk) on (xj, Jj) and its torque about rj.

    Parameters
    ----------
    xj, Jj, xk, Jk : ndarray (M, 3)
        Points (m) and current elements (A·m) of the two loops, frame I.
    rj : ndarray (3,)
        Satellite j's centre, m, frame I.
    out : ndarray (2, 3)
        Receives the force (N) and the torque (N·m), frame I.
    """
    out[:] = 0.0
    for p in range(xj.shape[0]):
        f0 = f1 = f2 = 0.0
        a0, a1, a2 = Jj[p, 0], Jj[p, 1], Jj[p, 2]
        for q in range(xk.shape[0]):
            R0, R1, R2 = xj[p, 0] - xk[q, 0], xj[p, 1] - xk[q, 1], xj[p, 2] - xk[q, 2]
            r2 = R0 * R0 + R1 * R1 + R2 * R2
            c = MU0_OVER_4PI / (r2 * math.sqrt(r2))
            b0, b1, b2 = Jk[q, 0], Jk[q, 1], Jk[q, 2]
            aR = c * (a0 * R0 + a1 * R1 + a2 * R2)
            ab = c * (a0 * b0 + a1 * b1 + a2 * b2)
            f0 += b0 * aR - R0 * ab                         # J_p × (J_q × R) = J_q (J_p·R) − R (J_p·J_q)
            f1 += b1 * aR - R1 * ab
            f2 += b2 * aR - R2 * ab
        out[0, 0] += f0
        out[0, 1] += f1
        out[0, 2] += f2
        l0, l1, l2 = xj[p, 0] - rj[0], xj[p, 1] - rj[1], xj[p, 2] - rj[2]
        out[1, 0] += l1 * f2 - l2 * f1
        out[1, 1] += l2 * f0 - l0 * f2
        out[1, 2] += l0 * f1 - l1 * f0


@jit
def pair_quadrature(rj, Cj, aj, rk, Ck, ak, M, out):
    """Near-field force and torque on satellite j from k per unit coil moment of j (body axis a)
    and of k (b), from the M-point rule on both loops.

    Parameters
    ----------
    rj, rk : ndarray (3,)
        Centres, m, frame I.
    Cj, Ck : ndarray (3, 3)
        C^{B_j/I}, C^{B_k/I}.
    aj, ak : float
        Coil radii, m.
    M : int
        Quadrature points per loop.
    out : ndarray (2, 3, 3, 3)
        Receives ``out[0|1, a, b]``, N and N·m per (A·m²)², frame I.
    """
    angles = (np.arange(M) + 0.5) * (2.0 * math.pi / M)
    cosines, sines = np.cos(angles), np.sin(angles)
    xj, Jj = np.empty((3, M, 3)), np.empty((3, M, 3))
    xk, Jk = np.empty((3, M, 3)), np.empty((3, M, 3))
    for a in range(3):                                 # coil a spans (b_{a+1}, b_{a+2}): axis b_a
        loop_elements(rj, Cj[(a + 1) % 3], Cj[(a + 2) % 3], aj, 1.0, cosines, sines, xj[a], Jj[a])
        loop_elements(rk, Ck[(a + 1) % 3], Ck[(a + 2) % 3], ak, 1.0, cosines, sines, xk[a], Jk[a])
    pair = np.empty((2, 3))
    for a in range(3):
        for b in range(3):
            loop_pair(xj[a], Jj[a], xk[b], Jk[b], rj, pair)
            out[0, a, b] = pair[0]
            out[1, a, b] = pair[1]


@jit
def coil_corrections(r_I, C_BI, radius, points, D):
    """The near-field corrections D[j, k] (j < k): :func:`pair_quadrature` minus the far-field
    dipole model of the same unit moments.

    Parameters
    ----------
    r_I : ndarray (n, 3)
        Positions, m, frame I.
    C_BI : ndarray (n, 3, 3)
        C^{B_j/I}.
    radius : ndarray (n,)
        Coil radii, m.
    points : int
        > 0 fixes M, 0 takes :func:`points_per_loop`.
    D : ndarray (n, n, 2, 3, 3, 3)
        Receives D[j, k] (j < k), N and N·m per (A·m²)², frame I.
    """
    n = r_I.shape[0]
    unit_j, unit_k = np.zeros((1, 2, 3)), np.zeros((1, 2, 3))
    pos = np.empty((2, 3))
    f, tau = np.empty((2, 3)), np.empty((2, 3))
    one = np.ones(1)
    for j in range(n):
        for k in range(j + 1, n):
            d = math.sqrt((r_I[j, 0] - r_I[k, 0]) ** 2 + (r_I[j, 1] - r_I[k, 1]) ** 2 + (r_I[j, 2] - r_I[k, 2]) ** 2)
            M = points if points > 0 else points_per_loop(radius[j], radius[k], d)
            pair_quadrature(r_I[j], C_BI[j], radius[j], r_I[k], C_BI[k], radius[k], M, D[j, k])
            pos[0], pos[1] = r_I[j], r_I[k]
            for a in range(3):
                for b in range(3):
                    unit_j[0, 0] = C_BI[j, a]
                    unit_j[0, 1] = 0.0
                    unit_k[0, 0] = 0.0
                    unit_k[0, 1] = C_BI[k, b]
                    pair_force_torque(pos, unit_k, unit_j, one, f, tau)   # on j: sources k, acted on j
                    for m in range(3):
                        D[j, k, 0, a, b, m] -= f[0, m]
                        D[j, k, 1, a, b, m] -= tau[0, m]


@jit
def add_corrections(r_I, C_BI, mu_I, weight, D, f_I, tau_I):
    """Add ``weight`` times the near-field corrections of the dipoles: ``Σ_ab μ_ja μ_kb D[j, k]`` on j
    (μ_B = C μ), its opposite on k and the torque on k that conserves angular momentum about the origin.

    Parameters
    ----------
    r_I : ndarray (n, 3)
        Positions, m, frame I.
    C_BI : ndarray (n, 3, 3)
        C^{B_j/I} of the tabulation.
    mu_I : ndarray (n, 3)
        Dipoles, A·m², frame I.
    weight : float
        The set's weight.
    D : ndarray (n, n, 2, 3, 3, 3)
        :func:`coil_corrections`.
    f_I, tau_I : ndarray (n, 3)
        Force (N) and torque (N·m), frame I, added to in place.
    """
    n = r_I.shape[0]
    mu_B = np.empty((n, 3))
    for j in range(n):
        for i in range(3):
            mu_B[j, i] = C_BI[j, i, 0] * mu_I[j, 0] + C_BI[j, i, 1] * mu_I[j, 1] + C_BI[j, i, 2] * mu_I[j, 2]
    for j in range(n):
        for k in range(j + 1, n):
            g0 = g1 = g2 = t0 = t1 = t2 = 0.0
            for a in range(3):
                for b in range(3):
                    w = weight * mu_B[j, a] * mu_B[k, b]
                    if w == 0.0:
                        continue
                    g0 += w * D[j, k, 0, a, b, 0]
                    g1 += w * D[j, k, 0, a, b, 1]
                    g2 += w * D[j, k, 0, a, b, 2]
                    t0 += w * D[j, k, 1, a, b, 0]
                    t1 += w * D[j, k, 1, a, b, 1]
                    t2 += w * D[j, k, 1, a, b, 2]
            R0, R1, R2 = r_I[j, 0] - r_I[k, 0], r_I[j, 1] - r_I[k, 1], r_I[j, 2] - r_I[k, 2]
            f_I[j, 0] += g0
            f_I[j, 1] += g1
            f_I[j, 2] += g2
            f_I[k, 0] -= g0
            f_I[k, 1] -= g1
            f_I[k, 2] -= g2
            tau_I[j, 0] += t0
            tau_I[j, 1] += t1
            tau_I[j, 2] += t2
            tau_I[k, 0] -= t0 + (R1 * g2 - R2 * g1)
            tau_I[k, 1] -= t1 + (R2 * g0 - R0 * g2)
            tau_I[k, 2] -= t2 + (R0 * g1 - R1 * g0)


@jit
def overlapping_pair(r_I, radius):
    """The first pair j < k at most a_j + a_k apart.

    Parameters
    ----------
    r_I : ndarray (n, 3)
        Positions, m, frame I.
    radius : ndarray (n,)
        Coil radii, m.

    Returns
    -------
    distance, j, k : float, int, int
        m; (−1, 0, 0) if none.
    """
    n = r_I.shape[0]
    for j in range(n):
        for k in range(j + 1, n):
            d = math.sqrt((r_I[j, 0] - r_I[k, 0]) ** 2 + (r_I[j, 1] - r_I[k, 1]) ** 2 + (r_I[j, 2] - r_I[k, 2]) ** 2)
            if d <= radius[j] + radius[k]:
                return d, j, k
    return -1.0, 0, 0


# -- numpy front end -----------------------------------------------------------------------------
def corrections(r_I: np.ndarray, sigma: np.ndarray, coil_radius: np.ndarray, points: int = 0):
    """The tabulation of :func:`coil_corrections`.

    Parameters
    ----------
    r_I : array_like (n, 3)
        Positions, m, frame I.
    sigma : array_like (n, 3)
        MRPs of B_j relative to I.
    coil_radius : array_like (n,)
        m.
    points : int
        As in :func:`coil_corrections`.

    Returns
    -------
    C, D : ndarray (n, 3, 3), (n, n, 2, 3, 3, 3)
        C^{B_j/I} and the corrections (N and N·m per (A·m²)², frame I).
    """
    r = np.ascontiguousarray(r_I, dtype=float)
    n = r.shape[0]
    C = np.ascontiguousarray(dcm_from_mrp(np.asarray(sigma, dtype=float)).reshape(n, 3, 3))
    D = np.zeros((n, n, 2, 3, 3, 3))
    coil_corrections(r, C, np.ascontiguousarray(coil_radius, dtype=float), int(points), D)
    return C, D


def near_field_force_torque(r_I: np.ndarray, sigma: np.ndarray, coil_radius: np.ndarray, mu_I: np.ndarray,
                            points: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Near-field force and torque of the dipoles (the far-field law plus :func:`corrections`).

    Parameters
    ----------
    r_I, sigma, coil_radius, points
        As in :func:`corrections`.
    mu_I : array_like (n, 3)
        Dipoles, A·m², frame I.

    Returns
    -------
    f_I, tau_I : ndarray (n, 3)
        N and N·m, frame I.
    """
    r = np.ascontiguousarray(r_I, dtype=float)
    n = r.shape[0]
    mu = np.ascontiguousarray(mu_I, dtype=float)
    C, D = corrections(r, sigma, coil_radius, points)
    f, tau = np.empty((n, 3)), np.empty((n, 3))
    pair_force_torque(r, mu[None], mu[None], np.ones(1), f, tau)
    add_corrections(r, C, mu, 1.0, D, f, tau)
    return f, tau
