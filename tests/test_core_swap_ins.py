"""Core tier: the conventional comparison law (paper eq. 4-2) and the chief's unloading (eq. 4-2-5), the
compiled laws against the numpy laws of :mod:`oracles`."""
import numpy as np
import pytest

import oracles

from emff_controller.conventional import ConventionalGains, conventional_control
from emff_controller.kinematics import ControllerParams
from emff_controller.unloading import PAPER_K_DC, unloading_dipole
from orbit_plant.attitude import cross, dcm_from_mrp, mrp_error
from orbit_plant.dynamics import PlantInputs, derivative
from orbit_plant.parameters import PlantParams
from orbit_plant.environment import gravity_gradient_torque
from orbit_plant.formation import PAPER_INERTIA, default_positions, paper_targets


def test_conventional_law_gives_pd_attitude_and_position_dynamics(rng):
    """With the commanded force and wheel torque applied: m r̈ = m[λλ(r_d − r) − (λ+λ) ṙ] and
    J ω̇ = −λ_a1 δσ − λ_a2 δω + τ_g for any generated EM torque (docs/model.md)."""
    n = 5
    p = ControllerParams(mass=np.full(n, 200.0), inertia=np.tile(PAPER_INERTIA, (n, 1, 1)), rw_count=n,
                         r_d=paper_targets(), sigma_d=rng.uniform(-0.3, 0.3, size=(n, 3)))
    r = paper_targets() + rng.normal(scale=0.2, size=(n, 3))
    r -= r.mean(0)
    v = rng.normal(scale=1e-3, size=(n, 3))
    v -= v.mean(0)
    sigma, omega, h = rng.uniform(-0.4, 0.4, size=(n, 3)), rng.normal(scale=0.01, size=(n, 3)), rng.normal(size=(n, 3))
    tau_em = rng.normal(scale=1e-3, size=(n, 3))
    g = ConventionalGains()
    out = conventional_control(50.0, r, v, sigma, omega, h, tau_em, p, g)
    pp = PlantParams(mass=p.mass, inertia=p.inertia, rw_count=n)
    u = PlantInputs.zeros(n)
    u.hdot_cmd[:] = out.hdot_cmd
    X = np.array([r, v, sigma, omega, h])
    dX = derivative(50.0, X, u, pp, ideal=(out.f_cmd, tau_em))
    lam = g.lambda_p1 * g.lambda_p2
    np.testing.assert_allclose(dX[1], lam * (p.r_d - r) - (g.lambda_p1 + g.lambda_p2) * v, atol=1e-15)
    o_hat_B = dcm_from_mrp(sigma) @ p.orbit.radial_unit(50.0)
    expected = -g.lambda_a1 * mrp_error(sigma, p.sigma_d) - g.lambda_a2 * omega \
        + gravity_gradient_torque(o_hat_B, p.inertia, p.orbit.mean_motion)
    np.testing.assert_allclose(np.einsum("jkl,jl->jk", p.inertia, dX[3]), expected, atol=1e-12)
    np.testing.assert_allclose(out.f_cmd.sum(0), 0.0, atol=1e-15)
    np.testing.assert_array_equal(out.tau_cmd, 0.0)


def test_unloading_torque_opposes_the_chiefs_momentum(rng):
    """μdc × B_e = −k_DC h_⊥ (frame I): the chief's torque removes momentum normal to the field."""
    n = 5
    h = rng.normal(size=(n, 3))
    sigma = rng.uniform(-0.5, 0.5, size=(n, 3))
    B = np.array([2e-5, -1e-5, 3e-5])
    mu = unloading_dipole(h, sigma, B, chief=4, k_dc=PAPER_K_DC)
    assert not np.any(mu[:4])
    h_I = dcm_from_mrp(sigma[4]).T @ h[4]
    h_perp = h_I - B * (B @ h_I) / (B @ B)
    np.testing.assert_allclose(cross(mu[4], B), -PAPER_K_DC * h_perp, rtol=1e-12)


@pytest.mark.parametrize("n, m", [(2, 1), (3, 3), (5, 3), (10, 10)])
@pytest.mark.parametrize("gravity_gradient", [True, False])
def test_compiled_laws_equal_the_numpy_laws(rng, n, m, gravity_gradient):
    """conventional_control and unloading_dipole equal the numpy laws to rounding, on random states
    with uneven masses, σ_d ≠ 0 and gains off the paper's."""
    p = ControllerParams(mass=rng.uniform(100.0, 300.0, n), inertia=np.tile(PAPER_INERTIA, (n, 1, 1)), rw_count=m,
                         r_d=default_positions(n), sigma_d=rng.uniform(-0.6, 0.6, size=(n, 3)),
                         gravity_gradient=gravity_gradient)
    g = ConventionalGains(**{name: value * rng.uniform(0.5, 2.0) for name, value in vars(ConventionalGains()).items()})
    for _ in range(5):
        r = default_positions(n) + rng.normal(scale=0.5, size=(n, 3))
        v, omega, h, tau_em = rng.normal(scale=0.01, size=(4, n, 3))
        sigma = rng.uniform(-1.2, 1.2, size=(n, 3))
        out = conventional_control(12.0, r, v, sigma, omega, h, tau_em, p, g)
        expected = oracles.conventional_control(12.0, r, v, sigma, omega, h, tau_em, p, g)
        for got, want in zip((out.f_cmd, out.tau_cmd, out.hdot_cmd), expected):
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-14 * np.abs(want).max())
        B, chief = rng.normal(scale=3e-5, size=3), int(rng.integers(n))
        want = oracles.unloading_dipole(h, sigma, B, chief, 0.03)
        np.testing.assert_allclose(unloading_dipole(h, sigma, B, chief, 0.03), want, rtol=0,
                                   atol=1e-14 * np.abs(want).max())
    np.testing.assert_array_equal(unloading_dipole(h, sigma, np.zeros(3), 0), 0.0)   # no field: no dipole
