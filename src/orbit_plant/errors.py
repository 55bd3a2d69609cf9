"""The EMFF physics' model error: satellites closer than the force model allows (a
:class:`~modelbase.errors.ModelError`, so an FMU reports it as a user-facing ``fmi2Error``)."""
from __future__ import annotations

from modelbase.errors import ModelError


class SeparationError(ModelError):
    """Two satellites are closer than the far-field model's minimum distance, or (``coils``: their
    coil radii a_j, a_k) than a_j + a_k, where the near-field model's coils would reach into each
    other's bounding sphere."""

    def __init__(self, j: int, k: int, distance: float, min_distance: float, coils: tuple | None = None):
        """``min_distance`` the limit (m), in the coils' case a_j + a_k with ``coils = (a_j, a_k)``."""
        self.pair = (j, k)
        limit = (f"min_distance = {min_distance:.6g} m where the far-field dipole model is invalid" if coils is None
                 else f"coil_radius[{j + 1}] + coil_radius[{k + 1}] = {coils[0]:.6g} + {coils[1]:.6g} m where "
                      f"their coils' bounding spheres overlap (near-field model)")
        super().__init__(f"satellites {j + 1} and {k + 1} are {distance:.6g} m apart, below {limit}")
