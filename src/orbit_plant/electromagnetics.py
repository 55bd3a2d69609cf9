"""Far-field magnetic dipole interaction between satellites (paper eqs. 8–10, 13–15).

For a dipole ``a`` at satellite k and ``b`` at satellite j, with ``r = r_j − r_k`` and ``d = |r|``:

    B(a, r) = Φ(r) a,          Φ(r) = (μ0/4π) (3 r rᵀ / d⁵ − E / d³)
    F(a, b, r) = Γ(r)[a, b],   Γ_ipq = (3μ0/4π) / d⁵ (r_i δ_pq + r_p δ_iq + r_q δ_ip − 5 r_i r_p r_q / d²)
    T(a, b, r) = b × B(a, r)

F is the force and T the torque on b. Γ is fully symmetric, so F(a, b, r) = F(b, a, r) and, being
odd in r, Newton's third law holds pairwise: Σ_j f_j = 0. The torques do not cancel pairwise;
only Σ_j (r_j × f_j + τ_j) = 0 (shared/spec/model.md, "Electromagnetic interaction").

All vectors are in frame I, SI units (A·m², m, N, N·m, T). Arrays are indexed ``[j, k]`` for the
pair "field of k acting on j"; the diagonal (j = k) is zero.
"""
from __future__ import annotations

import numpy as np

MU0_OVER_4PI = 1e-7  # T·m/A


class SeparationError(ValueError):
    """Two satellites are closer than the far-field model's minimum distance."""

    def __init__(self, j: int, k: int, distance: float, min_distance: float):
        self.pair = (j, k)
        super().__init__(
            f"satellites {j + 1} and {k + 1} are {distance:.6g} m apart, below min_distance = "
            f"{min_distance:.6g} m where the far-field dipole model is invalid")


def separations(r_N: np.ndarray) -> np.ndarray:
    """Relative positions ``R[j, k] = r_j − r_k`` (n, n, 3), frame I."""
    return r_N[:, None, :] - r_N[None, :, :]


def check_separation(r_N: np.ndarray, min_distance: float) -> None:
    """Raise :class:`SeparationError` naming the closest offending pair (1-based in the message)."""
    n = r_N.shape[0]
    d = np.linalg.norm(separations(r_N), axis=-1) + np.diag(np.full(n, np.inf))
    j, k = np.unravel_index(np.argmin(d), d.shape)
    if d[j, k] < min_distance:
        j, k = sorted((int(j), int(k)))
        raise SeparationError(j, k, float(d[j, k]), min_distance)


class PairGeometry:
    """Field matrices Φ (n, n, 3, 3) and force tensors Γ (n, n, 3, 3, 3) for one configuration.

    Both are zero on the diagonal. Built once per configuration and reused for every dipole
    set (sine, cosine and DC parts; the allocator's Jacobians).
    """

    __slots__ = ("phi", "gamma")

    def __init__(self, r_N: np.ndarray):
        n = r_N.shape[0]
        R = separations(r_N)
        d2 = np.einsum("jki,jki->jk", R, R)
        d2[np.arange(n), np.arange(n)] = np.inf  # zero self-interaction
        inv_d2 = 1.0 / d2
        inv_d3 = np.sqrt(inv_d2) * inv_d2
        inv_d5 = inv_d3 * inv_d2
        eye = np.eye(3)
        rr = R[..., :, None] * R[..., None, :]
        self.phi = MU0_OVER_4PI * (3.0 * rr * inv_d5[..., None, None] - eye * inv_d3[..., None, None])
        c = 3.0 * MU0_OVER_4PI * inv_d5[..., None, None, None]
        g = (R[..., :, None, None] * eye[None, None, None, :, :]
             + R[..., None, :, None] * eye[None, None, :, None, :]
             + R[..., None, None, :] * eye[None, None, :, :, None]
             - 5.0 * inv_d2[..., None, None, None] * R[..., :, None, None] * rr[..., None, :, :])
        self.gamma = c * g

    def field(self, mu_N: np.ndarray) -> np.ndarray:
        """Field at satellite j from satellite k's dipole, ``B[j, k] = Φ(r_jk) μ_k`` (n, n, 3)."""
        return np.einsum("jkpq,kq->jkp", self.phi, mu_N)

    def force_torque(self, mu_k: np.ndarray, mu_j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Force and torque on each satellite j, ``Σ_k F(μ_k, μ'_j)`` and ``Σ_k μ'_j × B(μ_k)``.

        ``mu_k`` supplies the source dipoles and ``mu_j`` the dipoles acted on (both (n, 3)); for a
        physical dipole set they are the same array. Returns (f_N, tau_N), each (n, 3).
        """
        f = np.einsum("jkipq,kp,jq->ji", self.gamma, mu_k, mu_j)
        b = np.einsum("jkpq,kq->jp", self.phi, mu_k)
        return f, np.cross(mu_j, b)


def averaged_force_torque(geometry: PairGeometry, mu_sin: np.ndarray, mu_cos: np.ndarray,
                          mu_dc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First-order averaged force and torque (paper eqs. 13–15), frame I.

    ``f_j = Σ_k [½ F(μs_k, μs_j) + ½ F(μc_k, μc_j) + F(μdc_k, μdc_j)]``; AC×DC and sin×cos
    products average to zero over a multiple of π/ω_f. Torque likewise.
    """
    fs, ts = geometry.force_torque(mu_sin, mu_sin)
    fc, tc = geometry.force_torque(mu_cos, mu_cos)
    fd, td = geometry.force_torque(mu_dc, mu_dc)
    return 0.5 * (fs + fc) + fd, 0.5 * (ts + tc) + td


def dipole_at(t: float, ac_frequency: float, mu_sin: np.ndarray, mu_cos: np.ndarray,
              mu_dc: np.ndarray) -> np.ndarray:
    """Instantaneous dipoles ``μ_j(t) = μs_j sin(ω_f t) + μc_j cos(ω_f t) + μdc_j`` (n, 3), frame I."""
    wt = ac_frequency * t
    return mu_sin * np.sin(wt) + mu_cos * np.cos(wt) + mu_dc


def instantaneous_force_torque(geometry: PairGeometry, mu_N: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Force and torque on each satellite for instantaneous dipoles ``mu_N`` (n, 3), frame I."""
    return geometry.force_torque(mu_N, mu_N)
