"""Parameters of the formation and the plant (SI units), with their validation."""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import NamedTuple

import numpy as np

from .electromagnetics import AVERAGED, INSTANTANEOUS
from .environment import Orbit
from .errors import ModelInputError


def validate_formation(mass: np.ndarray, inertia: np.ndarray, rw_count: int) -> None:
    """Counts, masses, inertias and wheel count of a formation, as every FMU checks them."""
    n = int(mass.shape[0])
    if mass.shape != (n,) or inertia.shape != (n, 3, 3):
        raise ModelInputError(f"inconsistent counts: mass has shape {mass.shape}, "
                              f"inertia {inertia.shape}, expected ({n},) and ({n}, 3, 3)")
    if n < 2:
        raise ModelInputError(f"an EMFF formation needs at least 2 satellites, got {n}")
    if not 1 <= rw_count <= n:
        raise ModelInputError(f"rw_count = {rw_count} must lie in 1..{n}")
    for j in range(n):
        m = mass[j]
        if not np.isfinite(m) or m <= 0.0:
            raise ModelInputError(f"mass[{j + 1}] = {float(m)!r} kg of satellite {j + 1} must be finite and positive")
        J = inertia[j]
        if not np.all(np.isfinite(J)):
            raise ModelInputError(f"inertia[{j + 1},*,*] of satellite {j + 1} is not finite")
        if not np.allclose(J, J.T, rtol=1e-12, atol=1e-12 * np.abs(J).max()):
            raise ModelInputError(f"inertia[{j + 1},*,*] of satellite {j + 1} is not symmetric")
        if np.linalg.eigvalsh(J).min() <= 0.0:
            raise ModelInputError(f"inertia[{j + 1},*,*] of satellite {j + 1} is not positive definite")


class PlantConstants(NamedTuple):
    """:class:`PlantParams` as the compiled equations of motion take them (one numba record)."""

    mass: np.ndarray          # (n,) kg
    inertia: np.ndarray       # (n, 3, 3) kg·m², body frames
    inertia_inv: np.ndarray   # (n, 3, 3) 1/(kg·m²), body frames
    wheels: np.ndarray        # (n,) 1.0 for satellites with wheels, else 0.0
    em_mode: int              # AVERAGED or INSTANTANEOUS
    omega_f: float            # AC frequency ω_f, rad/s
    gravity_gradient: bool    # tidal force and gravity-gradient torque
    mean_motion: float        # n, rad/s
    phase0: float             # angle of ô from I's x axis at t = 0, rad
    geomagnetic: bool         # μ_j × B_e torque
    min_distance: float       # m


@dataclass(frozen=True)
class PlantParams:
    """Physical parameters of the formation (SI units)."""

    mass: np.ndarray                       # (n,) kg
    inertia: np.ndarray                    # (n, 3, 3) kg·m², body frames, wheels' spin inertia excluded
    rw_count: int                          # wheels on satellites 1..rw_count
    orbit: Orbit = field(default_factory=Orbit)
    em_model: int = AVERAGED               # 0 averaged, 1 instantaneous
    ac_frequency: float = 8.0 * np.pi      # ω_f, rad/s
    gravity_gradient: bool = True          # tidal force and gravity-gradient torque
    geomagnetic_field: bool = False        # μ_j × B_e torque
    min_distance: float = 1.0              # m, far-field validity limit

    @property
    def n(self) -> int:
        return int(self.mass.shape[0])

    @cached_property
    def constants(self) -> PlantConstants:
        """These parameters as one record for the compiled loops, built once."""
        inertia = np.ascontiguousarray(self.inertia, dtype=float)
        return PlantConstants(
            mass=np.ascontiguousarray(self.mass, dtype=float), inertia=inertia, inertia_inv=np.linalg.inv(inertia),
            wheels=(np.arange(self.n) < self.rw_count).astype(float), em_mode=int(self.em_model),
            omega_f=float(self.ac_frequency), gravity_gradient=bool(self.gravity_gradient),
            mean_motion=float(self.orbit.mean_motion), phase0=float(self.orbit.phase0),
            geomagnetic=bool(self.geomagnetic_field), min_distance=float(self.min_distance))

    def validate(self) -> None:
        """Raise :class:`ModelInputError` for unusable parameters (names follow interfaces.md)."""
        validate_formation(self.mass, self.inertia, self.rw_count)
        o = self.orbit
        for name in ("altitude", "inclination", "raan", "arg_latitude0", "phase0", "greenwich0",
                     "dipole_longitude"):
            if not np.isfinite(getattr(o, name)):
                raise ModelInputError(f"{name} = {getattr(o, name)!r} is not finite")
        if o.altitude <= 0.0:
            raise ModelInputError(f"altitude = {o.altitude!r} m must be positive")
        if self.em_model not in (AVERAGED, INSTANTANEOUS):
            raise ModelInputError(f"em_model = {self.em_model} must be 0 (averaged) or 1 (instantaneous)")
        if not np.isfinite(self.ac_frequency) or self.ac_frequency <= 0.0:
            raise ModelInputError(f"ac_frequency = {self.ac_frequency!r} rad/s must be finite and positive")
        if not np.isfinite(self.min_distance) or self.min_distance <= 0.0:
            raise ModelInputError(f"min_distance = {self.min_distance!r} m must be finite and positive")


