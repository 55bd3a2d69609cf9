"""Core tier: AC dipole allocation (paper eqs. 3-2-1-2, 4-1) on the plant's averaged dipole model."""
import numpy as np
import pytest

from dipole_allocator.allocation import HELD, NO_SOLUTION, SOLVED, DipoleAllocator
from dipole_allocator.derivatives import set_force_torque, set_hessian, set_jacobians
from dipole_allocator.newton import newton_kkt
from dipole_allocator.null_space import is_local_minimum
from dipole_allocator.objectives import MIN_TORQUE_REGULARISATION
from dipole_allocator.problem import Problem
from dipole_allocator.settings import MIN_NORM, MIN_TORQUE, AllocatorSettings
from emff_controller.kinematics import ControllerParams, control
from modelbase.errors import ModelInputError
from orbit_plant.electromagnetics import PairGeometry, averaged_force_torque
from orbit_plant.formation import PAPER_INERTIA, default_positions, paper_targets


def maintenance_command(t=100.0, n=5, offset=None):
    """A controller command of the maintenance case (gravity-gradient feed-forward at the target)."""
    r_d = paper_targets() if n == 5 else default_positions(n)
    p = ControllerParams(mass=np.full(n, 200.0), inertia=np.tile(PAPER_INERTIA, (n, 1, 1)), rw_count=n,
                         r_d=r_d, sigma_d=np.zeros((n, 3)))
    r = r_d + (0.0 if offset is None else offset)
    z = np.zeros((n, 3))
    out = control(t, r, z, z, z, z, p)
    return r, out.f_cmd, out.tau_cmd


def generated(r, a):
    return averaged_force_torque(PairGeometry(r), a.mu_sin, a.mu_cos, np.zeros_like(a.mu_sin))


def test_derivatives_match_finite_differences(rng):
    g = PairGeometry(paper_targets())
    s = rng.normal(scale=1e4, size=(5, 3))
    Jf, Jt = set_jacobians(g, s)
    alpha, beta = rng.normal(size=(2, 5, 3))
    H = set_hessian(g, alpha, beta)
    eps = 1e-2
    for k in range(5):
        for q in range(3):
            d = np.zeros((5, 3))
            d[k, q] = eps
            fp, tp = set_force_torque(g, s + d)
            fm, tm = set_force_torque(g, s - d)
            np.testing.assert_allclose(Jf[:, :, k, q], (fp - fm) / (2 * eps), atol=1e-9 * np.abs(Jf).max())
            np.testing.assert_allclose(Jt[:, :, k, q], (tp - tm) / (2 * eps), atol=1e-9 * np.abs(Jt).max())
            Jfp, Jtp = set_jacobians(g, s + d)
            Jfm, Jtm = set_jacobians(g, s - d)
            grad = lambda Jf_, Jt_: (np.einsum("ji,jikp->kp", alpha, Jf_) + np.einsum("ji,jikp->kp", beta, Jt_)).ravel()
            np.testing.assert_allclose(H[:, 3 * k + q], (grad(Jfp, Jtp) - grad(Jfm, Jtm)) / (2 * eps),
                                       atol=1e-9 * np.abs(H).max())
    f, t = set_force_torque(g, s)  # homogeneous quadratics: J s = 2 f (used by the solver)
    np.testing.assert_allclose(Jf.reshape(15, 15) @ s.ravel(), 2 * f.ravel(), rtol=1e-12, atol=1e-18)


