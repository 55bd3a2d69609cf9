"""Momentum unloading by the chief's magnetorquers (paper eq. 4-2-5).

The chief adds a DC dipole ``μdc = k_DC / (B_e·B_e) · (h × B_e)`` with h and B_e in frame I. Its
torque with the Earth's field, ``μdc × B_e = −k_DC h_⊥`` (h_⊥ the part of h normal to B_e), bleeds
momentum out of the formation; the null-space controller then spreads the loss over all wheels.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from modelbase.compiled import jit
from modelbase.declared import parameter
from modelbase.errors import ModelInputError
from orbit_plant.attitude import cross1, dcm_from_mrp1

from .kinematics import state_arrays

PAPER_K_DC = 0.02
"""The paper's unloading gain k_DC (1/s, Sec. V-C), the default of :class:`UnloadingParams`."""


@dataclass(frozen=True, kw_only=True)
class UnloadingParams:
    """Which satellite unloads, and how fast."""

    chief: int = parameter(unit=None, description="satellite that unloads (1-based; default n, the paper's "
                                                  "satellite 5)", default_for=lambda n: n)
    k_dc: float = parameter(PAPER_K_DC, "1/s", "unloading gain k_DC")

    def validate(self, n: int) -> None:
        """Raise :class:`ModelInputError` for settings unusable in a formation of n satellites."""
        if not 1 <= self.chief <= n:
            raise ModelInputError(f"chief = {self.chief} must lie in 1..{n}")
        if not (np.isfinite(self.k_dc) and self.k_dc >= 0.0):
            raise ModelInputError(f"k_dc = {self.k_dc!r} 1/s must be finite and non-negative")


@jit
def unloading_dipole_into(h_B, sigma_BI, B_earth_I, chief, k_dc, mu_dc_I):
    """The unloading dipole ``k_DC / (B_e·B_e) · (h_I × B_e)`` of satellite ``chief``, zero elsewhere
    and when B_e = 0, in place.

    Parameters
    ----------
    h_B, sigma_BI : ndarray (n, 3)
        Wheel momenta, N·m·s, body frames; MRPs of B_j relative to I.
    B_earth_I : ndarray (3,)
        The geomagnetic field, T, frame I.
    chief : int
        The unloading satellite, 0-based.
    k_dc : float
        Gain k_DC, 1/s.
    mu_dc_I : ndarray (n, 3)
        Receives the DC dipoles, A·m², frame I.
    """
    mu_dc_I[:] = 0.0
    B = B_earth_I
    b2 = B[0] * B[0] + B[1] * B[1] + B[2] * B[2]
    if b2 > 0.0:
        C_BI = np.empty((3, 3))
        h_I = np.empty(3)
        dcm_from_mrp1(sigma_BI[chief], C_BI)
        h_chief_B = h_B[chief]
        for i in range(3):                   # C^{I/B} h_B
            h_I[i] = C_BI[0, i] * h_chief_B[0] + C_BI[1, i] * h_chief_B[1] + C_BI[2, i] * h_chief_B[2]
        cross1(h_I, B, mu_dc_I[chief])
        gain = k_dc / b2
        for i in range(3):
            mu_dc_I[chief, i] *= gain


def unloading_dipole(h_B: np.ndarray, sigma: np.ndarray, B_earth_I: np.ndarray, chief: int,
                     k_dc: float = PAPER_K_DC) -> np.ndarray:
    """DC dipoles by :func:`unloading_dipole_into`: non-zero only for ``chief``.

    Parameters
    ----------
    h_B, sigma : array_like (n, 3)
        Wheel momenta, N·m·s, body frames; MRPs of B_j relative to I.
    B_earth_I : array_like (3,)
        The geomagnetic field, T, frame I.
    chief : int
        The unloading satellite, 0-based.
    k_dc : float
        Gain k_DC, 1/s.

    Returns
    -------
    mu_dc_I : ndarray (n, 3)
        A·m², frame I.
    """
    n = np.shape(h_B)[0]
    h_B, sigma = state_arrays(n, h_B, sigma)
    B = np.ascontiguousarray(B_earth_I, dtype=float)
    if B.shape != (3,):
        raise ModelInputError(f"B_earth_I has shape {B.shape}, expected (3,)")
    if not 0 <= chief < n:
        raise ModelInputError(f"chief = {chief} is not a satellite index 0..{n - 1}")
    mu = np.empty((n, 3))
    unloading_dipole_into(h_B, sigma, B, int(chief), float(k_dc), mu)
    return mu
