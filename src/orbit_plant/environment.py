"""Orbit environment: circular reference orbit, gravity gradient and the geomagnetic field.

Frame I: origin at the formation's centre of mass, x along the orbit radial direction at t = 0
(rotated by ``phase0`` from it in general), z along the orbit normal; it does not rotate with
respect to ECI. The radial unit vector in I is ``ô(t) = [cos(n t + phase0), sin(n t + phase0), 0]``
with the mean motion n (rad/s).

    tidal acceleration (paper eq. 1)      a_g,j = n² (3 ô ôᵀ − E) r_j                 m/s², frame I
    gravity-gradient torque               τ_g,j = 3 n² ô_B × (J_j ô_B)                N·m, body B_j
    geomagnetic torque                    τ_m,j = μ_j × B_e                           N·m, frame of μ, B_e
    geomagnetic field, tilted dipole      B_e = (μ0/4π) (3 R (m_e·R)/|R|⁵ − m_e/|R|³)  T (paper eq. 6-2)
    geomagnetic field, IGRF               B_e = −∇V, V of :mod:`orbit_plant.igrf`       T

The field is evaluated at the formation centre R = R0 · C^{ECI/I} ô(t) (ECI), either as the paper's
tilted centred dipole (``earth_field_model = 0``: moment, tilt and pole longitude are parameters)
or as the IGRF-14 with its coefficients held at ``igrf_epoch`` (``earth_field_model = 1``).

Orbit orientation in ECI (the paper gives none; defaults in :class:`Orbit`): inclination ``i``,
right ascension of the ascending node ``Ω`` and argument of latitude ``u_epoch`` of the formation
centre at t = 0. The Earth rotates at ``OMEGA_EARTH`` from Greenwich angle ``greenwich0`` at t = 0.
The compiled loops (``*1`` for one satellite, used by the equations of motion) hold the one
implementation of each of these equations.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np

from modelbase.compiled import jit, record
from modelbase.declared import parameter

from .attitude import cross
from .electromagnetics import MU0_OVER_4PI
from .igrf import IGRF_DEGREE, igrf_coefficients, igrf_ecef1

MU_EARTH = 3.986004418e14       # m³/s²
R_EARTH = 6378.137e3            # m
OMEGA_EARTH = 7.2921159e-5      # rad/s
EARTH_DIPOLE = 8.1e22           # A·m² (paper eq. 6-2)
EARTH_DIPOLE_TILT = np.radians(11.0)   # rad (paper eq. 6-2)
DIPOLE, IGRF = 0, 1             # earth_field_model: the paper's tilted dipole, the IGRF


@record
class EarthField(NamedTuple):
    """:meth:`Orbit.earth_field`'s parameters as the compiled loops take them (one numba record)."""

    model: int                # DIPOLE or IGRF
    C_eci_I: np.ndarray       # (3, 3) C^{ECI/I}
    radius: float             # orbit radius R0, m
    mean_motion: float        # n, rad/s
    phase0: float             # rad
    greenwich0: float         # Greenwich angle at t = 0, rad
    dipole_longitude: float   # east longitude of the geomagnetic north pole, rad (dipole)
    moment: float             # |m_e|, A·m² (dipole)
    tilt: float               # rad (dipole)
    g: np.ndarray             # (14, 14) IGRF Gauss coefficients g_n^m, nT (zero for the dipole)
    h: np.ndarray             # (14, 14) h_n^m, nT


# -- compiled loops ------------------------------------------------------------------------------
@jit
def radial_unit1(t, mean_motion, phase0, o_I):
    """``ô(t) = [cos(n t + phase0), sin(n t + phase0), 0]``.

    Parameters
    ----------
    t, mean_motion, phase0 : float
        Time (s), mean motion n (rad/s), phase at t = 0 (rad).
    o_I : ndarray (3,)
        Receives ô, frame I.
    """
    a = mean_motion * t + phase0
    o_I[0], o_I[1], o_I[2] = math.cos(a), math.sin(a), 0.0


