"""Compiled loops (numba) behind the plant's equations: the one implementation of each.

The numpy-facing functions in :mod:`~orbit_plant.attitude`, :mod:`~orbit_plant.environment`,
:mod:`~orbit_plant.electromagnetics` and :mod:`~orbit_plant.dynamics` reshape their arguments and
call these; the plant's integrator runs a whole communication step here. Arrays are C-contiguous
float64; vectors are frame I unless named ``_B`` (body frame). Equations as in the callers'
docstrings (paper eqs. 1, 3, 5, 8–10, 13–15; Schaub & Junkins eq. 3.147).
"""
from __future__ import annotations

import hashlib
import math
import os

import numpy as np
from numba import njit

MU0_OVER_4PI = 1e-7  # T·m/A

AVERAGED, INSTANTANEOUS, IDEAL = 0, 1, 2   # how the plant's EM force and torque are obtained
OK, TOO_CLOSE = 0, 1


def cache_directory() -> str:
    """Where the compiled kernels are kept: ``$EMFF_CACHE_DIR``, else ``$XDG_CACHE_HOME/emff-fmi``
    (``~/.cache/emff-fmi``), in a folder named by this module's name and content hash (cached code
    refers to the module by name, and an FMU's copy has its build's package name)."""
    root = os.environ.get("EMFF_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "emff-fmi")
    with open(__file__, "rb") as source:
        return os.path.join(root, f"{__name__}-{hashlib.sha256(source.read()).hexdigest()[:16]}")


def _register_cache_locator() -> None:
    """Let numba find this file's compiled code by content, not by path.

    Numba keys its cache on the source file's folder; every FMU extracts its own copy of this file
    to a fresh temporary folder, so that cache would never be reused and each process would
    compile again (~10 s). Uses numba's (internal) locator interface; if that is missing, numba's
    default caching applies.
    """
    from numba.core import caching
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)  # renamed in 0.6x
    if impl is None or not hasattr(impl, "_locator_classes") or not hasattr(caching, "_CacheLocator"):
        return
    this_file, directory = os.path.abspath(__file__), cache_directory()

    class ContentCacheLocator(caching._CacheLocator):
        def __init__(self, py_func):
            self._lineno = py_func.__code__.co_firstlineno

        def get_cache_path(self):
            return directory

        def get_source_stamp(self):
            return os.path.basename(directory)

        def get_disambiguator(self):
            return str(self._lineno)

        @classmethod
        def from_function(cls, py_func, py_file):
            if os.path.abspath(py_file) != this_file:
                return None
            locator = cls(py_func)
            try:
                locator.ensure_cache_path()
            except OSError:
                return None
            return locator

    impl._locator_classes = [ContentCacheLocator] + list(impl._locator_classes)


_register_cache_locator()
jit = njit(cache=True, error_model="numpy")   # non-finite results propagate and are named by callers


# -- single vectors ------------------------------------------------------------------------------
@jit
def dcm_from_mrp1(s, C):
    """``C^{B/I} = E + (8 σ~² − 4 (1 − σᵀσ) σ~) / (1 + σᵀσ)²`` into C (3, 3)."""
    s2 = s[0] * s[0] + s[1] * s[1] + s[2] * s[2]
    a = 8.0 / (1.0 + s2) ** 2
    b = 4.0 * (1.0 - s2) / (1.0 + s2) ** 2
    for i in range(3):
        for k in range(3):
            C[i, k] = a * s[i] * s[k]
        C[i, i] += 1.0 - a * s2
    C[0, 1] += b * s[2]
    C[0, 2] -= b * s[1]
    C[1, 0] -= b * s[2]
    C[1, 2] += b * s[0]
    C[2, 0] += b * s[1]
    C[2, 1] -= b * s[0]


@jit
def mrp_rate1(s, w, out):
    """``σ̇ = ¼ [(1 − σᵀσ) ω + 2 σ × ω + 2 σ (σᵀω)]`` into out (3,)."""
    s2 = s[0] * s[0] + s[1] * s[1] + s[2] * s[2]
    sw = s[0] * w[0] + s[1] * w[1] + s[2] * w[2]
    out[0] = 0.25 * ((1.0 - s2) * w[0] + 2.0 * (s[1] * w[2] - s[2] * w[1]) + 2.0 * sw * s[0])
    out[1] = 0.25 * ((1.0 - s2) * w[1] + 2.0 * (s[2] * w[0] - s[0] * w[2]) + 2.0 * sw * s[1])
    out[2] = 0.25 * ((1.0 - s2) * w[2] + 2.0 * (s[0] * w[1] - s[1] * w[0]) + 2.0 * sw * s[2])


