"""Core tier: far-field dipole force and torque (paper eqs. 8–10, 13–15), against hand check values
and the numpy forms Φ, Γ of :mod:`oracles`."""
import numpy as np
import pytest

import oracles
from orbit_plant.electromagnetics import (PairGeometry, averaged_force_torque, check_separation, dipole_at,
                                          gamma_times, instantaneous_force_torque, pair_geometry, phi_matrix)
from orbit_plant.errors import SeparationError


def two_satellites(offset, mu):
    r = np.array([[0.0, 0.0, 0.0], offset])
    m = np.array([mu, mu], dtype=float)
    return instantaneous_force_torque(PairGeometry(r), m)


def test_coaxial_dipoles_attract_with_6e3_newton():
    f, tau = two_satellites([0.0, 0.0, 10.0], [0.0, 0.0, 1e4])
    np.testing.assert_allclose(f[1], [0.0, 0.0, -6.0e-3], rtol=1e-14, atol=1e-18)
    np.testing.assert_allclose(f[0], -f[1], rtol=1e-14)
    np.testing.assert_allclose(tau, 0.0, atol=1e-18)


def test_side_by_side_parallel_dipoles_repel_with_3e3_newton():
    f, _ = two_satellites([10.0, 0.0, 0.0], [0.0, 0.0, 1e4])
    np.testing.assert_allclose(f[1], [3.0e-3, 0.0, 0.0], rtol=1e-14, atol=1e-18)


def test_field_of_a_dipole_on_its_axis():
    """B on the axis at distance d is 2 (μ0/4π) μ / d³."""
    B = oracles.field(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 5.0]]), np.array([[0.0, 0.0, 1e4], [0.0, 0.0, 0.0]]))
    np.testing.assert_allclose(B[1, 0], [0.0, 0.0, 2e-7 * 1e4 / 125.0], rtol=1e-14)


def random_formation(rng, n):
    r = rng.uniform(-15.0, 15.0, size=(n, 3))
    while np.min(np.linalg.norm(r[:, None] - r[None], axis=-1) + np.eye(n) * 1e3) < 2.0:
        r = rng.uniform(-15.0, 15.0, size=(n, 3))
    return r


@pytest.mark.parametrize("n", [2, 3, 5, 10])
def test_conservation_identities_for_random_dipoles(rng, n):
    """Σ f_j = 0 and Σ (r_j × f_j + τ_j) = 0 to rounding, but Σ τ_j ≠ 0."""
    for _ in range(20):
        r = random_formation(rng, n)
        mu = rng.normal(scale=1e4, size=(n, 3))
        f, tau = instantaneous_force_torque(PairGeometry(r), mu)
        scale = np.abs(f).max() * 15.0 + np.abs(tau).max()
        np.testing.assert_allclose(f.sum(0), 0.0, atol=1e-14 * np.abs(f).max())
        np.testing.assert_allclose((np.cross(r, f) + tau).sum(0), 0.0, atol=1e-14 * scale)
    assert np.linalg.norm(tau.sum(0)) > 1e-6 * np.abs(tau).max()


def test_force_is_symmetric_bilinear_and_torque_is_b_cross_field(rng):
    r = random_formation(rng, 4)
    g = PairGeometry(r)
    a, b = rng.normal(scale=1e4, size=(2, 4, 3))
    f_ab, _ = g.force_torque(a, b)
    f_ba, _ = g.force_torque(b, a)
    gamma = oracles.gamma(r)
    np.testing.assert_allclose(np.einsum("jkipq->jkiqp", gamma), gamma, rtol=1e-14, atol=0)
    np.testing.assert_allclose(np.einsum("jkipq->jkpiq", gamma), gamma, rtol=1e-14, atol=1e-30)
    f_sum, _ = g.force_torque(a + b, a + b)
    f_aa, _ = g.force_torque(a, a)
    f_bb, _ = g.force_torque(b, b)
    np.testing.assert_allclose(f_sum, f_aa + f_bb + f_ab + f_ba, rtol=1e-10, atol=1e-16)
    _, tau = g.force_torque(a, b)
    np.testing.assert_allclose(tau, np.cross(b, oracles.field(r, a).sum(axis=1)), rtol=1e-12, atol=1e-20)
    # the bilinear forms Φ and Γ are the same equations as the direct evaluation
    np.testing.assert_allclose(np.einsum("jkipq,kp,jq->ji", gamma, a, b), f_ab, rtol=1e-12, atol=1e-16)


def test_compiled_forms_equal_the_numpy_forms(rng):
    """phi_matrix and gamma_times (the allocator's derivatives use them) are Φ and Γ[·, ·, b]."""
    n = 4
    r = random_formation(rng, n)
    b = rng.normal(scale=1e4, size=3)
    phi, gamma = oracles.phi(r), oracles.gamma(r)
    P, G = np.empty((3, 3)), np.empty((3, 3))
    for j in range(n):
        for k in range(n):
            if k == j:
                continue
            R0, R1, R2, i2, i3, i5 = pair_geometry(r, j, k)
            phi_matrix(R0, R1, R2, i3, i5, P)
            gamma_times(R0, R1, R2, i2, i5, b, G)
            np.testing.assert_allclose(P, phi[j, k], rtol=1e-13, atol=1e-13 * np.abs(phi[j, k]).max())
            np.testing.assert_allclose(G, gamma[j, k] @ b, rtol=1e-13, atol=1e-13 * np.abs(G).max())


def test_averaged_model_equals_mean_of_instantaneous_over_an_ac_period(rng):
    """Paper eqs. 13–15: first-order averaging, exact for these trigonometric products."""
    n, wf = 5, 16 * np.pi
    r = random_formation(rng, n)
    g = PairGeometry(r)
    s, c, dc = rng.normal(scale=1e4, size=(3, n, 3))
    times = np.arange(64) * (2 * np.pi / wf) / 64
    inst = [instantaneous_force_torque(g, dipole_at(t, wf, s, c, dc)) for t in times]
    f_mean = np.mean([x[0] for x in inst], axis=0)
    tau_mean = np.mean([x[1] for x in inst], axis=0)
    f_avg, tau_avg = averaged_force_torque(g, s, c, dc)
    np.testing.assert_allclose(f_avg, f_mean, rtol=1e-12, atol=1e-15 * np.abs(f_avg).max())
    np.testing.assert_allclose(tau_avg, tau_mean, rtol=1e-12, atol=1e-15 * np.abs(tau_avg).max())


def test_minimum_distance_names_the_pair():
    r = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [10.0, 0.5, 0.0]])
    with pytest.raises(SeparationError, match="satellites 2 and 3 are 0.5 m apart"):
        check_separation(r, 1.0)
    check_separation(r, 0.4)
