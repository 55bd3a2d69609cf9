"""Core tier: the null-space kinematics controller (paper Sec. IV, Theorems 1–2; docs/model.md), its
compiled law against the dense numpy law of :mod:`oracles`."""
import numpy as np
import pytest

import oracles
from emff_controller.kinematics import ControllerParams, Gains, control, null_space_law
from oracles import constraint_matrix, law_sizes, null_space_basis
from modelbase.errors import ModelInputError
from orbit_plant.attitude import cross, dcm_from_mrp
from orbit_plant.dynamics import PlantInputs, angular_momentum, propagate
from orbit_plant.parameters import PlantParams
from orbit_plant.formation import PAPER_INERTIA, default_positions, paper_targets


def params(n, m, **kw):
    kw.setdefault("r_d", default_positions(n))
    kw.setdefault("sigma_d", np.zeros((n, 3)))
    kw.setdefault("mass", np.full(n, 200.0))
    return ControllerParams(inertia=np.tile(PAPER_INERTIA, (n, 1, 1)), rw_count=m, **kw)


def random_state(rng, n, m):
    r = default_positions(n) + rng.normal(scale=0.5, size=(n, 3))
    r -= r.mean(0)
    v = rng.normal(scale=1e-2, size=(n, 3))
    v -= v.mean(0)
    h = np.zeros((n, 3))
    h[:m] = rng.normal(scale=1.0, size=(m, 3))
    return r, v, rng.uniform(-1.2, 1.2, size=(n, 3)), rng.normal(scale=0.05, size=(n, 3)), h


@pytest.mark.parametrize("n, m", [(2, 1), (3, 1), (3, 3), (5, 3), (5, 5), (10, 4)])
def test_null_space_and_theorem_1_on_random_states(rng, n, m):
    """A S = 0; Σ f_c = 0 and Σ (r_j × f_c,j + C^{I/B_j} τ_c,j) = 0 to rounding (Theorem 1)."""
    p = params(n, m)
    N, K = law_sizes(n, m)
    for _ in range(10):
        r, v, sigma, omega, h = random_state(rng, n, m)
        C = dcm_from_mrp(sigma)
        A = constraint_matrix(r, C, p)
        S = null_space_basis(A, C, m)
        assert A.shape == (3, N) and S.shape == (N, K)
        np.testing.assert_allclose(A @ S, 0.0, atol=1e-12 * np.abs(A).max())
        out = control(123.0, r, v, sigma, omega, h, p)
        scale = np.abs(out.f_cmd).max() * np.abs(r).max() + np.abs(out.tau_cmd).max()
        np.testing.assert_allclose(out.f_cmd.sum(0), 0.0, atol=1e-13 * np.abs(out.f_cmd).max())
        np.testing.assert_allclose((cross(r, out.f_cmd) + out.tau_cmd).sum(0), 0.0, atol=1e-12 * scale)
        np.testing.assert_array_equal(out.hdot_cmd[m:], 0.0)


ORACLE_CASES = [(2, 1), (2, 2), (3, 1), (3, 3), (5, 2), (5, 5), (10, 3), (10, 10)]


@pytest.mark.parametrize("n, m", ORACLE_CASES)
@pytest.mark.parametrize("gravity_gradient", [True, False])
@pytest.mark.parametrize("external_torque", [False, True])
def test_compiled_law_equals_the_dense_law(rng, n, m, gravity_gradient, external_torque):
    """The O(n) compiled law (Woodbury on Sᵀ[M]S = W + A_sᵀA_s) equals u = [B]⁻¹[M]S(Sᵀ[M]S)⁻¹ w built
    densely, to 1e-12 of each command's largest element: uneven masses, targets σ_d ≠ 0 and L_d ≠ 0,
    gains off the paper's, random states. (The oracle solves in extended precision: a float64 LU
    solve alone differs by up to 5e-11 because of the condition of Sᵀ[M]S.)"""
    gains = Gains(**{name: value * rng.uniform(0.5, 2.0) for name, value in vars(Gains()).items()})
    p = params(n, m, mass=rng.uniform(100.0, 300.0, n), sigma_d=rng.uniform(-0.6, 0.6, size=(n, 3)),
               L_d=rng.normal(size=3), gravity_gradient=gravity_gradient, gains=gains)
    for _ in range(5):
        state = random_state(rng, n, m)
        tau_ext = rng.normal(scale=0.05, size=(n, 3)) if external_torque else None
        out = control(321.0, *state, p, tau_ext_I=tau_ext)
        expected = oracles.null_space_control(321.0, *state, p, tau_ext_I=tau_ext)
        for got, want in zip((out.f_cmd, out.tau_cmd, out.hdot_cmd), expected):
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max())


def test_no_external_torque_is_zero_external_torque(rng):
    """``control(..., tau_ext_I=None)`` is the compiled law with tau_ext_I = 0, bitwise."""
    p = params(5, 3)
    state = random_state(rng, 5, 3)
    out = control(10.0, *state, p)
    f, tau, hdot = np.empty((3, 5, 3))
    null_space_law(10.0, *state, p.constants, np.zeros((5, 3)), f, tau, hdot)
    for got, want in zip((out.f_cmd, out.tau_cmd, out.hdot_cmd), (f, tau, hdot)):
        np.testing.assert_array_equal(got, want)


def test_non_finite_state_gives_non_finite_commands_without_raising():
    """A state overflowing the law (1e300 m) gives NaN commands, which the adapters report; the kernel
    never raises inside a compiled loop."""
    p = params(5, 5)
    r, z = default_positions(5), np.zeros((5, 3))
    r[0, :2] = 1e300
    out = control(0.0, r, z, z, z, z, p)
    assert np.isnan(out.f_cmd[0, 0])
    with pytest.raises(ModelInputError, match=r"shape \(4, 3\), expected \(5, 3\)"):
        control(0.0, r[:4], z, z, z, z, p)


