"""Core tier: MRP kinematics (Schaub & Junkins ch. 3)."""
import numpy as np

from orbit_plant.attitude import dcm_from_mrp, mrp_error, mrp_from_dcm, mrp_rate, mrp_rate_matrix, mrp_shadow, tilde


def random_mrps(rng, count):
    return rng.uniform(-1.5, 1.5, size=(count, 3))


def test_tilde_is_cross_product(rng):
    a, b = rng.normal(size=(2, 7, 3))
    np.testing.assert_allclose(np.einsum("jkl,jl->jk", tilde(a), b), np.cross(a, b), atol=1e-15)


def test_dcm_is_proper_orthogonal(rng):
    C = dcm_from_mrp(random_mrps(rng, 50))
    np.testing.assert_allclose(C @ np.swapaxes(C, 1, 2), np.broadcast_to(np.eye(3), C.shape), atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(C), 1.0, atol=1e-14)


def test_dcm_of_rotation_about_z_is_passive():
    """σ = tan(θ/4) ẑ: C^{B/I} maps I components to B, so x_I has B components (cos θ, −sin θ, 0)."""
    theta = 0.7
    C = dcm_from_mrp(np.array([0.0, 0.0, np.tan(theta / 4)]))
    np.testing.assert_allclose(C @ [1.0, 0.0, 0.0], [np.cos(theta), -np.sin(theta), 0.0], atol=1e-15)


def test_dcm_mrp_round_trip_and_shadow_equivalence(rng):
    sigma = random_mrps(rng, 200)
    C = dcm_from_mrp(sigma)
    back = mrp_from_dcm(C)
    assert np.all(np.linalg.norm(back, axis=1) <= 1.0 + 1e-12)
    np.testing.assert_allclose(dcm_from_mrp(back), C, atol=1e-13)
    np.testing.assert_allclose(back, mrp_shadow(sigma), atol=1e-12)
    s2 = np.einsum("ij,ij->i", sigma, sigma)[:, None]
    np.testing.assert_allclose(dcm_from_mrp(-sigma / s2), C, atol=1e-13)  # the shadow set


def test_shadow_switch_only_long_sets(rng):
    sigma = random_mrps(rng, 100)
    switched = mrp_shadow(sigma)
    long = np.linalg.norm(sigma, axis=1) > 1.0
    np.testing.assert_array_equal(switched[~long], sigma[~long])
    assert np.all(np.linalg.norm(switched, axis=1) <= 1.0)


def test_mrp_rate_matrix_matches_dcm_derivative(rng):
    """Ċ^{B/I} = −ω~ C^{B/I} with σ̇ = Z(σ) ω (paper eq. 3), checked by central differences."""
    sigma, omega = rng.uniform(-0.8, 0.8, size=(2, 10, 3))
    dt = 1e-6
    sdot = np.einsum("jkl,jl->jk", mrp_rate_matrix(sigma), omega)
    np.testing.assert_allclose(mrp_rate(sigma, omega), sdot, atol=1e-16)
    Cdot = (dcm_from_mrp(sigma + dt * sdot) - dcm_from_mrp(sigma - dt * sdot)) / (2 * dt)
    np.testing.assert_allclose(Cdot, -tilde(omega) @ dcm_from_mrp(sigma), atol=1e-8)


def test_mrp_error_composes_with_target(rng):
    """C(σ_BD) C(σ_DI) = C(σ_BI) (paper eq. 2) and σ_BD = σ_B for σ_D = 0."""
    sb, sd = random_mrps(rng, 100), random_mrps(rng, 100)
    e = mrp_error(sb, sd)
    np.testing.assert_allclose(dcm_from_mrp(e) @ dcm_from_mrp(sd), dcm_from_mrp(sb), atol=1e-12)
    np.testing.assert_allclose(mrp_error(sb, np.zeros_like(sb)), mrp_shadow(sb), atol=1e-15)
    assert np.all(np.linalg.norm(e, axis=1) <= 1.0 + 1e-12)


def test_mrp_error_of_equal_attitudes_on_opposite_shadow_sets_is_zero():
    s = np.array([[0.3, -0.2, 0.5]])
    shadow = -s / (s @ s.T)
    np.testing.assert_allclose(mrp_error(s, shadow), 0.0, atol=1e-15)
    np.testing.assert_allclose(mrp_error(s, s), 0.0, atol=1e-15)