@jit
def gravity_gradient_torque1(o_B, J, mean_motion, out):
    """``τ_g = 3 n² ô_b × (J ô_b)`` into out (3,), body frame."""
    c = 3.0 * mean_motion * mean_motion
    Jo0 = J[0, 0] * o_B[0] + J[0, 1] * o_B[1] + J[0, 2] * o_B[2]
    Jo1 = J[1, 0] * o_B[0] + J[1, 1] * o_B[1] + J[1, 2] * o_B[2]
    Jo2 = J[2, 0] * o_B[0] + J[2, 1] * o_B[1] + J[2, 2] * o_B[2]
    out[0] = c * (o_B[1] * Jo2 - o_B[2] * Jo1)
    out[1] = c * (o_B[2] * Jo0 - o_B[0] * Jo2)
    out[2] = c * (o_B[0] * Jo1 - o_B[1] * Jo0)


@jit
def magnetic_torque1(m, B, out):
    """``τ_m = μ × B_e`` into out (3,), in the frame of μ and B_e."""
    out[0] = m[1] * B[2] - m[2] * B[1]
    out[1] = m[2] * B[0] - m[0] * B[2]
    out[2] = m[0] * B[1] - m[1] * B[0]


@jit
def tidal_acceleration1(r, o, mean_motion, out):
    """``n² (3 ô ôᵀ − E) r`` into out (3,)."""
    n2 = mean_motion * mean_motion
    ro = 3.0 * (r[0] * o[0] + r[1] * o[1] + r[2] * o[2])
    for i in range(3):
        out[i] = n2 * (ro * o[i] - r[i])


@jit
def earth_field_at(times, C_eci_I, radius, mean_motion, phase0, greenwich0, dipole_longitude,
                   earth_dipole, tilt, omega_earth, out):
    """Geomagnetic field of a tilted dipole rotating with the Earth at the centre of the
    formation, frame I, for each time: ``B_e = (μ0/4π) (3 R (m_e·R)/|R|⁵ − m_e/|R|³)`` (paper
    eq. 6-2), R = radius · C ô(t) in ECI, m_e pointing south; into out (T, 3)."""
    st, ct = math.sin(tilt), math.cos(tilt)
    R = np.empty(3)
    m = np.empty(3)
    B = np.empty(3)
    i3, i5 = 1.0 / radius ** 3, 1.0 / radius ** 5
    for i in range(times.shape[0]):
        t = times[i]
        a = mean_motion * t + phase0
        ca, sa = math.cos(a), math.sin(a)
        for k in range(3):
            R[k] = radius * (C_eci_I[k, 0] * ca + C_eci_I[k, 1] * sa)
        lon = greenwich0 + omega_earth * t + dipole_longitude
        m[0], m[1], m[2] = -earth_dipole * st * math.cos(lon), -earth_dipole * st * math.sin(lon), -earth_dipole * ct
        mR = m[0] * R[0] + m[1] * R[1] + m[2] * R[2]
        for k in range(3):
            B[k] = MU0_OVER_4PI * (3.0 * R[k] * mR * i5 - m[k] * i3)
        for k in range(3):   # back to frame I: C^T B
            out[i, k] = C_eci_I[0, k] * B[0] + C_eci_I[1, k] * B[1] + C_eci_I[2, k] * B[2]


@jit
def angular_momentum(X, mass, inertia):
    """``L = Σ_j [m_j r_j × ṙ_j + C^{I/B_j} (J_j ω_j + h_j)]`` (paper eq. 3-3), frame I."""
    L = np.zeros(3)
    C = np.empty((3, 3))
    b = np.empty(3)
    for j in range(X.shape[1]):
        r, v, w, h = X[0, j], X[1, j], X[3, j], X[4, j]
        L[0] += mass[j] * (r[1] * v[2] - r[2] * v[1])
        L[1] += mass[j] * (r[2] * v[0] - r[0] * v[2])
        L[2] += mass[j] * (r[0] * v[1] - r[1] * v[0])
        dcm_from_mrp1(X[2, j], C)
        J = inertia[j]
        for i in range(3):
            b[i] = J[i, 0] * w[0] + J[i, 1] * w[1] + J[i, 2] * w[2] + h[i]
        for i in range(3):
            L[i] += C[0, i] * b[0] + C[1, i] * b[1] + C[2, i] * b[2]
    return L


