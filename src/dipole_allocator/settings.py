"""Settings of the dipole allocation: each with its default, unit and description (one home)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from orbit_plant.declared import parameter
from orbit_plant.errors import ModelInputError

MIN_NORM, MIN_TORQUE = 0, 1
MAX_RESTARTS = 100   # upper bound of ``restarts``: a failing step costs at most this many cold starts


@dataclass(frozen=True)
class AllocatorSettings:
    """What a user may choose of the allocation (FMU parameters of ``DipoleAllocator``)."""

    objective: int = parameter(MIN_NORM, None, "0: minimum dipole norm subject to forces and torques "
                                               "(proposed law); 1: minimum generated torque subject to forces "
                                               "(conventional law)")
    mu_max: float = parameter(1e6, "A.m2", "largest peak dipole of any coil axis, sqrt(mu_sin^2 + mu_cos^2)")
    tolerance: float = parameter(1e-9, "1", "largest accepted relative constraint error")
    restarts: int = parameter(16, None, f"seeded random restarts tried after the warm start fails "
                                        f"(0 to {MAX_RESTARTS})")
    seed: int = parameter(0, None, "seed of the restarts' random number generator")
    stop_on_failure: bool = parameter(False, None, "return fmi2Error instead of holding the last solution")

    def validate(self) -> None:
        """Raise :class:`~orbit_plant.errors.ModelInputError` for unusable settings."""
        if self.objective not in (MIN_NORM, MIN_TORQUE):
            raise ModelInputError(f"objective = {self.objective} must be 0 (minimum dipole norm) or 1 (minimum torque)")
        if not (np.isfinite(self.mu_max) and self.mu_max > 0.0):
            raise ModelInputError(f"mu_max = {self.mu_max!r} A.m2 must be finite and positive")
        if not (np.isfinite(self.tolerance) and 0.0 < self.tolerance < 1.0):
            raise ModelInputError(f"tolerance = {self.tolerance!r} must lie in (0, 1)")
        if not 0 <= self.restarts <= MAX_RESTARTS:
            raise ModelInputError(f"restarts = {self.restarts} must lie in 0..{MAX_RESTARTS}")
        if self.seed < 0:
            raise ModelInputError(f"seed = {self.seed} must be non-negative")
