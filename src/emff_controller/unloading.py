"""Momentum unloading by the chief's magnetorquers (paper eq. 4-2-5).

The chief adds a DC dipole ``μdc = k_DC / (B_e·B_e) · (h × B_e)`` with h and B_e in frame I. Its
torque with the Earth's field, ``μdc × B_e = −k_DC h_⊥`` (h_⊥ the part of h normal to B_e), bleeds
momentum out of the formation; the null-space controller then spreads the loss over all wheels.
"""
from __future__ import annotations

import numpy as np

from orbit_plant.attitude import cross, dcm_from_mrp


def unloading_dipole(h_B: np.ndarray, sigma: np.ndarray, B_earth_N: np.ndarray, chief: int,
                     k_dc: float = 0.02) -> np.ndarray:
    """DC dipoles (n, 3), A·m², frame I: non-zero only for ``chief`` (0-based index)."""
    mu = np.zeros_like(h_B)
    b2 = float(B_earth_N @ B_earth_N)
    if b2 > 0.0:
        h_N = dcm_from_mrp(sigma[chief]).T @ h_B[chief]
        mu[chief] = k_dc / b2 * cross(h_N, B_earth_N)
    return mu