def test_constraint_restates_conservation_of_L(rng):
    """A ζ = 0 for ξ_j = h_j − (1/m) C^{B_j/I} L, whatever the state (paper eq. 3-3)."""
    n, m = 5, 3
    p = params(n, m)
    r, v, sigma, omega, h = random_state(rng, n, m)
    pp = PlantParams(mass=p.mass, inertia=p.inertia, rw_count=m)
    L = angular_momentum(np.array([r, v, sigma, omega, h]), pp)
    C = dcm_from_mrp(sigma)
    xi = h[:m] - (C[:m] @ L) / m
    zeta = np.concatenate((v[1:].ravel(), omega.ravel(), xi.ravel()))
    np.testing.assert_allclose(constraint_matrix(r, C, p) @ zeta, 0.0, atol=1e-12 * np.abs(L).max())


def closed_loop(p, X, duration, dt=0.1, tau_ext_I=None, feed_forward=True):
    """Ideal actuation: the commanded forces and torques act on the plant core directly, plus an
    optional external torque ``tau_ext_I`` (n, 3, frame I), fed to the law if ``feed_forward``.

    Returns the final state, the worst and the final relative wheel-share error
    max_j |h_j − (1/m) C^{B_j/I} L| / |L|, and the number of MRP shadow-set switches seen.
    """
    pp = PlantParams(mass=p.mass, inertia=p.inertia, rw_count=p.rw_count, orbit=p.orbit,
                     gravity_gradient=p.gravity_gradient)
    worst, switches = 0.0, 0
    for k in range(int(round(duration / dt))):
        t = k * dt
        out = control(t, *X, p, tau_ext_I=tau_ext_I if feed_forward else None)
        u = PlantInputs.zeros(p.n)
        u.hdot_cmd[:] = out.hdot_cmd
        sigma_before = X[2].copy()
        tau = out.tau_cmd if tau_ext_I is None else out.tau_cmd + tau_ext_I
        X = propagate(t, X, u, pp, dt, ideal=(out.f_cmd, tau))
        switches += int(np.sum(np.linalg.norm(X[2] - sigma_before, axis=1) > 0.5))
        L = angular_momentum(X, pp)
        share = dcm_from_mrp(X[2, :p.rw_count]) @ L / p.rw_count
        final = np.abs(X[4, :p.rw_count] - share).max() / max(np.linalg.norm(L), 1e-30)
        worst = max(worst, final)
    return X, worst, final, switches, np.linalg.norm(L)


@pytest.mark.parametrize("m", [5, 3])
def test_maintenance_held_with_uniform_wheels(m):
    """Paper Sec. V-A with ideal actuation, gravity gradient on, 600 s at 0.1 s: positions within
    1 mm, |σ| ≤ 1e-4, and every h_j equal to (1/m) C^{B_j/I} L within 1e-3 of |L|."""
    p = params(5, m, r_d=paper_targets())
    X = np.zeros((5, 5, 3))
    X[0] = paper_targets()
    X, worst, _, _, L = closed_loop(p, X, 600.0)
    assert L > 1.0  # the gravity gradient really loaded the formation
    assert np.abs(X[0] - paper_targets()).max() < 1e-3
    assert np.abs(X[2]).max() < 1e-4
    assert worst < 1e-3


def test_known_external_torque_is_fed_forward():
    """A constant external torque on satellite 5 (like the chief's magnetorquer torque, 0.05 N·m)
    changes L; fed forward into u_d and L̇ (like τ_g) the formation holds its targets and the wheels
    keep their shares of the changing L; left out, the unmodelled torque drives the formation off."""
    p = params(5, 5, r_d=paper_targets(), gravity_gradient=False)
    X0 = np.zeros((5, 5, 3))
    X0[0] = paper_targets()
    tau_ext = np.zeros((5, 3))
    tau_ext[4] = [0.05, -0.03, 0.02]
    X, worst, _, _, L = closed_loop(p, X0, 200.0, tau_ext_I=tau_ext)
    np.testing.assert_allclose(L, 200.0 * np.linalg.norm(tau_ext[4]), rtol=1e-3)
    assert np.abs(X[0] - paper_targets()).max() < 1e-9
    assert np.abs(X[2]).max() < 1e-9
    assert worst < 1e-9
    X, worst, *_ = closed_loop(p, X0, 200.0, tau_ext_I=tau_ext, feed_forward=False)
    assert np.abs(X[0] - paper_targets()).max() > 0.05 and worst > 0.05   # measured 0.23 m, 0.16


def test_targets_across_the_shadow_set_boundary():
    """Targets 180° from I (|σ_d| = 1) with starts on the other shadow set: the attitude crosses the
    shadow-set switch, reaches the targets (paper eq. 2 error MRP) and the wheels return to their
    shares of L (ideal actuation, 200 s)."""
    n, m = 3, 3
    sigma_d = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    p = params(n, m, sigma_d=sigma_d)
    X = np.zeros((5, n, 3))
    X[0] = default_positions(n)
    X[2] = [[0.0, 0.0, -1.0 / 1.02], [-1.0 / 1.01, 0.02, 0.0], [0.0, 0.0, 0.05]]  # shadow side, near targets
    X, _, final, switches, _ = closed_loop(p, X, 200.0)
    assert switches >= 1
    assert np.abs(dcm_from_mrp(X[2]) - dcm_from_mrp(sigma_d)).max() < 1e-3
    assert final < 1e-2


def test_targets_must_be_centred():
    p = params(3, 3, r_d=default_positions(3) + 1.0)
    with pytest.raises(ModelInputError, match="centre of mass"):
        p.validate()
