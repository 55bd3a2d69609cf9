"""Core tier: the compiled IGRF against ppigrf, its dipole part against the tilted dipole, the poles."""
import math
import sys

import numpy as np
import ppigrf
import pytest
from ppigrf.ppigrf import read_shc, yearfrac_to_datetime

from modelbase.errors import ModelInputError
from orbit_plant.electromagnetics import MU0_OVER_4PI
from orbit_plant.environment import IGRF, OMEGA_EARTH, Orbit, earth_field_at, igrf_field_at
from orbit_plant.igrf import IGRF_DEGREE, IGRF_EPOCHS, IGRF_RADIUS, igrf_coefficients, igrf_ecef1, igrf_spherical1


def work():
    return tuple(np.empty((IGRF_DEGREE + 1, IGRF_DEGREE + 1)) for _ in range(3))


def spherical(r_km, theta_deg, phi_deg, g, h):
    """(B_r, B_θ, B_φ) in nT of the compiled synthesis at geocentric points (km, degrees)."""
    P, dP, Q = work()
    out = np.empty((len(r_km), 3))
    for i, (r, th, ph) in enumerate(zip(r_km, np.radians(theta_deg), np.radians(phi_deg))):
        igrf_spherical1(r * 1e3, math.cos(th), math.sin(th), ph, g, h, P, dP, Q, out[i])
    return out


@pytest.mark.parametrize("epoch", [1900.0, 1957.3, 2003.71, 2020.0, 2025.0, 2027.5, 2030.0])
def test_synthesis_matches_ppigrf(rng, epoch):
    """120 random geocentric points from the surface to 3 Earth radii, to 1e-10 of |B|."""
    k = 120
    r = rng.uniform(6371.2, 20000.0, k)
    theta = np.degrees(np.arccos(rng.uniform(-1.0, 1.0, k)))
    phi = rng.uniform(-180.0, 360.0, k)
    date = yearfrac_to_datetime([epoch])[0]
    expected = np.column_stack([b[0] for b in ppigrf.igrf_gc(r, theta, phi, date)])
    got = spherical(r, theta, phi, *igrf_coefficients(epoch))
    error = np.linalg.norm(got - expected, axis=1) / np.linalg.norm(expected, axis=1)
    assert error.max() <= 1e-10


def test_epoch_range_is_the_coefficient_files():
    g, _ = read_shc()
    assert (g.index[0].year, g.index[-1].year) == IGRF_EPOCHS
    assert g.columns.get_level_values(0).max() == IGRF_DEGREE


@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")   # ppigrf's B_φ at the poles
def test_poles_are_finite_and_continuous():
    """At sin θ = 0 the field is the limit of its neighbours (ECEF Cartesian, T)."""
    g, h = igrf_coefficients(2025.0)
    P, dP, Q = work()
    r = IGRF_RADIUS + 700e3
    for z in (r, -r):
        at, near = np.empty(3), np.empty(3)
        igrf_ecef1(np.array([0.0, 0.0, z]), g, h, P, dP, Q, at)
        igrf_ecef1(np.array([1e-3, 2e-3, z]), g, h, P, dP, Q, near)   # 2 mm off the axis
        assert np.all(np.isfinite(at))
        np.testing.assert_allclose(at, near, rtol=0, atol=1e-9 * np.linalg.norm(at))   # gradient · 2 mm: 1e-9
        # and ppigrf's radial and southward parts there (its B_φ divides by sin θ)
        br, bt, _ = (b[0] for b in ppigrf.igrf_gc(r / 1e3, 0.0 if z > 0 else 180.0, 0.0,
                                                  yearfrac_to_datetime([2025.0])[0]))
        sph = np.empty(3)
        igrf_spherical1(r, math.copysign(1.0, z), 0.0, 0.0, g, h, P, dP, Q, sph)
        np.testing.assert_allclose(sph[:2], [br, bt], rtol=1e-12)