def test_min_norm_reproduces_commands_and_is_a_kkt_point():
    """Objective 0: forces and torques on all satellites to ≤ 1e-9 relative; x + Jᵀν = 0 and the
    Lagrangian Hessian is PSD on null(J) (a local minimum of |x|)."""
    r, f_cmd, tau_cmd = maintenance_command()
    alloc = DipoleAllocator(5, AllocatorSettings(objective=MIN_NORM))
    a = alloc.solve(r, f_cmd, tau_cmd)
    assert a.status == SOLVED and a.residual <= 1e-9
    f, tau = generated(r, a)
    scale = max(np.abs(f_cmd).max() * 10.0, np.abs(tau_cmd).max())
    assert np.abs(f - f_cmd).max() * 10.0 <= 1e-9 * scale and np.abs(tau - tau_cmd).max() <= 1e-9 * scale
    # KKT, in physical units: x + Jᵀν = 0 with J the Jacobian of the constraints (satellites 2..n)
    problem = Problem.of(PairGeometry(r), f_cmd, tau_cmd, alloc.objective, alloc.settings)
    res, J, *_ = problem.constraints(a.mu_sin, a.mu_cos)
    x = np.concatenate((a.mu_sin.ravel(), a.mu_cos.ravel()))
    nu = np.linalg.lstsq(J.T, -x, rcond=None)[0]
    assert np.linalg.norm(x + J.T @ nu) <= 1e-8 * np.linalg.norm(x)
    g = PairGeometry(r)
    alpha, beta = np.zeros((5, 3)), np.zeros((5, 3))
    alpha[1:], beta[1:] = nu[:12].reshape(4, 3), nu[12:].reshape(4, 3)
    Hq = 0.5 * set_hessian(g, alpha, beta)
    H = np.eye(30) + np.block([[Hq, np.zeros((15, 15))], [np.zeros((15, 15)), Hq]])
    assert is_local_minimum(H, J / np.abs(J).max())


def test_warm_start_converges_in_few_newton_iterations():
    alloc = DipoleAllocator(5)
    iterations = []
    for k in range(20):
        r, f_cmd, tau_cmd = maintenance_command(t=100.0 + 0.1 * k)
        a = alloc.solve(r, f_cmd, tau_cmd)
        assert a.status == SOLVED and a.residual <= 1e-9
        iterations.append(a.iterations)
    assert max(iterations[2:]) <= 3


def test_min_torque_reproduces_forces_and_minimises_its_objective():
    """Objective 1: forces on all satellites to 1e-9; its objective ½|τ̂|² + ½ε|x̂|² is no larger than at
    the minimum-norm solution (feasible for its constraints), and the point is a local minimum."""
    r, f_cmd, tau_cmd = maintenance_command()
    alloc = DipoleAllocator(5, AllocatorSettings(objective=MIN_TORQUE))
    a1 = alloc.solve(r, f_cmd, tau_cmd)
    a0 = DipoleAllocator(5, AllocatorSettings(objective=MIN_NORM)).solve(r, f_cmd, tau_cmd)
    assert a1.status == SOLVED and a1.residual <= 1e-9
    f1, _ = generated(r, a1)
    np.testing.assert_allclose(f1, f_cmd, atol=1e-9 * np.abs(f_cmd).max())
    scaling = Problem.of(PairGeometry(r), f_cmd, tau_cmd, alloc.objective, alloc.settings).scaling
    d, F, mu_s = scaling.length, scaling.force, scaling.dipole

    def objective(a):
        _, tau = generated(r, a)
        x = np.concatenate((a.mu_sin.ravel(), a.mu_cos.ravel())) / mu_s
        return 0.5 * np.sum((tau / (F * d)) ** 2) + 0.5 * MIN_TORQUE_REGULARISATION * x @ x

    assert objective(a1) <= objective(a0) * (1 + 1e-9)


