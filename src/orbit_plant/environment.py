"""Orbit environment: circular reference orbit, gravity gradient and the geomagnetic field.

Frame I (shared/spec/model.md, "Frames"): origin at the formation's centre of mass, x along the
orbit radial direction at t = 0 (rotated by ``phase0`` from it in general), z along the orbit
normal; it does not rotate with respect to ECI. The radial unit vector in I is
``ô(t) = [cos(n t + phase0), sin(n t + phase0), 0]``.

Orbit orientation in ECI (the paper gives none; defaults in :class:`Orbit`): inclination ``i``,
right ascension of the ascending node ``Ω`` and argument of latitude ``u_epoch`` of the formation
centre at t = 0. The Earth rotates at ``OMEGA_EARTH`` from Greenwich angle ``greenwich0`` at t = 0.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from . import kernels
from .attitude import cross
from .declared import parameter

MU_EARTH = 3.986004418e14       # m³/s²
R_EARTH = 6378.137e3            # m
OMEGA_EARTH = 7.2921159e-5      # rad/s
EARTH_DIPOLE = 8.1e22           # A·m² (paper eq. 6-2)
EARTH_DIPOLE_TILT = np.radians(11.0)


@dataclass(frozen=True)
class Orbit:
    """Circular reference orbit and its orientation (SI units, angles in rad)."""

    altitude: float = parameter(700e3, "m", "altitude of the circular reference orbit above R_E = 6378.137 km")
    inclination: float = parameter(np.radians(98.0), "rad", "orbit inclination (ECI)")
    raan: float = parameter(0.0, "rad", "right ascension of the ascending node (ECI)")
    arg_latitude0: float = parameter(0.0, "rad", "argument of latitude of the formation centre at t = 0")
    phase0: float = parameter(0.0, "rad", "angle of the radial direction from frame I's x axis at t = 0")
    greenwich0: float = parameter(0.0, "rad", "Greenwich sidereal angle at t = 0")
    dipole_longitude: float = parameter(np.radians(-72.0), "rad", "east longitude of the geomagnetic north pole")

    @property
    def radius(self) -> float:
        """Orbit radius R0 = R_E + altitude (m)."""
        return R_EARTH + self.altitude

    @property
    def mean_motion(self) -> float:
        """n = sqrt(μ_g / R0³) (rad/s)."""
        return float(np.sqrt(MU_EARTH / self.radius ** 3))

    @property
    def period(self) -> float:
        """Orbital period 2π/n (s)."""
        return 2.0 * np.pi / self.mean_motion

    def radial_unit(self, t: float) -> np.ndarray:
        """ô(t) in frame I."""
        a = self.mean_motion * t + self.phase0
        return np.array([np.cos(a), np.sin(a), 0.0])

    @cached_property
    def dcm_eci_from_I(self) -> np.ndarray:
        """C^{ECI/I}: columns are I's axes in ECI."""
        ci, si = np.cos(self.inclination), np.sin(self.inclination)
        cO, sO = np.cos(self.raan), np.sin(self.raan)
        u = self.arg_latitude0 - self.phase0  # argument of latitude of I's x axis
        cu, su = np.cos(u), np.sin(u)
        x = np.array([cu * cO - su * ci * sO, cu * sO + su * ci * cO, su * si])
        z = np.array([si * sO, -si * cO, ci])
        return np.column_stack((x, cross(z, x), z))

    def earth_field(self, t):
        """Geomagnetic field at the formation centre, frame I (T), tilted rotating dipole.

        ``B_e(R) = (μ0/4π) (3 R (m_e·R)/|R|⁵ − m_e/|R|³)`` (paper eq. 6-2), m_e pointing to the
        southern hemisphere, 11° from the rotation axis, fixed in the Earth. ``t`` is a time (s)
        or an array of times; the result has shape ``t.shape + (3,)``.
        """
        t = np.asarray(t, dtype=float)
        times = np.ascontiguousarray(t.reshape(-1))
        out = np.empty((times.shape[0], 3))
        kernels.earth_field_at(times, self.dcm_eci_from_I, self.radius, self.mean_motion, float(self.phase0),
                               float(self.greenwich0), float(self.dipole_longitude), EARTH_DIPOLE,
                               EARTH_DIPOLE_TILT, OMEGA_EARTH, out)
        return out.reshape(t.shape + (3,))


def tidal_acceleration(r_N: np.ndarray, o_hat: np.ndarray, mean_motion: float) -> np.ndarray:
    """Gravity-gradient relative acceleration ``n² (3 ô ôᵀ − E) r_j`` (paper eq. 1), (n, 3), frame I."""
    r = np.ascontiguousarray(r_N, dtype=float)
    out = np.empty(r.shape)
    kernels.tidal_acceleration_rows(r, np.ascontiguousarray(o_hat, dtype=float), float(mean_motion), out)
    return out


def gravity_gradient_torque(o_hat_B: np.ndarray, inertia: np.ndarray, mean_motion: float) -> np.ndarray:
    """``τ_g = 3 n² ô_b × (J ô_b)`` per satellite, body frames; ``o_hat_B`` (n, 3), inertia (n, 3, 3)."""
    o = np.ascontiguousarray(o_hat_B, dtype=float)
    out = np.empty(o.shape)
    kernels.gravity_gradient_torque_rows(o, np.ascontiguousarray(inertia, dtype=float), float(mean_motion), out)
    return out


def magnetic_torque(mu_N: np.ndarray, B_N: np.ndarray) -> np.ndarray:
    """``τ_m = μ × B_e`` of dipoles ``mu_N`` (n, 3), A·m², in the field ``B_N`` (3,), T; N·m, frame I."""
    mu = np.ascontiguousarray(mu_N, dtype=float)
    out = np.empty(mu.shape)
    kernels.magnetic_torque_rows(mu, np.ascontiguousarray(B_N, dtype=float), out)
    return out
