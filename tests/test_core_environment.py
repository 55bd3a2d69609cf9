"""Core tier: circular orbit, gravity gradient and geomagnetic field (paper eqs. 1, 5, 6-2)."""
import numpy as np
import pytest

from modelbase.errors import ModelInputError
from orbit_plant.environment import (EARTH_DIPOLE, EARTH_DIPOLE_TILT, OMEGA_EARTH, Orbit,
                                     gravity_gradient_torque, tidal_acceleration)
from orbit_plant.parameters import validate_orbit


def test_mean_motion_and_period_at_700_km():
    orbit = Orbit()
    assert abs(orbit.mean_motion - 1.0595e-3) < 1e-6
    assert 5920.0 < orbit.period < 5940.0


def test_tidal_acceleration_is_hill_form_along_radial():
    """With ô = x: n² (3 ô ôᵀ − E) r = n² (2x, −y, −z)."""
    r = np.array([[1.0, 2.0, 3.0], [-4.0, 0.5, 0.0]])
    n = 1e-3
    np.testing.assert_allclose(tidal_acceleration(r, np.array([1.0, 0, 0]), n),
                               n ** 2 * r * [2.0, -1.0, -1.0], rtol=1e-15)


def test_gravity_gradient_torque_principal_axis_form(rng):
    """τ_g = 3n² [(J33−J22) c2 c3, (J11−J33) c3 c1, (J22−J11) c1 c2] for diagonal J (Schaub eq. 4.x)."""
    n = 1.06e-3
    J = np.array([np.diag([107.0, 107.0, 134.0]), np.diag([50.0, 80.0, 120.0])])
    c = rng.normal(size=(2, 3))
    c /= np.linalg.norm(c, axis=1, keepdims=True)
    d = np.einsum("jkk->jk", J)
    expected = 3 * n ** 2 * np.column_stack(((d[:, 2] - d[:, 1]) * c[:, 1] * c[:, 2],
                                             (d[:, 0] - d[:, 2]) * c[:, 2] * c[:, 0],
                                             (d[:, 1] - d[:, 0]) * c[:, 0] * c[:, 1]))
    np.testing.assert_allclose(gravity_gradient_torque(c, J, n), expected, rtol=1e-13, atol=1e-20)


def test_frame_I_axes_in_eci():
    orbit = Orbit(inclination=np.radians(30.0), raan=np.radians(40.0), arg_latitude0=0.3, phase0=0.1)
    C = orbit.dcm_eci_from_I
    np.testing.assert_allclose(C.T @ C, np.eye(3), atol=1e-15)
    # z of I is the orbit normal; the radial direction at t = 0 has argument of latitude 0.3
    i, O = np.radians(30.0), np.radians(40.0)
    np.testing.assert_allclose(C[:, 2], [np.sin(i) * np.sin(O), -np.sin(i) * np.cos(O), np.cos(i)], atol=1e-15)
    u = 0.3
    radial = [np.cos(u) * np.cos(O) - np.sin(u) * np.cos(i) * np.sin(O),
              np.cos(u) * np.sin(O) + np.sin(u) * np.cos(i) * np.cos(O), np.sin(u) * np.sin(i)]
    np.testing.assert_allclose(C @ orbit.radial_unit(0.0), radial, atol=1e-15)


def test_geomagnetic_field_over_the_north_pole():
    """At the geographic north pole (colatitude 11° from the dipole axis) the field points down with
    magnitude B0 sqrt(1 + 3 cos² 11°), B0 = (μ0/4π) |m_e| / R0³; south-pointing dipole (eq. 6-2)."""
    orbit = Orbit(inclination=np.pi / 2, arg_latitude0=np.pi / 2)
    B = orbit.earth_field(0.0)
    B0 = 1e-7 * EARTH_DIPOLE / orbit.radius ** 3
    assert abs(np.linalg.norm(B) / (B0 * np.sqrt(1 + 3 * np.cos(EARTH_DIPOLE_TILT) ** 2)) - 1) < 1e-12
    up = orbit.radial_unit(0.0)
    assert B @ up < -0.95 * np.linalg.norm(B)