@jit
def plant_outputs(X, mu_sin, mu_cos, mu_dc, mass, inertia, L, P, f, tau):
    """The plant's published quantities, in place: L (:func:`angular_momentum`), P = Σ m_j ṙ_j and
    the cycle-averaged EM force and torque f, tau (n, 3), frame I."""
    L[:] = angular_momentum(X, mass, inertia)
    P[:] = 0.0
    for j in range(X.shape[1]):
        for i in range(3):
            P[i] += mass[j] * X[1, j, i]
    n = X.shape[1]
    sets = np.empty((3, n, 3))
    weights = np.empty(3)
    dipole_sets(0.0, AVERAGED, 0.0, mu_sin, mu_cos, mu_dc, sets, weights)
    pair_force_torque(X[0], sets, sets, weights, f, tau)


# -- rows of satellites (the numpy-facing functions' work) ---------------------------------------
@jit
def dcm_from_mrp_rows(sigma, out):
    for j in range(sigma.shape[0]):
        dcm_from_mrp1(sigma[j], out[j])


@jit
def mrp_rate_rows(sigma, omega, out):
    for j in range(sigma.shape[0]):
        mrp_rate1(sigma[j], omega[j], out[j])


@jit
def gravity_gradient_torque_rows(o_B, inertia, mean_motion, out):
    for j in range(o_B.shape[0]):
        gravity_gradient_torque1(o_B[j], inertia[j], mean_motion, out[j])


@jit
def magnetic_torque_rows(mu, B, out):
    for j in range(mu.shape[0]):
        magnetic_torque1(mu[j], B, out[j])


@jit
def tidal_acceleration_rows(r, o, mean_motion, out):
    for j in range(r.shape[0]):
        tidal_acceleration1(r[j], o, mean_motion, out[j])


# -- dipole interaction --------------------------------------------------------------------------
@jit
def pair_geometry(r, j, k):
    """``r_jk = r_j − r_k`` as (R0, R1, R2) and its inverse powers 1/d², 1/d³, 1/d⁵."""
    R0, R1, R2 = r[j, 0] - r[k, 0], r[j, 1] - r[k, 1], r[j, 2] - r[k, 2]
    i2 = 1.0 / (R0 * R0 + R1 * R1 + R2 * R2)
    i3 = math.sqrt(i2) * i2
    return R0, R1, R2, i2, i3, i3 * i2


@jit
def pair_force_torque(r, mu_k, mu_j, weights, f, tau):
    """Force and torque on each satellite j, ``Σ_s w_s Σ_{k≠j} F(μ_k^s, μ_j^s, r_jk)`` and
    ``Σ_s w_s Σ_{k≠j} μ_j^s × B(μ_k^s, r_jk)``, for S dipole sets (S, n, 3); into f, tau (n, 3)."""
    n = r.shape[0]
    f[:] = 0.0
    tau[:] = 0.0
    for j in range(n):
        for k in range(n):
            if k == j:
                continue
            R0, R1, R2, i2, i3, i5 = pair_geometry(r, j, k)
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
                f[j, 0] += cf * (cr * R0 + ar * b0 + br * a0)
                f[j, 1] += cf * (cr * R1 + ar * b1 + br * a1)
                f[j, 2] += cf * (cr * R2 + ar * b2 + br * a2)
                B0 = MU0_OVER_4PI * (3.0 * ar * i5 * R0 - i3 * a0)
                B1 = MU0_OVER_4PI * (3.0 * ar * i5 * R1 - i3 * a1)
                B2 = MU0_OVER_4PI * (3.0 * ar * i5 * R2 - i3 * a2)
                tau[j, 0] += w * (b1 * B2 - b2 * B1)
                tau[j, 1] += w * (b2 * B0 - b0 * B2)
                tau[j, 2] += w * (b0 * B1 - b1 * B0)


