"""Core tier: the allocator at formation sizes beyond the paper's (n = 12 … 50), its globalised path,
the FEASIBLE status and the cheap retries after a failed step."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from dipole_allocator import objectives
from dipole_allocator.allocation import FEASIBLE, HELD, NO_SOLUTION, REALISED, SOLVED, DipoleAllocator
from dipole_allocator.newton import globalised_kkt
from dipole_allocator.problem import Problem
from dipole_allocator.settings import AllocatorSettings
from emff_controller.kinematics import ControllerParams, control
from emff_system import limit_loop
from emff_system.scenarios import FormationSpec, formation_scenarios
from orbit_plant.electromagnetics import PairGeometry, averaged_force_torque
from orbit_plant.environment import Orbit
from orbit_plant.formation import PAPER_INERTIA
from orbit_plant.formation_generators import formation_positions


def command(r_d, t=100.0, offset=0.0):
    """The maintenance command at ``r_d + offset`` (gravity-gradient feed-forward and the pull back)."""
    n = r_d.shape[0]
    p = ControllerParams(mass=np.full(n, 200.0), inertia=np.tile(PAPER_INERTIA, (n, 1, 1)), rw_count=n,
                         r_d=r_d, sigma_d=np.zeros((n, 3)))
    z = np.zeros((n, 3))
    r = r_d + offset
    out = control(t, r, z, z, z, z, p)
    return r, out.f_cmd, out.tau_cmd


def realises(r, a, f_cmd, tau_cmd, tolerance=1e-9):
    """The averaged force and torque of the allocation on satellites 2..n against the command, relative."""
    f, t = averaged_force_torque(PairGeometry(r), a.mu_sin, a.mu_cos, np.zeros_like(a.mu_sin))
    scale = max(np.abs(f_cmd).max() * PairGeometry(r).mean_separation, np.abs(tau_cmd).max())
    error = max(np.abs(f[1:] - f_cmd[1:]).max() * PairGeometry(r).mean_separation, np.abs(t[1:] - tau_cmd[1:]).max())
    return error <= tolerance * scale


GEOMETRIES = [("ring", {}), ("double-ring", {}), ("lattice", {}), ("cloud", {"spacing": 6.0, "seed": 3})]


@pytest.mark.parametrize("n", [12, 20])
@pytest.mark.parametrize("generator, options", GEOMETRIES, ids=[g for g, _ in GEOMETRIES])
def test_cold_start_beyond_ten_satellites(n, generator, options):
    """Where SLSQP stops (n ≥ 12) the globalised path allocates from a cold start, within tolerance
    (the command at the targets: the gravity-gradient feed-forward; an offset of 1 mm would need
    more than 1e6 A·m² on the 20-satellite ring)."""
    r, f_cmd, tau_cmd = command(formation_positions(generator, n, **options))
    a = DipoleAllocator(n).solve(r, f_cmd, tau_cmd)
    assert a.status in REALISED, a.message
    assert a.residual <= 1e-9 and realises(r, a, f_cmd, tau_cmd)
    assert np.sqrt(a.mu_sin ** 2 + a.mu_cos ** 2).max() <= 1e6


@pytest.mark.slow
@pytest.mark.parametrize("n", [30, 50])
def test_cold_start_at_fifty_satellites(n):
    r, f_cmd, tau_cmd = command(formation_positions("cloud", n, spacing=6.0, seed=1), offset=0.001)
    a = DipoleAllocator(n).solve(r, f_cmd, tau_cmd)
    assert a.status in REALISED and realises(r, a, f_cmd, tau_cmd), a.message


def test_globalised_path_meets_the_constraints_before_it_descends():
    """Levenberg–Marquardt alone (no descent step) lands on the constraints from a random start."""
    r, f_cmd, tau_cmd = command(formation_positions("cloud", 12, spacing=6.0, seed=2))   # (a ring's Ĵ is rank
    alloc = DipoleAllocator(12)                                                        # deficient at its minima)
    problem = Problem.of(PairGeometry(r), f_cmd, tau_cmd, alloc.objective, alloc.settings)
    x0, _ = next(alloc._starts(problem, False))
    attempt = globalised_kkt(problem, x0, max_descent=0)
    assert attempt.ok and attempt.residual <= 1e-9
    descended = globalised_kkt(problem, x0)
    assert descended.ok and descended.minimum
    assert np.linalg.norm(descended.x) <= np.linalg.norm(attempt.x) * (1 + 1e-12)   # the descent lowers |x|


def test_feasible_dipoles_are_used_under_their_own_status(monkeypatch):
    """A point meeting the constraints where the descent stopped short of a minimum is FEASIBLE:
    used, warm-startable, not a failure."""
    real = objectives.MinNorm.solve_from

    def short_of_a_minimum(self, problem, x0, nu0, warm, retrying=False):
        return replace(real(self, problem, x0, nu0, warm, retrying), minimum=False)

    monkeypatch.setattr(objectives.MinNorm, "solve_from", short_of_a_minimum)
    r, f_cmd, tau_cmd = command(formation_positions("ring", 12))
    alloc = DipoleAllocator(12)
    a = alloc.solve(r, f_cmd, tau_cmd)
    assert a.status == FEASIBLE and a.residual <= 1e-9 and np.any(a.mu_sin)
    assert alloc.warm.usable and alloc.warm.retry is None


def test_a_failing_step_retries_from_one_point_and_recovers():
    """An unreachable command (dipoles beyond mu_max) fails once with all the restarts, then retries
    from the smallest-peak point only; a reachable command again is solved from there."""
    r, f_cmd, tau_cmd = command(formation_positions("ring", 8))
    free = DipoleAllocator(8).solve(r, f_cmd, tau_cmd)
    mu_max = 1.2 * np.sqrt(free.mu_sin ** 2 + free.mu_cos ** 2).max()
    alloc = DipoleAllocator(8, AllocatorSettings(mu_max=mu_max))
    assert alloc.solve(r, f_cmd, tau_cmd).status == SOLVED
    k = 2.0 ** 2   # forces are quadratic in the dipoles: the solution scaled ×2 is 1.67 mu_max
    failed = alloc.solve(r, k * f_cmd, k * tau_cmd)
    assert failed.status == HELD and f"no dipoles within mu_max = {mu_max:.4g} A.m2 realise the command" in failed.message
    needed = float(failed.message.split("peak dipole of ")[1].split(" ")[0])
    assert mu_max < needed <= 1.01 * 2.0 * mu_max / 1.2 and "after 17 start(s)" in failed.message   # warm + 16
    again = alloc.solve(r, k * f_cmd, k * tau_cmd)
    assert again.status == HELD and "after 1 start(s); retrying" in again.message
    back = alloc.solve(r, f_cmd, tau_cmd)
    assert back.status in REALISED and realises(r, back, f_cmd, tau_cmd)
    assert alloc.warm.retry is None


def test_no_solution_yet_retries_without_restarts():
    r, f_cmd, tau_cmd = command(formation_positions("ring", 12))
    alloc = DipoleAllocator(12, AllocatorSettings(mu_max=10.0, restarts=3))
    first = alloc.solve(r, f_cmd, tau_cmd)
    assert first.status == NO_SOLUTION and "after 3 start(s)" in first.message
    assert "smallest found needs a peak dipole" in first.message and not np.any(first.mu_sin)
    assert "after 1 start(s); retrying" in alloc.solve(r, f_cmd, tau_cmd).message


def test_retry_point_survives_the_state_round_trip():
    r, f_cmd, tau_cmd = command(formation_positions("ring", 6))
    alloc = DipoleAllocator(6, AllocatorSettings(mu_max=10.0, restarts=1))
    alloc.solve(r, f_cmd, tau_cmd)
    copy = DipoleAllocator(6, alloc.settings)
    copy.restore(alloc.state())
    np.testing.assert_array_equal(copy.warm.retry, alloc.warm.retry)
    a, b = alloc.solve(r, f_cmd, tau_cmd), copy.solve(r, f_cmd, tau_cmd)
    assert a.message == b.message and a.iterations == b.iterations


@pytest.mark.parametrize("n", [2, 12, 20])
@pytest.mark.parametrize("spec", [("ring", None, None), ("cloud", 6.0, 2)], ids=["ring", "cloud"])
def test_every_step_of_a_minute_of_maintenance_is_allocated(n, spec):
    """60 s of maintenance of n satellites, closed loop (the compiled limit loop): every step's
    dipoles realise the command (SOLVED or FEASIBLE), none held."""
    case = formation_scenarios(FormationSpec(spec[0], n, spec[1], spec[2]))["maintenance"]
    run = limit_loop.run(case, "EmffProposed", orbits=60.0 / Orbit().period, record_every=1)
    assert np.isin(run["status"], REALISED).all(), np.unique(run["status"], return_counts=True)
    assert np.abs(run["r"][-1] - case.targets).max() < 1e-3


def _kkt_at_a_solution(n):
    """The Lagrangian Hessian, scaled Jacobian, ∇L and ĉ (KktWork) near an allocation of n satellites."""
    from dipole_allocator.formulas import row_scales, scales
    from dipole_allocator.kkt import KktEnd, KktProblem, _evaluate, _lagrangian_hessian, _work
    r, f_cmd, tau_cmd = command(formation_positions("cloud", n, spacing=6.0, seed=2))   # (rings: Ĵ rank deficient)
    a = DipoleAllocator(n).solve(r, f_cmd, tau_cmd)
    assert a.status == SOLVED
    length, force, mu_s = scales(0, r, f_cmd, tau_cmd)
    rows = row_scales(0, force, length, n)
    column = DipoleAllocator(n).unknowns.column
    p = KktProblem(0, 0.0, r, f_cmd * 1.01, tau_cmd * 1.01, length, force, mu_s, rows, 1e-9, 1e6, column)   # a step away
    w = _work(n, 6 * n, rows.size, column.shape[0], True)
    end = KktEnd(np.empty((column.shape[0], n, 3)), np.empty(rows.size))
    x = np.concatenate((a.mu_sin.ravel(), a.mu_cos.ravel())) / mu_s
    res_hat, objective_grad = _evaluate(p, x, end, w)
    nu = a.multipliers / rows
    _lagrangian_hessian(p, nu, end, w)
    return w.H.copy(), w.J_hat.copy(), objective_grad + w.J_hat.T @ nu, res_hat


def test_null_space_step_is_the_dense_kkt_step():
    """Beyond ten satellites the step comes from the normal equations and a null-space basis: the
    dense LU's step to rounding, and a solution of the same KKT system."""
    from dipole_allocator.kkt import LEVENBERG_DAMPING
    from dipole_allocator.null_space_step import null_basis, null_space_step
    H, J, grad, res_hat = _kkt_at_a_solution(12)
    nx, nc = H.shape[0], J.shape[0]
    K = np.block([[H + LEVENBERG_DAMPING * np.eye(nx), J.T], [J, np.zeros((nc, nc))]])
    dense = np.linalg.solve(K, -np.concatenate((grad, res_hat)))
    finite, step = null_space_step(H, J, grad, res_hat, LEVENBERG_DAMPING)
    assert finite
    np.testing.assert_allclose(step[:nx], dense[:nx], rtol=0, atol=1e-8 * np.abs(dense[:nx]).max())
    kkt = K @ step + np.concatenate((grad, res_hat))   # dν to the KKT system's own conditioning: its residual
    assert np.abs(kkt).max() <= 1e-12 * max(np.abs(grad).max(), np.abs(res_hat).max())
    ok, Zt, L = null_basis(J)
    assert ok and Zt.shape == (6, nx)
    np.testing.assert_allclose(Zt @ Zt.T, np.eye(6), atol=1e-12)
    assert np.abs(J @ Zt.T).max() <= 1e-12 * np.abs(J).max()
    # the same subspace as the Householder basis of the dense path: equal projectors
    Q = np.linalg.qr(J.T, mode="complete")[0][:, nc:]
    np.testing.assert_allclose(Zt.T @ Zt, Q @ Q.T, atol=1e-10)