def test_degree_one_is_the_tilted_dipole():
    """The n = 1 terms alone are the centred dipole m_e = −(4π/μ0) a³ (g11, h11, g10)·1 nT pointing
    south: moment, tilt and north-pole longitude from (g10, g11, h11); along a tilted orbit, frame I."""
    g, h = (np.zeros_like(a) for a in igrf_coefficients(2025.0))
    g[1], h[1] = igrf_coefficients(2025.0)[0][1], igrf_coefficients(2025.0)[1][1]
    g10, g11, h11 = g[1, 0], g[1, 1], h[1, 1]
    b1 = math.sqrt(g10 ** 2 + g11 ** 2 + h11 ** 2) * 1e-9
    moment = IGRF_RADIUS ** 3 * b1 / MU0_OVER_4PI
    tilt, longitude = math.acos(-g10 * 1e-9 / b1), math.atan2(-h11, -g11)
    orbit = Orbit(inclination=1.2, raan=0.4, arg_latitude0=0.3, phase0=0.2, greenwich0=1.1)
    c = orbit.field_constants
    times = np.linspace(0.0, 2 * orbit.period, 400)
    dipole, igrf = np.empty((400, 3)), np.empty((400, 3))
    earth_field_at(times, c.C_eci_I, c.radius, c.mean_motion, c.phase0, c.greenwich0, longitude, moment, tilt,
                   OMEGA_EARTH, dipole)
    igrf_field_at(times, c.C_eci_I, c.radius, c.mean_motion, c.phase0, c.greenwich0, OMEGA_EARTH, g, h, igrf)
    scale = np.linalg.norm(dipole, axis=1, keepdims=True)
    np.testing.assert_allclose(igrf / scale, dipole / scale, rtol=0, atol=1e-14)
    assert 7.5e22 < moment < 7.8e22 and math.radians(9.0) < tilt < math.radians(10.0)


def test_orbit_field_is_the_igrf_at_the_centre():
    """Orbit.earth_field for model 1 is ppigrf's field at the centre's geocentric coordinates."""
    orbit = Orbit(earth_field_model=IGRF, igrf_epoch=2025.0, inclination=1.3, raan=0.7, greenwich0=0.4)
    for t in (0.0, 1234.5, 4000.0):
        R = orbit.radius * orbit.dcm_eci_from_I @ orbit.radial_unit(t)
        gast = 0.4 + OMEGA_EARTH * t
        Rz = np.array([[math.cos(gast), -math.sin(gast), 0], [math.sin(gast), math.cos(gast), 0], [0, 0, 1]])
        x = Rz.T @ R
        r, theta, phi = np.linalg.norm(x), math.acos(x[2] / np.linalg.norm(x)), math.atan2(x[1], x[0])
        br, bt, bp = (b[0] * 1e-9 for b in ppigrf.igrf_gc(r / 1e3, math.degrees(theta), math.degrees(phi),
                                                           yearfrac_to_datetime([2025.0])[0]))
        up = x / r
        south = np.array([math.cos(theta) * math.cos(phi), math.cos(theta) * math.sin(phi), -math.sin(theta)])
        east = np.array([-math.sin(phi), math.cos(phi), 0.0])
        expected = orbit.dcm_eci_from_I.T @ Rz @ (br * up + bt * south + bp * east)
        np.testing.assert_allclose(orbit.earth_field(t), expected, rtol=1e-10)


def test_field_turns_with_the_orbit_node_and_the_earth():
    """Turning the node and the Earth (Greenwich angle) by the same angle leaves B in frame I unchanged."""
    t = np.linspace(0.0, 6000.0, 7)
    a = Orbit(earth_field_model=IGRF, inclination=1.0).earth_field(t)
    b = Orbit(earth_field_model=IGRF, inclination=1.0, raan=0.9, greenwich0=0.9).earth_field(t)
    np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-12 * np.abs(a).max())


def test_missing_ppigrf_is_an_error_naming_the_option(monkeypatch):
    monkeypatch.setitem(sys.modules, "ppigrf.ppigrf", None)   # as if not installed
    with pytest.raises(ModelInputError, match=r"^earth_field_model = 1 \(IGRF\) needs the package ppigrf"):
        igrf_coefficients.__wrapped__(2011.0)
