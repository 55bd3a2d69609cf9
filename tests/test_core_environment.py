"""Core tier: circular orbit, gravity gradient and geomagnetic field (paper eqs. 1, 5, 6-2)."""
import numpy as np

from orbit_plant.environment import (EARTH_DIPOLE, EARTH_DIPOLE_TILT, OMEGA_EARTH, Orbit,
                                     gravity_gradient_torque, tidal_acceleration)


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