def test_null_basis_refuses_a_rank_deficient_jacobian():
    from dipole_allocator.null_space_step import null_basis
    J = np.random.default_rng(0).normal(size=(66, 72))
    J[5] = J[3]
    assert not null_basis(J)[0]


def test_conventional_objective_beyond_ten_satellites():
    """Objective 1 (minimum torque s.t. the forces) starts cold by its homotopy on the globalised path."""
    from dipole_allocator.settings import MIN_TORQUE
    r, f_cmd, tau_cmd = command(formation_positions("cloud", 12, spacing=6.0, seed=2))
    a = DipoleAllocator(12, AllocatorSettings(objective=MIN_TORQUE)).solve(r, f_cmd, tau_cmd)
    assert a.status in REALISED and a.residual <= 1e-9, a.message


def test_no_restarts_and_no_solution_keeps_failing_without_a_start():
    """restarts = 0 and nothing to continue from: every step fails at once (no start to retry from)."""
    r, f_cmd, tau_cmd = command(formation_positions("ring", 4))
    alloc = DipoleAllocator(4, AllocatorSettings(mu_max=1.0, restarts=0))
    for _ in range(3):
        a = alloc.solve(r, f_cmd, tau_cmd)
        assert a.status == NO_SOLUTION and "after 0 start(s)" in a.message
    assert alloc.warm.retry is None