@jit
def gravity_gradient_torque1(o_B, J, mean_motion, out):
    """``τ_g = 3 n² ô_B × (J ô_B)`` of one satellite.

    Parameters
    ----------
    o_B : ndarray (3,)
        The radial unit vector ô in the body frame.
    J : ndarray (3, 3)
        Inertia, kg·m², body frame.
    mean_motion : float
        n, rad/s.
    out : ndarray (3,)
        Receives τ_g, N·m, body frame.
    """
    c = 3.0 * mean_motion * mean_motion
    Jo0 = J[0, 0] * o_B[0] + J[0, 1] * o_B[1] + J[0, 2] * o_B[2]
    Jo1 = J[1, 0] * o_B[0] + J[1, 1] * o_B[1] + J[1, 2] * o_B[2]
    Jo2 = J[2, 0] * o_B[0] + J[2, 1] * o_B[1] + J[2, 2] * o_B[2]
    out[0] = c * (o_B[1] * Jo2 - o_B[2] * Jo1)
    out[1] = c * (o_B[2] * Jo0 - o_B[0] * Jo2)
    out[2] = c * (o_B[0] * Jo1 - o_B[1] * Jo0)


@jit
def magnetic_torque1(mu, B, out):
    """``τ_m = μ × B_e`` of one dipole.

    Parameters
    ----------
    mu, B : ndarray (3,)
        Dipole (A·m²) and field (T), in one frame.
    out : ndarray (3,)
        Receives τ_m, N·m, in that frame.
    """
    out[0] = mu[1] * B[2] - mu[2] * B[1]
    out[1] = mu[2] * B[0] - mu[0] * B[2]
    out[2] = mu[0] * B[1] - mu[1] * B[0]


@jit
def tidal_acceleration1(r_I, o_I, mean_motion, out):
    """``n² (3 ô ôᵀ − E) r`` of one satellite (paper eq. 1).

    Parameters
    ----------
    r_I, o_I : ndarray (3,)
        Position (m) and radial unit vector, frame I.
    mean_motion : float
        n, rad/s.
    out : ndarray (3,)
        Receives the acceleration, m/s², frame I.
    """
    n2 = mean_motion * mean_motion
    ro = 3.0 * (r_I[0] * o_I[0] + r_I[1] * o_I[1] + r_I[2] * o_I[2])
    for i in range(3):
        out[i] = n2 * (ro * o_I[i] - r_I[i])


@jit
def orbit_position1(t, C_eci_I, radius, mean_motion, phase0, R_eci):
    """The formation centre's position ``R = radius · C^{ECI/I} ô(t)``.

    Parameters
    ----------
    t, radius, mean_motion, phase0 : float
        Time (s), orbit radius (m), n (rad/s), phase at t = 0 (rad).
    C_eci_I : ndarray (3, 3)
        C^{ECI/I}.
    R_eci : ndarray (3,)
        Receives R, m, ECI.
    """
    a = mean_motion * t + phase0
    ca, sa = math.cos(a), math.sin(a)
    for k in range(3):
        R_eci[k] = radius * (C_eci_I[k, 0] * ca + C_eci_I[k, 1] * sa)


@jit
def eci_to_I1(C_eci_I, B_eci, out):
    """``C^{I/ECI} B = Cᵀ B``.

    Parameters
    ----------
    C_eci_I : ndarray (3, 3)
        C^{ECI/I}.
    B_eci : ndarray (3,)
        A vector in ECI (any unit).
    out : ndarray (3,)
        Receives it in frame I.
    """
    for k in range(3):
        out[k] = C_eci_I[0, k] * B_eci[0] + C_eci_I[1, k] * B_eci[1] + C_eci_I[2, k] * B_eci[2]


