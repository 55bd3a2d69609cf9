"""Far-field magnetic dipole interaction between satellites (paper eqs. 8–10, 13–15): the force law.

For a dipole ``a`` at satellite k and ``b`` at satellite j, with ``r = r_j − r_k`` and ``d = |r|``:

    B(a, r) = (μ0/4π) (3 r (a·r) / d⁵ − a / d³)                          = Φ(r) a
    F(a, b, r) = (3μ0/4π) [(a·b) r + (a·r) b + (b·r) a − 5 (a·r)(b·r) r / d²] / d⁵ = Γ(r)[a, b]
    T(a, b, r) = b × B(a, r)

with Φ(r) = (μ0/4π)(3 r rᵀ/d⁵ − E/d³) and Γ_ipq = (3μ0/4π)/d⁵ (r_i δ_pq + r_p δ_iq + r_q δ_ip
− 5 r_i r_p r_q/d²), the same equations written as linear and bilinear forms (:func:`phi_matrix`,
:func:`gamma_times`, used by the allocator's derivatives).

F is the force and T the torque on b. Γ is fully symmetric, so F(a, b, r) = F(b, a, r) and, being
odd in r, Newton's third law holds pairwise: Σ_j f_j = 0. The torques do not cancel pairwise;
only Σ_j (r_j × f_j + τ_j) = 0.

EM models of the plant: averaged (first-order averaging over the AC cycle, paper eqs. 13–15),
instantaneous (``μ(t) = μs sin ω_f t + μc cos ω_f t + μdc``, with K AC frequencies a sum over them:
:mod:`orbit_plant.multiplexing`), or near-field (instantaneous, finite coils: :mod:`orbit_plant.coils`).

All vectors are in frame I, SI units (A·m², m, N, N·m, T). The sums over pairs run in compiled
loops (arrays C-contiguous float64); the functions without a compiled body take numpy arrays.
"""
from __future__ import annotations

import math

import numpy as np

from modelbase.compiled import jit

from .errors import SeparationError

MU0_OVER_4PI = 1e-7  # T·m/A

AVERAGED, INSTANTANEOUS, NEAR_FIELD = 0, 1, 2   # the plant's EM models (PlantParams.em_model)


# -- compiled loops ------------------------------------------------------------------------------
@jit
def pair_geometry(r_I, j, k):
    """The separation of satellites j and k.

    Parameters
    ----------
    r_I : ndarray (n, 3)
        Positions, m, frame I.
    j, k : int
        The pair.

    Returns
    -------
    R0, R1, R2, i2, i3, i5 : float
        ``r_jk = r_j − r_k`` (m, frame I) and its inverse powers 1/d², 1/d³, 1/d⁵.
    """
    R0, R1, R2 = r_I[j, 0] - r_I[k, 0], r_I[j, 1] - r_I[k, 1], r_I[j, 2] - r_I[k, 2]
    i2 = 1.0 / (R0 * R0 + R1 * R1 + R2 * R2)
    i3 = math.sqrt(i2) * i2
    return R0, R1, R2, i2, i3, i3 * i2


@jit
def pair_force_torque(r_I, mu_k, mu_j, weights, f_I, tau_I):
    """Force and torque on each satellite j, ``Σ_s w_s Σ_{k≠j} F(μ_k^s, μ_j^s, r_jk)`` and
    ``Σ_s w_s Σ_{k≠j} μ_j^s × B(μ_k^s, r_jk)``.

    Parameters
    ----------
    r_I : ndarray (n, 3)
        Positions, m, frame I.
    mu_k, mu_j : ndarray (S, n, 3)
        Source dipoles and dipoles acted on, A·m², frame I (S sets).
    weights : ndarray (S,)
        w_s (0: the set is skipped).
    f_I, tau_I : ndarray (n, 3)
        Receive the force (N) and torque (N·m), frame I.
    """
    n = r_I.shape[0]
    f_I[:] = 0.0
    tau_I[:] = 0.0
    for j in range(n):
        for k in range(n):
            if k == j:
                continue
            R0, R1, R2, i2, i3, i5 = pair_geometry(r_I, j, k)
            for s in range(mu_k.shape[0]):
                w = weights[s]
                if w == 0.0:
                    continue
                a0, a1, a2 = mu_k[s, k, 0], mu_k[s, k, 1], mu_k[s, k, 2]
                b0, b1, b2 = mu_j[s, j, 0], mu_j[s, j, 1], mu_j[s, j, 2]
                ar = a0 * R0 + a1 * R1 + a2 * R2
                br = b0 * R0 + b1 * R1 + b2 * R2
                ab = a0 * b0 + a1 * b1 + a2 * b2
                cf = w * 3.0 * MU0_OVER_4PI * i5
                cr = ab - 5.0 * ar * br * i2
                f_I[j, 0] += cf * (cr * R0 + ar * b0 + br * a0)
                f_I[j, 1] += cf * (cr * R1 + ar * b1 + br * a1)
                f_I[j, 2] += cf * (cr * R2 + ar * b2 + br * a2)
                B0 = MU0_OVER_4PI * (3.0 * ar * i5 * R0 - i3 * a0)
                B1 = MU0_OVER_4PI * (3.0 * ar * i5 * R1 - i3 * a1)
                B2 = MU0_OVER_4PI * (3.0 * ar * i5 * R2 - i3 * a2)
                tau_I[j, 0] += w * (b1 * B2 - b2 * B1)
                tau_I[j, 1] += w * (b2 * B0 - b0 * B2)
                tau_I[j, 2] += w * (b0 * B1 - b1 * B0)


