"""Far-field magnetic dipole interaction between satellites (paper eqs. 8–10, 13–15).

For a dipole ``a`` at satellite k and ``b`` at satellite j, with ``r = r_j − r_k`` and ``d = |r|``:

    B(a, r) = (μ0/4π) (3 r (a·r) / d⁵ − a / d³)                          = Φ(r) a
    F(a, b, r) = (3μ0/4π) [(a·b) r + (a·r) b + (b·r) a − 5 (a·r)(b·r) r / d²] / d⁵ = Γ(r)[a, b]
    T(a, b, r) = b × B(a, r)

with Φ(r) = (μ0/4π)(3 r rᵀ/d⁵ − E/d³) and Γ_ipq = (3μ0/4π)/d⁵ (r_i δ_pq + r_p δ_iq + r_q δ_ip
− 5 r_i r_p r_q/d²), the same equations written as linear and bilinear forms.

F is the force and T the torque on b. Γ is fully symmetric, so F(a, b, r) = F(b, a, r) and, being
odd in r, Newton's third law holds pairwise: Σ_j f_j = 0. The torques do not cancel pairwise;
only Σ_j (r_j × f_j + τ_j) = 0 (shared/spec/model.md, "Electromagnetic interaction").

All vectors are in frame I, SI units (A·m², m, N, N·m, T). Arrays are indexed ``[j, k]`` for the
pair "field of k acting on j"; the diagonal (j = k) is zero. The sums over pairs run in the
compiled loops of :mod:`~orbit_plant.kernels`.
"""
from __future__ import annotations

import numpy as np

from . import kernels
from .errors import SeparationError


def separations(r_N: np.ndarray) -> np.ndarray:
    """Relative positions ``R[j, k] = r_j − r_k`` (n, n, 3), frame I."""
    return r_N[:, None, :] - r_N[None, :, :]


def check_separation(r_N: np.ndarray, min_distance: float) -> None:
    """Raise :class:`SeparationError` naming the closest offending pair (1-based in the message)."""
    d, j, k = kernels.closest_pair(np.ascontiguousarray(r_N, dtype=float))
    if d < min_distance:
        raise SeparationError(int(j), int(k), float(d), min_distance)


class PairGeometry:
    """Pair geometry of one configuration: positions, ``R[j, k] = r_j − r_k`` and the forms Φ, Γ.

    :meth:`force_torque` evaluates F and T directly from dot products in compiled loops (the
    plant's hot path, which needs none of the arrays below).
    :attr:`phi` (n, n, 3, 3) and :attr:`gamma` (n, n, 3, 3, 3), zero on the diagonal, are the same
    equations as linear and bilinear forms, built on first use for the allocator's Jacobians.
    """

    def __init__(self, r_N: np.ndarray):
        self.r_N = np.ascontiguousarray(r_N, dtype=float)
        self._R = self._phi = self._gamma = self._mean_separation = None

    @property
    def R(self) -> np.ndarray:
        """``R[j, k] = r_j − r_k`` (n, n, 3)."""
        if self._R is None:
            self._R = separations(self.r_N)
        return self._R

    @property
    def mean_separation(self) -> float:
        """Mean distance between distinct satellites (m)."""
        if self._mean_separation is None:
            n = self.r_N.shape[0]
            d = np.linalg.norm(self.R, axis=-1)
            self._mean_separation = float(d[~np.eye(n, dtype=bool)].mean())
        return self._mean_separation

    @property
    def phi(self) -> np.ndarray:
        """Φ(r_jk) with ``B[j, k] = Φ(r_jk) μ_k``."""
        if self._phi is None:
            self._forms()
        return self._phi

    @property
    def gamma(self) -> np.ndarray:
        """Γ(r_jk), fully symmetric, with ``F(μ_k, μ_j, r_jk) = Γ(r_jk)[μ_k, μ_j]``."""
        if self._gamma is None:
            self._forms()
        return self._gamma

    def _forms(self) -> None:
        n = self.r_N.shape[0]
        self._phi, self._gamma = np.empty((n, n, 3, 3)), np.empty((n, n, 3, 3, 3))
        kernels.pair_forms(self.r_N, self._phi, self._gamma)

    def field(self, mu_N: np.ndarray) -> np.ndarray:
        """Field at satellite j from satellite k's dipole, ``B[j, k] = Φ(r_jk) μ_k`` (n, n, 3)."""
        return np.einsum("jkpq,kq->jkp", self.phi, mu_N)

    def force_torque(self, mu_k: np.ndarray, mu_j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Force and torque on each satellite j, ``Σ_k F(μ_k, μ'_j)`` and ``Σ_k μ'_j × B(μ_k)``.

        ``mu_k`` supplies the source dipoles and ``mu_j`` the dipoles acted on, shape (..., n, 3)
        (a leading axis evaluates several dipole sets in one call); for a physical dipole set they
        are the same array. Returns (f_N, tau_N) of the same shape, frame I.
        """
        mu_k, mu_j = np.broadcast_arrays(np.asarray(mu_k, dtype=float), np.asarray(mu_j, dtype=float))
        shape = mu_k.shape
        a = np.ascontiguousarray(mu_k.reshape((-1,) + shape[-2:]))
        b = np.ascontiguousarray(mu_j.reshape((-1,) + shape[-2:]))
        f, tau = np.empty_like(a), np.empty_like(a)
        kernels.pair_force_torque_sets(self.r_N, a, b, f, tau)
        return f.reshape(shape), tau.reshape(shape)


def averaged_force_torque(geometry: PairGeometry, mu_sin: np.ndarray, mu_cos: np.ndarray,
                          mu_dc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First-order averaged force and torque (paper eqs. 13–15), frame I.

    ``f_j = Σ_k [½ F(μs_k, μs_j) + ½ F(μc_k, μc_j) + F(μdc_k, μdc_j)]``; AC×DC and sin×cos
    products average to zero over a multiple of π/ω_f. Torque likewise.
    """
    n = geometry.r_N.shape[0]
    sets, weights = np.empty((3, n, 3)), np.empty(3)
    kernels.dipole_sets(0.0, kernels.AVERAGED, 0.0, *(np.ascontiguousarray(m, dtype=float)
                                                       for m in (mu_sin, mu_cos, mu_dc)), sets, weights)
    f, tau = np.empty((n, 3)), np.empty((n, 3))
    kernels.pair_force_torque(geometry.r_N, sets, sets, weights, f, tau)
    return f, tau


def dipole_at(t: float, ac_frequency: float, mu_sin: np.ndarray, mu_cos: np.ndarray,
              mu_dc: np.ndarray) -> np.ndarray:
    """Instantaneous dipoles ``μ_j(t) = μs_j sin(ω_f t) + μc_j cos(ω_f t) + μdc_j`` (n, 3), frame I."""
    mu = [np.ascontiguousarray(m, dtype=float) for m in (mu_sin, mu_cos, mu_dc)]
    sets, weights = np.empty((3,) + mu[0].shape), np.empty(3)
    return kernels.dipole_sets(float(t), kernels.INSTANTANEOUS, float(ac_frequency), *mu, sets, weights).copy()


def instantaneous_force_torque(geometry: PairGeometry, mu_N: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Force and torque on each satellite for instantaneous dipoles ``mu_N`` (n, 3), frame I."""
    return geometry.force_torque(mu_N, mu_N)