@jit
def earth_field_at(times, C_eci_I, radius, mean_motion, phase0, greenwich0, dipole_longitude,
                   earth_dipole, tilt, omega_earth, out):
    """Geomagnetic field of a tilted dipole rotating with the Earth at the centre of the formation:
    ``B_e = (μ0/4π) (3 R (m_e·R)/|R|⁵ − m_e/|R|³)`` (paper eq. 6-2), R = radius · C ô(t) in ECI,
    m_e pointing south, ``tilt`` from the rotation axis towards the east longitude
    ``dipole_longitude`` of the geomagnetic north pole.

    Parameters
    ----------
    times : ndarray (T,)
        s.
    C_eci_I : ndarray (3, 3)
        C^{ECI/I}.
    radius, mean_motion, phase0 : float
        Orbit radius (m), n (rad/s), phase at t = 0 (rad).
    greenwich0, dipole_longitude, tilt : float
        Greenwich angle at t = 0, the pole's east longitude, the dipole's tilt, rad.
    earth_dipole, omega_earth : float
        |m_e| (A·m²), the Earth's rotation rate (rad/s).
    out : ndarray (T, 3)
        Receives B_e, T, frame I.
    """
    st, ct = math.sin(tilt), math.cos(tilt)
    R_eci = np.empty(3)
    m_eci = np.empty(3)
    B_eci = np.empty(3)
    i3, i5 = 1.0 / radius ** 3, 1.0 / radius ** 5
    for i in range(times.shape[0]):
        t = times[i]
        orbit_position1(t, C_eci_I, radius, mean_motion, phase0, R_eci)
        lon = greenwich0 + omega_earth * t + dipole_longitude
        m_eci[0] = -earth_dipole * st * math.cos(lon)
        m_eci[1], m_eci[2] = -earth_dipole * st * math.sin(lon), -earth_dipole * ct
        mR = m_eci[0] * R_eci[0] + m_eci[1] * R_eci[1] + m_eci[2] * R_eci[2]
        for k in range(3):
            B_eci[k] = MU0_OVER_4PI * (3.0 * R_eci[k] * mR * i5 - m_eci[k] * i3)
        eci_to_I1(C_eci_I, B_eci, out[i])


@jit
def igrf_field_at(times, C_eci_I, radius, mean_motion, phase0, greenwich0, omega_earth, g, h, out):
    """The IGRF (:mod:`orbit_plant.igrf`) at the centre of the formation: R = radius · C ô(t) in
    ECI, turned into ECEF by the Greenwich angle ``greenwich0 + ω_E t``, the ECEF field turned back.

    Parameters
    ----------
    times : ndarray (T,)
        s.
    C_eci_I : ndarray (3, 3)
        C^{ECI/I}.
    radius, mean_motion, phase0, greenwich0, omega_earth : float
        Orbit radius (m), n (rad/s), phase at t = 0 (rad), Greenwich angle at t = 0 (rad), ω_E (rad/s).
    g, h : ndarray (N+1, N+1)
        Gauss coefficients, nT.
    out : ndarray (T, 3)
        Receives B_e, T, frame I.
    """
    N = g.shape[0]
    P, dP, Q = np.empty((N, N)), np.empty((N, N)), np.empty((N, N))
    R_eci, x_ecef, B_ecef, B_eci = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    for i in range(times.shape[0]):
        t = times[i]
        orbit_position1(t, C_eci_I, radius, mean_motion, phase0, R_eci)
        greenwich = greenwich0 + omega_earth * t
        c, s = math.cos(greenwich), math.sin(greenwich)
        x_ecef[0], x_ecef[1], x_ecef[2] = c * R_eci[0] + s * R_eci[1], c * R_eci[1] - s * R_eci[0], R_eci[2]
        igrf_ecef1(x_ecef, g, h, P, dP, Q, B_ecef)
        B_eci[0], B_eci[1], B_eci[2] = c * B_ecef[0] - s * B_ecef[1], s * B_ecef[0] + c * B_ecef[1], B_ecef[2]
        eci_to_I1(C_eci_I, B_eci, out[i])


