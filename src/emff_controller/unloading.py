"""Momentum unloading by the chief's magnetorquers (paper eq. 4-2-5).

The chief adds a DC dipole ``μdc = k_DC / (B_e·B_e) · (h × B_e)`` with h and B_e in frame I. Its
torque with the Earth's field, ``μdc × B_e = −k_DC h_⊥`` (h_⊥ the part of h normal to B_e), bleeds
momentum out of the formation; the null-space controller then spreads the loss over all wheels.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from orbit_plant.attitude import cross, dcm_from_mrp
from orbit_plant.declared import parameter
from orbit_plant.errors import ModelInputError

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


def unloading_dipole(h_B: np.ndarray, sigma: np.ndarray, B_earth_I: np.ndarray, chief: int,
                     k_dc: float = PAPER_K_DC) -> np.ndarray:
    """DC dipoles (n, 3), A·m², frame I: non-zero only for ``chief`` (0-based index); ``h_B`` (n, 3)
    wheel momenta (N·m·s, body frames), ``B_earth_I`` (3,) the geomagnetic field (T, frame I)."""
    mu = np.zeros_like(h_B)
    b2 = float(B_earth_I @ B_earth_I)
    if b2 > 0.0:
        h_I = dcm_from_mrp(sigma[chief]).T @ h_B[chief]
        mu[chief] = k_dc / b2 * cross(h_I, B_earth_I)
    return mu