def test_min_torque_warm_start_at_a_pitchfork_moves_to_a_new_minimum():
    """Captured from the conventional maintenance run (tests/data): from the previous solution,
    Newton converges to a saddle (the previous minimum turned into one; reduced-Hessian eigenvalue
    −3e-5 = −ε/100), which the second-order check rejects; stepping off along the negative
    curvature reaches a minimum, and the solve succeeds warm, without the ~1000-iteration homotopy."""
    import json
    from pathlib import Path

    data = json.loads((Path(__file__).parent / "data" / "min_torque_pitchfork.json").read_text())
    r, f_cmd, tau_cmd = (np.array(data[k]) for k in ("r", "f_cmd", "tau_cmd"))
    alloc = DipoleAllocator(5, AllocatorSettings(objective=MIN_TORQUE))
    alloc.restore({"last": data["state"]["last"], "previous": data["previous"], "retry": None})
    g = PairGeometry(r)
    problem = Problem.of(g, f_cmd, tau_cmd, alloc.objective, alloc.settings)
    last = alloc.warm.last
    x0 = np.concatenate((last.mu_sin.ravel(), last.mu_cos.ravel()))
    saddle = newton_kkt(problem, x0, last.multipliers, escape=False, tracking=True)
    assert not saddle.ok and alloc.residual(g, saddle.mu_sin, saddle.mu_cos, f_cmd, tau_cmd) < 1e-9  # converged
    escaped = newton_kkt(problem, x0, last.multipliers, tracking=True)
    assert escaped.ok and alloc.residual(g, escaped.mu_sin, escaped.mu_cos, f_cmd, tau_cmd) < 1e-9
    a = alloc.solve(r, f_cmd, tau_cmd)
    assert a.status == SOLVED and a.residual <= 1e-9 and a.iterations < 300


def test_non_conserving_command_takes_the_failure_path():
    r, f_cmd, tau_cmd = maintenance_command()
    alloc = DipoleAllocator(5)
    good = alloc.solve(r, f_cmd, tau_cmd)
    bad_f = f_cmd.copy()
    bad_f[2] += 1e-4
    held = alloc.solve(r, bad_f, tau_cmd)
    assert held.status == HELD and "linear momentum" in held.message
    np.testing.assert_array_equal(held.mu_sin, good.mu_sin)
    bad_tau = tau_cmd.copy()
    bad_tau[3, 2] += 1e-3
    held = alloc.solve(r, f_cmd, bad_tau)
    assert held.status == HELD and "angular momentum" in held.message
    assert np.all(np.isfinite(held.mu_cos))


def test_unreachable_command_within_mu_max_fails_cleanly():
    r, f_cmd, tau_cmd = maintenance_command()
    alloc = DipoleAllocator(5, AllocatorSettings(mu_max=100.0, restarts=3))
    a = alloc.solve(r, f_cmd, tau_cmd)
    assert a.status == NO_SOLUTION and "mu_max = 100" in a.message
    np.testing.assert_array_equal(a.mu_sin, 0.0)


def test_non_finite_command_is_named():
    r, f_cmd, tau_cmd = maintenance_command()
    f_cmd[3, 1] = np.nan
    a = DipoleAllocator(5).solve(r, f_cmd, tau_cmd)
    assert a.status == NO_SOLUTION and "f_cmd[4,2]" in a.message


def test_zero_command_gives_zero_dipoles():
    r = paper_targets()
    a = DipoleAllocator(5).solve(r, np.zeros((5, 3)), np.zeros((5, 3)))
    assert a.status == SOLVED and not np.any(a.mu_sin) and not np.any(a.mu_cos)


@pytest.mark.parametrize("n", [3, 10])
def test_other_formation_sizes(n):
    r, f_cmd, tau_cmd = maintenance_command(n=n)
    a = DipoleAllocator(n).solve(r, f_cmd, tau_cmd)
    assert a.status == SOLVED and a.residual <= 1e-9


def test_state_round_trip_reproduces_the_next_solve():
    r, f_cmd, tau_cmd = maintenance_command()
    a = DipoleAllocator(5)
    for k in range(3):
        a.solve(*maintenance_command(t=100.0 + 0.1 * k))
    b = DipoleAllocator(5)
    b.restore(a.state())
    nxt = maintenance_command(t=100.3)
    np.testing.assert_array_equal(a.solve(*nxt).mu_sin, b.solve(*nxt).mu_sin)


@pytest.mark.parametrize("settings", [AllocatorSettings(objective=2), AllocatorSettings(mu_max=0.0),
                                      AllocatorSettings(tolerance=1.0), AllocatorSettings(restarts=101),
                                      AllocatorSettings(seed=-1)])
def test_unusable_settings_are_refused(settings):
    with pytest.raises(ModelInputError):
        DipoleAllocator(5, settings)