@jit
def earth_field_into(times, field, out):
    """The geomagnetic field of the model ``field.model`` at the centre of the formation.

    Parameters
    ----------
    times : ndarray (T,)
        s.
    field : EarthField
        The field's parameters.
    out : ndarray (T, 3)
        Receives B_e, T, frame I.
    """
    if field.model == IGRF:
        igrf_field_at(times, field.C_eci_I, field.radius, field.mean_motion, field.phase0, field.greenwich0,
                      OMEGA_EARTH, field.g, field.h, out)
    else:
        earth_field_at(times, field.C_eci_I, field.radius, field.mean_motion, field.phase0, field.greenwich0,
                       field.dipole_longitude, field.moment, field.tilt, OMEGA_EARTH, out)


@jit
def _gravity_gradient_torque_rows(o_B, inertia, mean_motion, out):
    for j in range(o_B.shape[0]):
        gravity_gradient_torque1(o_B[j], inertia[j], mean_motion, out[j])


@jit
def magnetic_torque_rows(mu, B, out):
    """:func:`magnetic_torque1` of each dipole.

    Parameters
    ----------
    mu : ndarray (n, 3)
        Dipoles, A·m².
    B : ndarray (3,)
        The field, T, in the dipoles' frame.
    out : ndarray (n, 3)
        Receives the torques, N·m, in that frame.
    """
    for j in range(mu.shape[0]):
        magnetic_torque1(mu[j], B, out[j])


@jit
def _tidal_acceleration_rows(r, o, mean_motion, out):
    for j in range(r.shape[0]):
        tidal_acceleration1(r[j], o, mean_motion, out[j])


# -- numpy functions -----------------------------------------------------------------------------


@dataclass(frozen=True)
class Orbit:
    """Circular reference orbit and its orientation (SI units, angles in rad)."""

    altitude: float = parameter(700e3, "m", "altitude of the circular reference orbit above R_E = 6378.137 km")
    inclination: float = parameter(np.radians(98.0), "rad", "orbit inclination (ECI)")
    raan: float = parameter(0.0, "rad", "right ascension of the ascending node (ECI)")
    arg_latitude0: float = parameter(0.0, "rad", "argument of latitude of the formation centre at t = 0")
    phase0: float = parameter(0.0, "rad", "angle of the radial direction from frame I's x axis at t = 0")
    greenwich0: float = parameter(0.0, "rad", "Greenwich sidereal angle at t = 0")
    dipole_longitude: float = parameter(np.radians(-72.0), "rad", "east longitude of the geomagnetic north pole "
                                        "(tilted dipole)")
    earth_field_model: int = parameter(DIPOLE, None, "geomagnetic field model: 0 tilted centred dipole (paper eq. "
                                       "6-2), 1 IGRF-14 at igrf_epoch")
    earth_dipole_moment: float = parameter(EARTH_DIPOLE, "A.m2", "magnetic moment of the Earth's dipole, "
                                           "pointing to the southern hemisphere (tilted dipole)")
    earth_dipole_tilt: float = parameter(EARTH_DIPOLE_TILT, "rad", "angle of the Earth's dipole axis from the "
                                         "rotation axis (tilted dipole)")
    igrf_epoch: float = parameter(2025.0, "1", "decimal year of the IGRF coefficients, held over the run "
                                  "(1900..2030; IGRF)")

    @cached_property
    def radius(self) -> float:
        """Orbit radius R0 = R_E + altitude (m)."""
        return R_EARTH + self.altitude

    @cached_property
    def mean_motion(self) -> float:
        """n = sqrt(μ_g / R0³) (rad/s)."""
        return float(np.sqrt(MU_EARTH / self.radius ** 3))

    @property
    def period(self) -> float:
        """Orbital period 2π/n (s)."""
        return 2.0 * np.pi / self.mean_motion

    def radial_unit(self, t: float) -> np.ndarray:
        """ô(t) by :func:`radial_unit1`.

        Parameters
        ----------
        t : float
            s.

        Returns
        -------
        ndarray (3,)
            ô, frame I.
        """
        o = np.empty(3)
        radial_unit1(float(t), self.mean_motion, float(self.phase0), o)
        return o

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

    @cached_property
    def field_constants(self) -> EarthField:
        """The field's parameters as one record for the compiled loops, built once (for the IGRF
        with the coefficients at ``igrf_epoch``, :func:`~orbit_plant.igrf.igrf_coefficients`)."""
        model = int(self.earth_field_model)
        size = (IGRF_DEGREE + 1, IGRF_DEGREE + 1)
        g, h = ([np.array(a) for a in igrf_coefficients(float(self.igrf_epoch))] if model == IGRF
                else (np.zeros(size), np.zeros(size)))
        return EarthField(model, self.dcm_eci_from_I, self.radius, self.mean_motion, float(self.phase0),
                          float(self.greenwich0), float(self.dipole_longitude), float(self.earth_dipole_moment),
                          float(self.earth_dipole_tilt), g, h)

    def earth_field(self, t):
        """Geomagnetic field at the formation centre, frame I (T), by :func:`earth_field_into`.

        ``earth_field_model`` 0: the tilted dipole ``B_e(R) = (μ0/4π) (3 R (m_e·R)/|R|⁵ − m_e/|R|³)``
        (paper eq. 6-2), m_e pointing to the southern hemisphere, ``earth_dipole_tilt`` from the
        rotation axis, fixed in the Earth; 1: the IGRF at ``igrf_epoch``.

        Parameters
        ----------
        t : float or array_like
            Time(s), s.

        Returns
        -------
        ndarray (t.shape + (3,))
            B_e, T, frame I.
        """
        t = np.asarray(t, dtype=float)
        times = np.ascontiguousarray(t.reshape(-1))
        out = np.empty((times.shape[0], 3))
        earth_field_into(times, self.field_constants, out)
        return out.reshape(t.shape + (3,))


