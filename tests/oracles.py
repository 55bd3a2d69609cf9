"""Test-only oracles: the far-field dipole forms Φ and Γ in plain numpy, written independently of the
compiled loops from the formulas of :mod:`orbit_plant.electromagnetics` (frame I, SI units):

    Φ(r) = (μ0/4π)(3 r rᵀ/d⁵ − E/d³),            B(a, r) = Φ(r) a
    Γ_ipq(r) = (3μ0/4π)/d⁵ (r_i δ_pq + r_p δ_iq + r_q δ_ip − 5 r_i r_p r_q/d²),   F(a, b, r) = Γ(r)[a, b]

with ``r = r_j − r_k`` for the field of satellite k acting on j; the diagonal (j = k) is zero.
"""
import numpy as np

from orbit_plant.electromagnetics import MU0_OVER_4PI


def _pairs(r: np.ndarray):
    """``R[j, k] = r_j − r_k`` (n, n, 3), d = |R| with the diagonal set to 1, and the off-diagonal mask."""
    R = r[:, None, :] - r[None, :, :]
    off = ~np.eye(r.shape[0], dtype=bool)
    d = np.where(off, np.linalg.norm(R, axis=-1), 1.0)
    return R, d, off


def phi(r: np.ndarray) -> np.ndarray:
    """Φ(r_jk) (n, n, 3, 3) of positions r (n, 3), T·m/A per A·m², zero for j = k."""
    R, d, off = _pairs(r)
    E = np.eye(3)
    forms = MU0_OVER_4PI * (3.0 * R[..., :, None] * R[..., None, :] / d[..., None, None] ** 5
                            - E / d[..., None, None] ** 3)
    return forms * off[..., None, None]


def gamma(r: np.ndarray) -> np.ndarray:
    """Γ(r_jk) (n, n, 3, 3, 3) of positions r (n, 3), ``F(μ_k, μ_j, r_jk) = Γ(r_jk)[μ_k, μ_j]``."""
    R, d, off = _pairs(r)
    E = np.eye(3)
    terms = (np.einsum("jki,pq->jkipq", R, E) + np.einsum("jkp,iq->jkipq", R, E) + np.einsum("jkq,ip->jkipq", R, E)
             - 5.0 * np.einsum("jki,jkp,jkq->jkipq", R, R, R) / d[..., None, None, None] ** 2)
    return 3.0 * MU0_OVER_4PI * terms / d[..., None, None, None] ** 5 * off[..., None, None, None]


def field(r: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """Field at satellite j from satellite k's dipole, ``B[j, k] = Φ(r_jk) μ_k`` (n, n, 3), T."""
    return np.einsum("jkpq,kq->jkp", phi(r), mu)