@jit
def phi_matrix(R0, R1, R2, i3, i5, out):
    """Φ(r) = (μ0/4π)(3 r rᵀ/d⁵ − E/d³) into out (3, 3): the field B = Φ(r) a."""
    R = (R0, R1, R2)
    for i in range(3):
        for p in range(3):
            out[i, p] = MU0_OVER_4PI * 3.0 * R[i] * R[p] * i5
        out[i, i] -= MU0_OVER_4PI * i3


@jit
def gamma_times(R0, R1, R2, i2, i5, b, out):
    """Γ(r)[·, ·, b] into out (3, 3), Γ_ipq = (3μ0/4π)/d⁵ (r_i δ_pq + r_p δ_iq + r_q δ_ip
    − 5 r_i r_p r_q/d²), fully symmetric, so that F(a, b, r) = Γ(r)[·, ·, b] a."""
    R = (R0, R1, R2)
    rb = R0 * b[0] + R1 * b[1] + R2 * b[2]
    c = 3.0 * MU0_OVER_4PI * i5
    for i in range(3):
        for p in range(3):
            out[i, p] = c * (R[i] * b[p] + R[p] * b[i] - 5.0 * R[i] * R[p] * rb * i2)
        out[i, i] += c * rb


@jit
def pair_forms(r, phi, gamma):
    """Φ(r_jk) into phi (n, n, 3, 3) and Γ(r_jk) into gamma (n, n, 3, 3, 3), zero for j = k."""
    n = r.shape[0]
    phi[:] = 0.0
    gamma[:] = 0.0
    e = np.zeros(3)
    G = np.empty((3, 3))
    for j in range(n):
        for k in range(n):
            if k == j:
                continue
            R0, R1, R2, i2, i3, i5 = pair_geometry(r, j, k)
            phi_matrix(R0, R1, R2, i3, i5, phi[j, k])
            for q in range(3):
                e[:] = 0.0
                e[q] = 1.0
                gamma_times(R0, R1, R2, i2, i5, e, G)
                gamma[j, k, :, :, q] = G