@jit
def phi_matrix(R0, R1, R2, i3, i5, out):
    """Φ(r) = (μ0/4π)(3 r rᵀ/d⁵ − E/d³): the field B = Φ(r) a.

    Parameters
    ----------
    R0, R1, R2, i3, i5 : float
        r (m, frame I), 1/d³ and 1/d⁵ (:func:`pair_geometry`).
    out : ndarray (3, 3)
        Receives Φ, T/(A·m²), frame I.
    """
    R = (R0, R1, R2)
    for i in range(3):
        for p in range(3):
            out[i, p] = MU0_OVER_4PI * 3.0 * R[i] * R[p] * i5
        out[i, i] -= MU0_OVER_4PI * i3


@jit
def gamma_times(R0, R1, R2, i2, i5, b, out):
    """Γ(r)[·, ·, b], Γ_ipq = (3μ0/4π)/d⁵ (r_i δ_pq + r_p δ_iq + r_q δ_ip − 5 r_i r_p r_q/d²),
    fully symmetric, so that F(a, b, r) = Γ(r)[·, ·, b] a.

    Parameters
    ----------
    R0, R1, R2, i2, i5 : float
        r (m, frame I), 1/d² and 1/d⁵ (:func:`pair_geometry`).
    b : ndarray (3,)
        A dipole, A·m², frame I.
    out : ndarray (3, 3)
        Receives Γ[·, ·, b], N/(A·m²), frame I.
    """
    R = (R0, R1, R2)
    rb = R0 * b[0] + R1 * b[1] + R2 * b[2]
    c = 3.0 * MU0_OVER_4PI * i5
    for i in range(3):
        for p in range(3):
            out[i, p] = c * (R[i] * b[p] + R[p] * b[i] - 5.0 * R[i] * R[p] * rb * i2)
        out[i, i] += c * rb


@jit
def pair_force_torque_sets(r_I, mu_k, mu_j, f_I, tau_I):
    """:func:`pair_force_torque` of each set separately.

    Parameters
    ----------
    r_I : ndarray (n, 3)
        Positions, m, frame I.
    mu_k, mu_j : ndarray (S, n, 3)
        Source dipoles and dipoles acted on, A·m², frame I.
    f_I, tau_I : ndarray (S, n, 3)
        Receive each set's force (N) and torque (N·m), frame I.
    """
    one = np.ones(1)
    for s in range(mu_k.shape[0]):
        pair_force_torque(r_I, mu_k[s:s + 1], mu_j[s:s + 1], one, f_I[s], tau_I[s])


@jit
def closest_pair(r_I):
    """The closest pair of satellites.

    Parameters
    ----------
    r_I : ndarray (n, 3)
        Positions, m, frame I.

    Returns
    -------
    distance, j, k : float, int, int
        m; j < k.
    """
    best, bj, bk = np.inf, 0, 1
    n = r_I.shape[0]
    for j in range(n):
        for k in range(j + 1, n):
            d = math.sqrt((r_I[j, 0] - r_I[k, 0]) ** 2 + (r_I[j, 1] - r_I[k, 1]) ** 2 + (r_I[j, 2] - r_I[k, 2]) ** 2)
            if d < best:
                best, bj, bk = d, j, k
    return best, bj, bk


