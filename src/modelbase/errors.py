"""The project's model errors: the only exceptions an FMU reports as a user-facing ``fmi2Error``.

Anything else raised inside an FMI call is an internal error and is logged with its traceback.
Messages name the variable (``name[j,k]``, 1-based) and the satellite.
"""
from __future__ import annotations

import numpy as np


class ModelError(Exception):
    """Base of the errors that bad parameters, inputs or states cause (not defects)."""


class ModelInputError(ModelError):
    """A parameter, input or state is unusable; the message names the variable and satellite."""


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


def check_finite(name: str, values: np.ndarray) -> None:
    """Raise :class:`ModelInputError` naming the first non-finite element ``name[j,k]`` (1-based)."""
    if np.isfinite(values).all():
        return
    bad = np.argwhere(~np.isfinite(values))
    if bad.size:
        idx = ",".join(str(i + 1) for i in bad[0])
        raise ModelInputError(f"{name}[{idx}] = {float(values[tuple(bad[0])])!r} is not finite"
                              f" (satellite {bad[0][0] + 1})")