def tidal_acceleration(r_I: np.ndarray, o_hat: np.ndarray, mean_motion: float) -> np.ndarray:
    """Gravity-gradient relative acceleration ``n² (3 ô ôᵀ − E) r_j`` (paper eq. 1).

    Parameters
    ----------
    r_I : array_like (n, 3)
        Positions, m, frame I.
    o_hat : array_like (3,)
        ô, frame I.
    mean_motion : float
        n, rad/s.

    Returns
    -------
    ndarray (n, 3)
        m/s², frame I.
    """
    r = np.ascontiguousarray(r_I, dtype=float)
    out = np.empty(r.shape)
    _tidal_acceleration_rows(r, np.ascontiguousarray(o_hat, dtype=float), float(mean_motion), out)
    return out


def gravity_gradient_torque(o_hat_B: np.ndarray, inertia: np.ndarray, mean_motion: float) -> np.ndarray:
    """``τ_g = 3 n² ô_B × (J ô_B)`` per satellite.

    Parameters
    ----------
    o_hat_B : array_like (n, 3)
        ô in each body frame.
    inertia : array_like (n, 3, 3)
        kg·m², body frames.
    mean_motion : float
        n, rad/s.

    Returns
    -------
    ndarray (n, 3)
        N·m, body frames.
    """
    o = np.ascontiguousarray(o_hat_B, dtype=float)
    out = np.empty(o.shape)
    _gravity_gradient_torque_rows(o, np.ascontiguousarray(inertia, dtype=float), float(mean_motion), out)
    return out


def magnetic_torque(mu_I: np.ndarray, B_I: np.ndarray) -> np.ndarray:
    """``τ_m = μ × B_e`` of each dipole.

    Parameters
    ----------
    mu_I : array_like (n, 3)
        Dipoles, A·m², frame I.
    B_I : array_like (3,)
        The field, T, frame I.

    Returns
    -------
    ndarray (n, 3)
        N·m, frame I.
    """
    mu = np.ascontiguousarray(mu_I, dtype=float)
    out = np.empty(mu.shape)
    magnetic_torque_rows(mu, np.ascontiguousarray(B_I, dtype=float), out)
    return out