@jit
def mean_separation(r_I):
    """Mean distance between distinct satellites.

    Parameters
    ----------
    r_I : ndarray (n, 3)
        Positions, m, frame I.

    Returns
    -------
    float
        m.
    """
    n = r_I.shape[0]
    total = 0.0
    for j in range(n):
        for k in range(j + 1, n):
            total += math.sqrt((r_I[j, 0] - r_I[k, 0]) ** 2 + (r_I[j, 1] - r_I[k, 1]) ** 2 + (r_I[j, 2] - r_I[k, 2]) ** 2)
    return total / (n * (n - 1) // 2)


@jit
def dipole_sets(t, em_mode, omega_f, mu_sin, mu_cos, mu_sin_q, mu_cos_q, mu_dc, sets, weights):
    """Dipole sets and weights of the EM model at time t, for K AC frequencies ``ω_q = q ω_f``
    (:mod:`orbit_plant.multiplexing`).

    Averaged: the 2K + 1 sets (μs_1, μc_1, μs_2, μc_2, …, μs_K, μc_K, μdc) with weights (½, …, ½, 1):
    cross-frequency and AC × DC products average to zero over the common period 2π/ω_f;
    instantaneous and near-field: the single set ``μ(t) = Σ_q (μs_q sin ω_q t + μc_q cos ω_q t) + μdc``.
    All-zero sets get weight 0 (skipped, exactly).

    Parameters
    ----------
    t, omega_f : float
        Time (s) and the AC frequency ω_f of frequency 1 (rad/s).
    em_mode : int
        AVERAGED, INSTANTANEOUS or NEAR_FIELD.
    mu_sin, mu_cos, mu_dc : ndarray (n, 3)
        The coils' dipoles of frequency 1 and DC, A·m², frame I.
    mu_sin_q, mu_cos_q : ndarray (K − 1, n, 3)
        The amplitudes of frequencies 2 … K, A·m², frame I.
    sets, weights : ndarray (2K + 1, n, 3), (2K + 1,)
        Receive the sets (A·m², frame I) and their weights.

    Returns
    -------
    ndarray (n, 3)
        The dipoles acting on B_e (a view of ``sets``), A·m², frame I.
    """
    extra = mu_sin_q.shape[0]
    if em_mode != AVERAGED:
        st, ct = math.sin(omega_f * t), math.cos(omega_f * t)
        sq, cq = np.empty(extra), np.empty(extra)
        for e in range(extra):
            sq[e], cq[e] = math.sin((e + 2.0) * omega_f * t), math.cos((e + 2.0) * omega_f * t)
        for j in range(mu_sin.shape[0]):
            for i in range(3):
                ac = mu_sin[j, i] * st + mu_cos[j, i] * ct
                for e in range(extra):
                    ac += mu_sin_q[e, j, i] * sq[e] + mu_cos_q[e, j, i] * cq[e]
                sets[0, j, i] = ac + mu_dc[j, i]
        weights[:] = 0.0
        weights[0] = 1.0
        return sets[0]
    dc = 2 * extra + 2
    for j in range(mu_sin.shape[0]):
        for i in range(3):
            sets[0, j, i], sets[1, j, i], sets[dc, j, i] = mu_sin[j, i], mu_cos[j, i], mu_dc[j, i]
            for e in range(extra):
                sets[2 + 2 * e, j, i], sets[3 + 2 * e, j, i] = mu_sin_q[e, j, i], mu_cos_q[e, j, i]
    for s in range(dc + 1):
        weights[s] = 0.0
        for j in range(mu_sin.shape[0]):
            for i in range(3):
                if sets[s, j, i] != 0.0:
                    weights[s] = 1.0 if s == dc else 0.5
    return sets[dc]


# -- numpy front end -----------------------------------------------------------------------------
def check_separation(r_I: np.ndarray, min_distance: float) -> None:
    """Raise :class:`SeparationError` naming the closest pair closer than ``min_distance``
    (1-based in the message).

    Parameters
    ----------
    r_I : array_like (n, 3)
        Positions, m, frame I.
    min_distance : float
        m.
    """
    d, j, k = closest_pair(np.ascontiguousarray(r_I, dtype=float))
    if d < min_distance:
        raise SeparationError(int(j), int(k), float(d), min_distance)


class PairGeometry:
    """One configuration of the formation: positions ``r_N`` (n, 3), m, frame I."""

    def __init__(self, r_I: np.ndarray):
        self.r_N = np.ascontiguousarray(r_I, dtype=float)
        self._mean_separation = None

    @property
    def mean_separation(self) -> float:
        """Mean distance between distinct satellites (m)."""
        if self._mean_separation is None:
            self._mean_separation = float(mean_separation(self.r_N))
        return self._mean_separation

    def force_torque(self, mu_k: np.ndarray, mu_j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Force and torque on each satellite j, ``Σ_k F(μ_k, μ'_j)`` and ``Σ_k μ'_j × B(μ_k)``.

        Parameters
        ----------
        mu_k, mu_j : array_like (..., n, 3)
            Source dipoles and dipoles acted on, A·m², frame I (a leading axis evaluates several
            dipole sets in one call); for a physical dipole set they are the same array.

        Returns
        -------
        f_I, tau_I : ndarray (..., n, 3)
            N and N·m, frame I.
        """
        mu_k, mu_j = np.broadcast_arrays(np.asarray(mu_k, dtype=float), np.asarray(mu_j, dtype=float))
        shape = mu_k.shape
        a = np.ascontiguousarray(mu_k.reshape((-1,) + shape[-2:]))
        b = np.ascontiguousarray(mu_j.reshape((-1,) + shape[-2:]))
        f, tau = np.empty_like(a), np.empty_like(a)
        pair_force_torque_sets(self.r_N, a, b, f, tau)
        return f.reshape(shape), tau.reshape(shape)


def extra_frequencies(mu_q, n: int) -> np.ndarray:
    """The amplitudes of frequencies 2 … K as the compiled loops take them: (K − 1, n, 3) float,
    C-contiguous; None is K = 1 (an empty (0, n, 3) array)."""
    return np.zeros((0, n, 3)) if mu_q is None else np.ascontiguousarray(mu_q, dtype=float)


def averaged_force_torque(geometry: PairGeometry, mu_sin: np.ndarray, mu_cos: np.ndarray, mu_dc: np.ndarray,
                          mu_sin_q: np.ndarray | None = None,
                          mu_cos_q: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """First-order averaged force and torque (paper eqs. 13–15), summed over the K frequencies.

    ``f_j = Σ_k [½ Σ_q (F(μs_qk, μs_qj) + F(μc_qk, μc_qj)) + F(μdc_k, μdc_j)]``; products of different
    frequencies, sin × cos and AC × DC average to zero over the common period 2π/ω_f. Torque likewise.

    Parameters
    ----------
    geometry : PairGeometry
        The positions.
    mu_sin, mu_cos, mu_dc : array_like (n, 3)
        The coils' dipoles of frequency 1 and DC, A·m², frame I.
    mu_sin_q, mu_cos_q : array_like (K − 1, n, 3), optional
        Frequencies 2 … K (:mod:`orbit_plant.multiplexing`); omitted: K = 1.

    Returns
    -------
    f_I, tau_I : ndarray (n, 3)
        N and N·m, frame I.
    """
    n = geometry.r_N.shape[0]
    s_q, c_q = extra_frequencies(mu_sin_q, n), extra_frequencies(mu_cos_q, n)
    count = 2 * s_q.shape[0] + 3
    sets, weights = np.empty((count, n, 3)), np.empty(count)
    s, c, dc = (np.ascontiguousarray(m, dtype=float) for m in (mu_sin, mu_cos, mu_dc))
    dipole_sets(0.0, AVERAGED, 0.0, s, c, s_q, c_q, dc, sets, weights)
    f, tau = np.empty((n, 3)), np.empty((n, 3))
    pair_force_torque(geometry.r_N, sets, sets, weights, f, tau)
    return f, tau


def dipole_at(t: float, ac_frequency: float, mu_sin: np.ndarray, mu_cos: np.ndarray, mu_dc: np.ndarray,
              mu_sin_q: np.ndarray | None = None, mu_cos_q: np.ndarray | None = None) -> np.ndarray:
    """Instantaneous dipoles ``μ_j(t) = Σ_q (μs_qj sin(q ω_f t) + μc_qj cos(q ω_f t)) + μdc_j``.

    Parameters
    ----------
    t, ac_frequency : float
        Time (s) and ω_f (rad/s).
    mu_sin, mu_cos, mu_dc : array_like (n, 3)
        Frequency 1 and DC, A·m², frame I.
    mu_sin_q, mu_cos_q : array_like (K − 1, n, 3), optional
        Frequencies 2 … K; omitted: K = 1.

    Returns
    -------
    ndarray (n, 3)
        A·m², frame I.
    """
    s, c, dc = (np.ascontiguousarray(m, dtype=float) for m in (mu_sin, mu_cos, mu_dc))
    n = s.shape[0]
    s_q, c_q = extra_frequencies(mu_sin_q, n), extra_frequencies(mu_cos_q, n)
    count = 2 * s_q.shape[0] + 3
    sets, weights = np.empty((count, n, 3)), np.empty(count)
    return dipole_sets(float(t), INSTANTANEOUS, float(ac_frequency), s, c, s_q, c_q, dc, sets, weights).copy()


def instantaneous_force_torque(geometry: PairGeometry, mu_I: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Force and torque on each satellite for instantaneous dipoles.

    Parameters
    ----------
    geometry : PairGeometry
        The positions.
    mu_I : array_like (n, 3)
        Dipoles, A·m², frame I.

    Returns
    -------
    f_I, tau_I : ndarray (n, 3)
        N and N·m, frame I.
    """
    return geometry.force_torque(mu_I, mu_I)