def test_geomagnetic_field_rotates_with_the_earth():
    """After one orbit the centre is back at the same ECI point; only the Earth has turned."""
    T = Orbit().period
    a = Orbit(greenwich0=0.2).earth_field(T)
    b = Orbit(greenwich0=0.2 + OMEGA_EARTH * T).earth_field(0.0)
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-18)
    assert np.linalg.norm(a - Orbit(greenwich0=0.2).earth_field(0.0)) > 1e-9


def test_dipole_moment_scales_the_field_linearly():
    t = np.linspace(0.0, 6000.0, 11)
    base = Orbit().earth_field(t)
    np.testing.assert_allclose(Orbit(earth_dipole_moment=2.5 * EARTH_DIPOLE).earth_field(t), 2.5 * base, rtol=0,
                               atol=1e-14 * np.abs(base).max())
    assert not Orbit(earth_dipole_moment=0.0).earth_field(t).any()


def test_untilted_dipole_is_axial():
    """With tilt 0 the field in ECI is that of m_e = −|m_e| z, whatever the Earth's angle or the pole's longitude."""
    orbit = Orbit(earth_dipole_tilt=0.0, inclination=1.1, raan=0.3, greenwich0=0.7, dipole_longitude=2.0)
    t = np.linspace(0.0, 6000.0, 9)
    R = orbit.radius * np.einsum("ij,tj->ti", orbit.dcm_eci_from_I, np.array([orbit.radial_unit(s) for s in t]))
    m = np.array([0.0, 0.0, -EARTH_DIPOLE])
    r = orbit.radius
    expected = 1e-7 * (3 * R * (R @ m)[:, None] / r ** 5 - m / r ** 3)
    np.testing.assert_allclose(orbit.earth_field(t) @ orbit.dcm_eci_from_I.T, expected, rtol=1e-12,
                               atol=1e-12 * np.abs(expected).max())
    np.testing.assert_array_equal(Orbit(earth_dipole_tilt=0.0, inclination=1.1, raan=0.3).earth_field(t),
                                  Orbit(earth_dipole_tilt=0.0, inclination=1.1, raan=0.3, dipole_longitude=1.0,
                                        greenwich0=-0.4).earth_field(t))


def test_pole_longitude_turns_the_field_with_the_node():
    """Turning the pole's longitude and the orbit's node by the same angle leaves B in frame I unchanged."""
    t = np.linspace(0.0, 6000.0, 9)
    a = Orbit(inclination=1.0).earth_field(t)
    b = Orbit(inclination=1.0, raan=0.8, dipole_longitude=np.radians(-72.0) + 0.8).earth_field(t)
    np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-12 * np.abs(a).max())
    assert np.abs(Orbit(inclination=1.0, dipole_longitude=0.8).earth_field(t) - a).max() > 1e-7


@pytest.mark.parametrize("name, value", [
    ("earth_dipole_moment", -1.0), ("earth_dipole_moment", np.inf), ("earth_dipole_tilt", np.nan),
    ("earth_field_model", 2), ("earth_field_model", -1), ("igrf_epoch", 1899.9), ("igrf_epoch", 2030.5),
    ("igrf_epoch", np.nan), ("dipole_longitude", np.inf),
])
def test_bad_field_parameters_are_named(name, value):
    with pytest.raises(ModelInputError, match=f"^{name} = "):
        validate_orbit(Orbit(**{name: value}))


def test_field_parameters_at_their_limits_are_accepted():
    for values in ({"earth_dipole_moment": 0.0}, {"igrf_epoch": 1900.0, "earth_field_model": 1},
                   {"igrf_epoch": 2030.0, "earth_field_model": 1}):
        validate_orbit(Orbit(**values))
