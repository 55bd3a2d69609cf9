"""Settings of the dipole allocation: each with its default, unit and description (one home)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from modelbase.declared import declared_as, parameter
from modelbase.errors import ModelInputError
from orbit_plant.multiplexing import Multiplexing
from orbit_plant.parameters import PlantParams, check_ac_frequency

MIN_NORM, MIN_TORQUE = 0, 1
AS_SOLVED, CANCEL_DRIFT = 0, 1   # ac_phase: the solver's phase, or the one minimising the geomagnetic drift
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
    ac_phase: int = parameter(AS_SOLVED, None, "common AC phase of the output dipoles: 0 as solved; 1 rotated to "
                                               "minimise the geomagnetic mean-rate drift sum_j |dH_j|^2 "
                                               "(needs B_earth, ac_frequency and geomagnetic_field)")
    ac_frequency: float = declared_as(PlantParams, "ac_frequency")
    geomagnetic_field: bool = declared_as(PlantParams, "geomagnetic_field",
                                          "whether the plant applies mu_j x B_e (shared with the plant): "
                                          "ac_phase = 1 rotates the dipoles only then")
    multiplexing: Multiplexing | None = field(default=None)
    """The AC frequencies and the satellites on each (:mod:`orbit_plant.multiplexing`), the plant's
    (``PlantParams.multiplexing``): structural, a build option, not an FMU parameter; None: one frequency."""

    def validate(self) -> None:
        """Raise :class:`~modelbase.errors.ModelInputError` for unusable settings."""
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
        if self.ac_phase not in (AS_SOLVED, CANCEL_DRIFT):
            raise ModelInputError(f"ac_phase = {self.ac_phase} must be 0 (as solved) or 1 (cancel the geomagnetic "
                                  f"mean-rate drift)")
        check_ac_frequency(self.ac_frequency)
        if self.ac_phase == CANCEL_DRIFT and self.multiplexing is not None and self.multiplexing.frequencies > 1:
            raise ModelInputError(f"ac_phase = {self.ac_phase} (cancel the geomagnetic mean-rate drift) needs one AC "
                                  f"frequency; this build has {self.multiplexing.frequencies}")