@jit
def set_jacobians(r, sets, Jf, Jt):
    """Jacobians of each dipole set's force and torque on every satellite, into Jf, Jt
    (S, n, 3, n, 3), ``[s, j, i, k, p] = ∂(·)_j,i / ∂s_k,p`` for sets (S, n, 3):
    ``∂f_j/∂s_k = Γ_jk[·, ·, s_j]`` (k ≠ j), ``∂f_j/∂s_j = Σ_k Γ_jk[·, s_k, ·]``,
    ``∂τ_j/∂s_k = s~_j Φ_jk`` (k ≠ j), ``∂τ_j/∂s_j = −B~_j`` with ``B_j = Σ_k Φ_jk s_k``."""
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
def set_hessian(r, alpha, beta, H):
    """Hessian (3n × 3n) of ``Σ_j α_j·f_j(s) + β_j·τ_j(s)`` for one dipole set, into H.

    The sum is ``Σ_{j,k} s_kᵀ W_jk s_j`` with ``W_jk = Γ_jk[α_j, ·, ·] + Φ_jk β~_j``; W_jk enters
    block (k, j) and its transpose block (j, k).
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


@jit
def pair_force_torque_sets(r, mu_k, mu_j, f, tau):
    """:func:`pair_force_torque` of each set separately: f, tau (S, n, 3)."""
    one = np.ones(1)
    for s in range(mu_k.shape[0]):
        pair_force_torque(r, mu_k[s:s + 1], mu_j[s:s + 1], one, f[s], tau[s])


@jit
def closest_pair(r):
    """(distance, j, k) of the closest pair, j < k."""
    best, bj, bk = np.inf, 0, 1
    n = r.shape[0]
    for j in range(n):
        for k in range(j + 1, n):
            d = math.sqrt((r[j, 0] - r[k, 0]) ** 2 + (r[j, 1] - r[k, 1]) ** 2 + (r[j, 2] - r[k, 2]) ** 2)
            if d < best:
                best, bj, bk = d, j, k
    return best, bj, bk


# -- the plant's equations of motion -------------------------------------------------------------
@jit
def dipole_sets(t, em_mode, omega_f, mu_sin, mu_cos, mu_dc, sets, weights):
    """Dipole sets and weights of the EM model at time t; returns the dipoles acting on B_e.

    Averaged: sets (μs, μc, μdc) with weights (½, ½, 1); instantaneous: the single set
    ``μ(t) = μs sin ω_f t + μc cos ω_f t + μdc``. All-zero sets get weight 0 (skipped, exactly).
    """
    if em_mode == INSTANTANEOUS:
        st, ct = math.sin(omega_f * t), math.cos(omega_f * t)
        for j in range(mu_sin.shape[0]):
            for i in range(3):
                sets[0, j, i] = mu_sin[j, i] * st + mu_cos[j, i] * ct + mu_dc[j, i]
        weights[0], weights[1], weights[2] = 1.0, 0.0, 0.0
        return sets[0]
    weights[0], weights[1], weights[2] = 0.0, 0.0, 0.0
    for j in range(mu_sin.shape[0]):
        for i in range(3):
            sets[0, j, i], sets[1, j, i], sets[2, j, i] = mu_sin[j, i], mu_cos[j, i], mu_dc[j, i]
            if mu_sin[j, i] != 0.0:
                weights[0] = 0.5
            if mu_cos[j, i] != 0.0:
                weights[1] = 0.5
            if mu_dc[j, i] != 0.0:
                weights[2] = 1.0
    return sets[2]


@jit
def rates(t, X, mu_sin, mu_cos, mu_dc, hdot, mass, inertia, inertia_inv, wheels, em_mode, omega_f,
          f_ideal, tau_ideal, gravity_gradient, mean_motion, phase0, geomagnetic, B_N, dX):
    """Time derivative dX (5, n, 3) of X = (r, ṙ, σ, ω, h) at t (paper eqs. 1, 3, 5).

    ``em_mode`` IDEAL applies ``f_ideal``, ``tau_ideal`` (frame I) instead of the dipole model;
    ``B_N`` (3,) is the geomagnetic field at t, used if ``geomagnetic``; ``wheels`` (n,) is 1 for
    satellites with wheels.
    """
    n = X.shape[1]
    f = np.empty((n, 3))
    tau = np.empty((n, 3))
    sets = np.empty((3, n, 3))
    weights = np.empty(3)
    if em_mode == IDEAL:
        f[:] = f_ideal
        tau[:] = tau_ideal
        mu_now = mu_dc
    else:
        mu_now = dipole_sets(t, em_mode, omega_f, mu_sin, mu_cos, mu_dc, sets, weights)
        pair_force_torque(X[0], sets, sets, weights, f, tau)
    a = mean_motion * t + phase0
    o = np.empty(3)
    o[0], o[1], o[2] = math.cos(a), math.sin(a), 0.0
    C = np.empty((3, 3))
    v3 = np.empty(3)
    tq = np.empty(3)
    o_B = np.empty(3)
    for j in range(n):
        r, v, s, w, h = X[0, j], X[1, j], X[2, j], X[3, j], X[4, j]
        dcm_from_mrp1(s, C)
        for i in range(3):
            dX[0, j, i] = v[i]
            dX[1, j, i] = f[j, i] / mass[j]
        if gravity_gradient:
            tidal_acceleration1(r, o, mean_motion, v3)
            for i in range(3):
                dX[1, j, i] += v3[i]
        mrp_rate1(s, w, dX[2, j])
        J = inertia[j]
        for i in range(3):   # τ_B − ḣ − ω × (J ω + h)
            dX[4, j, i] = hdot[j, i] * wheels[j]
            v3[i] = J[i, 0] * w[0] + J[i, 1] * w[1] + J[i, 2] * w[2] + h[i]
        for i in range(3):
            tq[i] = C[i, 0] * tau[j, 0] + C[i, 1] * tau[j, 1] + C[i, 2] * tau[j, 2] - dX[4, j, i]
        tq[0] -= w[1] * v3[2] - w[2] * v3[1]
        tq[1] -= w[2] * v3[0] - w[0] * v3[2]
        tq[2] -= w[0] * v3[1] - w[1] * v3[0]
        if gravity_gradient:
            for i in range(3):
                o_B[i] = C[i, 0] * o[0] + C[i, 1] * o[1] + C[i, 2] * o[2]
            gravity_gradient_torque1(o_B, J, mean_motion, v3)
            for i in range(3):
                tq[i] += v3[i]
        if geomagnetic:   # C (μ × B_e)
            magnetic_torque1(mu_now[j], B_N, v3)
            for i in range(3):
                tq[i] += C[i, 0] * v3[0] + C[i, 1] * v3[1] + C[i, 2] * v3[2]
        Ji = inertia_inv[j]
        for i in range(3):
            dX[3, j, i] = Ji[i, 0] * tq[0] + Ji[i, 1] * tq[1] + Ji[i, 2] * tq[2]


@jit
def _stage(out, X, a, k):
    """out = X + a·k over all elements."""
    o, x, d = out.reshape(-1), X.reshape(-1), k.reshape(-1)
    for i in range(o.shape[0]):
        o[i] = x[i] + a * d[i]


@jit
def rk4(t0, X, mu_sin, mu_cos, mu_dc, hdot, mass, inertia, inertia_inv, wheels, em_mode, omega_f,
        f_ideal, tau_ideal, gravity_gradient, mean_motion, phase0, geomagnetic, B_stages, h, min_distance,
        X_mean):
    """Classical RK4 in ``B_stages.shape[0]`` equal substeps h from t0, in place on X.

    Substep i starts at ``t0 + i·h``; ``B_stages[i]`` holds B_e at its start, middle and end.
    MRPs switch to the shadow set after each substep. ``X_mean`` receives the state's mean over the
    substeps (trapezoidal rule on their ends; σ_j its end value if it switched sets). Returns
    (OK, 0, 0, 0.0), or (TOO_CLOSE, j, k, distance) after the first substep that brings a pair
    below ``min_distance``.
    """
    k1, k2, k3, k4, Y = (np.empty_like(X), np.empty_like(X), np.empty_like(X), np.empty_like(X),
                         np.empty_like(X))
    x, d1, d2, d3, d4 = X.reshape(-1), k1.reshape(-1), k2.reshape(-1), k3.reshape(-1), k4.reshape(-1)
    N = B_stages.shape[0]
    xm = X_mean.reshape(-1)
    for e in range(x.shape[0]):
        xm[e] = 0.5 * x[e]
    switched = np.zeros(X.shape[1], dtype=np.bool_)
    for i in range(N):
        t = t0 + i * h
        rates(t, X, mu_sin, mu_cos, mu_dc, hdot, mass, inertia, inertia_inv, wheels, em_mode, omega_f,
              f_ideal, tau_ideal, gravity_gradient, mean_motion, phase0, geomagnetic, B_stages[i, 0], k1)
        _stage(Y, X, 0.5 * h, k1)
        rates(t + 0.5 * h, Y, mu_sin, mu_cos, mu_dc, hdot, mass, inertia, inertia_inv, wheels, em_mode,
              omega_f, f_ideal, tau_ideal, gravity_gradient, mean_motion, phase0, geomagnetic, B_stages[i, 1], k2)
        _stage(Y, X, 0.5 * h, k2)
        rates(t + 0.5 * h, Y, mu_sin, mu_cos, mu_dc, hdot, mass, inertia, inertia_inv, wheels, em_mode,
              omega_f, f_ideal, tau_ideal, gravity_gradient, mean_motion, phase0, geomagnetic, B_stages[i, 1], k3)
        _stage(Y, X, h, k3)
        rates(t + h, Y, mu_sin, mu_cos, mu_dc, hdot, mass, inertia, inertia_inv, wheels, em_mode, omega_f,
              f_ideal, tau_ideal, gravity_gradient, mean_motion, phase0, geomagnetic, B_stages[i, 2], k4)
        for e in range(x.shape[0]):
            x[e] += (h / 6.0) * (d1[e] + 2.0 * d2[e] + 2.0 * d3[e] + d4[e])
        for j in range(X.shape[1]):
            s = X[2, j]
            s2 = s[0] * s[0] + s[1] * s[1] + s[2] * s[2]
            if s2 > 1.0:
                switched[j] = True
                for c in range(3):
                    s[c] = -s[c] / s2
        weight = 0.5 if i == N - 1 else 1.0
        for e in range(x.shape[0]):
            xm[e] += weight * x[e]
        dist, j, k = closest_pair(X[0])
        if dist < min_distance:
            return TOO_CLOSE, j, k, dist
    for e in range(x.shape[0]):
        xm[e] /= N
    for j in range(X.shape[1]):
        if switched[j]:
            for c in range(3):
                X_mean[2, j, c] = X[2, j, c]
    return OK, 0, 0, 0.0
