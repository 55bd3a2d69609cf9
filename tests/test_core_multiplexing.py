"""Core tier: frequency multiplexing (orbit_plant.multiplexing), the averaged law summed over the
frequencies against the instantaneous model averaged over the common period."""
import numpy as np
import pytest

from dipole_allocator.allocation import SOLVED, DipoleAllocator
from dipole_allocator.blocks import block_kkt_step, block_local_minimum, frequency_blocks
from dipole_allocator.null_space import is_local_minimum
from dipole_allocator.objectives import MinNorm
from dipole_allocator.problem import Problem
from dipole_allocator.settings import AllocatorSettings
from dipole_allocator.unknowns import Unknowns
from modelbase.errors import ModelInputError
from orbit_plant.dynamics import V, PlantInputs, derivative
from orbit_plant.electromagnetics import (AVERAGED, INSTANTANEOUS, PairGeometry, averaged_force_torque, dipole_at,
                                          instantaneous_force_torque)
from orbit_plant.multiplexing import Multiplexing
from orbit_plant.parameters import InitialState, PlantParams

OMEGA = 8.0 * np.pi   # rad/s, ω_f


def positions(rng, n):
    """n positions (m, frame I) at least 2 m apart."""
    while True:
        r = rng.uniform(-6.0, 6.0, size=(n, 3))
        d = np.linalg.norm(r[:, None] - r[None], axis=-1) + 10.0 * np.eye(n)
        if d.min() > 2.0:
            return r - r.mean(0)


def amplitudes(rng, plan: Multiplexing):
    """Random sine and cosine amplitudes (K, n, 3), A·m², frame I, zero off the assignment."""
    mask = plan.members[:, :, None]
    return tuple(rng.normal(scale=2e4, size=mask.shape[:2] + (3,)) * mask for _ in range(2))


def period_mean(values):
    """The mean of samples at M equally spaced times of one period: exact for trigonometric
    polynomials of degree below M."""
    return np.mean(values, axis=0)


ASSIGNMENTS = {
    "K=1": Multiplexing.one(4),
    "K=2": Multiplexing(np.array([[1, 1, 1, 0], [0, 1, 1, 1]], dtype=bool)),
    "K=3": Multiplexing.groups(4, 2),
    "pairs": Multiplexing.pairs(4),
}


@pytest.mark.parametrize("name", list(ASSIGNMENTS))
def test_averaged_law_is_the_instantaneous_model_averaged_over_the_common_period(rng, name):
    plan = ASSIGNMENTS[name]
    n, K = plan.n, plan.frequencies
    g = PairGeometry(positions(rng, n))
    s, c = amplitudes(rng, plan)
    dc = rng.normal(scale=1e3, size=(n, 3))
    f_avg, t_avg = averaged_force_torque(g, s[0], c[0], dc, s[1:], c[1:])
    M = 8 * K + 16   # the instantaneous force is a trigonometric polynomial of degree ≤ 2K in ω_f t
    times = np.arange(M) * (2.0 * np.pi / OMEGA) / M
    ft = [instantaneous_force_torque(g, dipole_at(t, OMEGA, s[0], c[0], dc, s[1:], c[1:])) for t in times]
    f_inst, t_inst = period_mean([f for f, _ in ft]), period_mean([t for _, t in ft])
    assert np.abs(f_inst - f_avg).max() <= 1e-10 * np.abs(f_avg).max()
    assert np.abs(t_inst - t_avg).max() <= 1e-10 * np.abs(t_avg).max()


@pytest.mark.parametrize("name", ["K=3", "pairs"])
def test_the_plant_applies_the_multiplexed_law_in_both_models(rng, name):
    """The plant's own rates: the averaged model's acceleration is the averaged law, the
    instantaneous model's averages to it over the common period."""
    plan = ASSIGNMENTS[name]
    n = plan.n
    r = positions(rng, n)
    s, c = amplitudes(rng, plan)
    u = PlantInputs(s[0], c[0], np.zeros((n, 3)), np.zeros((n, 3)), s[1:], c[1:])
    X = InitialState(r0=r, v0=np.zeros((n, 3)), sigma0=np.zeros((n, 3)), omega0=np.zeros((n, 3)),
                     h0=np.zeros((n, 3))).state()
    f_avg, _ = averaged_force_torque(PairGeometry(r), s[0], c[0], np.zeros((n, 3)), s[1:], c[1:])
    mass = np.full(n, 40.0)

    def force(em_model, t):
        p = PlantParams(mass=mass, inertia=np.tile(np.eye(3), (n, 1, 1)), rw_count=n, ac_frequency=OMEGA,
                        em_model=em_model, gravity_gradient=False, multiplexing=plan)
        return derivative(t, X, u, p)[V] * mass[:, None]

    np.testing.assert_allclose(force(AVERAGED, 0.3), f_avg, rtol=0, atol=1e-12 * np.abs(f_avg).max())
    M = 8 * plan.frequencies + 16
    mean = period_mean([force(INSTANTANEOUS, t) for t in np.arange(M) * (2.0 * np.pi / OMEGA) / M])
    assert np.abs(mean - f_avg).max() <= 1e-10 * np.abs(f_avg).max()


def test_satellites_sharing_no_frequency_exert_no_averaged_force_on_each_other(rng):
    plan = Multiplexing(np.array([[1, 1, 0], [0, 1, 1]], dtype=bool))   # 1 and 3 share nothing
    g = PairGeometry(positions(rng, 3))
    s, c = amplitudes(rng, plan)
    zero = np.zeros((3, 3))
    f, tau = averaged_force_torque(g, s[0], c[0], zero, s[1:], c[1:])
    f12, t12 = averaged_force_torque(PairGeometry(g.r_N[:2]), s[0, :2], c[0, :2], zero[:2])
    f23, t23 = averaged_force_torque(PairGeometry(g.r_N[1:]), s[1, 1:], c[1, 1:], zero[1:])
    np.testing.assert_allclose(f[0], f12[0], rtol=1e-13)
    np.testing.assert_allclose(f[2], f23[1], rtol=1e-13)
    np.testing.assert_allclose(tau[1], t12[1] + t23[0], rtol=1e-12)


@pytest.mark.parametrize("n", [2, 3, 5, 10])
def test_named_assignments(n):
    one, pairs = Multiplexing.parse("one", n), Multiplexing.parse("pairs", n)
    assert one.frequencies == 1 and one.members.all()
    assert pairs.frequencies == n * (n - 1) // 2
    assert (pairs.members.sum(axis=1) == 2).all()
    np.testing.assert_array_equal(Multiplexing.parse("groups:1", n).members, one.members)
    np.testing.assert_array_equal(Multiplexing.groups(n, n).members, pairs.members)
    groups = max(1, n // 2)
    group = (np.arange(n) * groups) // n
    for plan, count in ((pairs, n), (Multiplexing.parse(f"groups:{groups}", n), groups)):
        shared = plan.members.T.astype(int) @ plan.members.astype(int)   # frequencies j and k share
        apart = group[:, None] != group[None] if count == groups else ~np.eye(n, dtype=bool)
        assert (shared[apart] == 1).all()   # different groups (pairs: all pairs): exactly one
        assert (shared[~apart & ~np.eye(n, dtype=bool)] == count).all()   # one group: all its G
        plan.validate(n)


def test_groups_of_ten_in_three():
    plan = Multiplexing.groups(10, 3)   # groups {1..4}, {5..7}, {8..10}: 6 frequencies, each satellite on 3
    assert plan.frequencies == 6
    assert (plan.members.sum(axis=0) == 3).all()
    np.testing.assert_array_equal(plan.members[0], [1, 1, 1, 1, 0, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(plan.harmonics, [1, 2, 3, 4, 5, 6])


@pytest.mark.parametrize("spec", ["two", "groups:0", "groups:11", "groups:x", "pairs:2"])
def test_a_bad_assignment_is_an_error_naming_it(spec):
    with pytest.raises(ModelInputError, match="frequency"):
        Multiplexing.parse(spec, 10)


def test_a_satellite_on_no_frequency_is_an_error():
    with pytest.raises(ModelInputError, match="satellite 3 uses no AC frequency"):
        Multiplexing(np.array([[1, 1, 0]], dtype=bool)).validate(3)
    with pytest.raises(ModelInputError, match=r"expected \(K, 3\) bool"):
        PlantParams(mass=np.ones(3), inertia=np.tile(np.eye(3), (3, 1, 1)), rw_count=3,
                    multiplexing=Multiplexing.one(4)).validate()


def test_inputs_for_another_number_of_frequencies_are_an_error():
    p = PlantParams(mass=np.ones(3), inertia=np.tile(np.eye(3), (3, 1, 1)), rw_count=3)
    X = np.zeros((5, 3, 3))
    X[0] = np.diag([3.0, 6.0, 9.0])
    with pytest.raises(ModelInputError, match=r"K = 1 frequencies, expected \(0, 3, 3\)"):
        derivative(0.0, X, PlantInputs.zeros(3, frequencies=2), p)


# -- the allocator with K frequencies ---------------------------------------------------------------
def feasible_command(rng, n):
    """Positions and a command realised by random one-frequency dipoles (N, N·m, frame I)."""
    r = positions(rng, n)
    s, c = rng.normal(scale=1e4, size=(2, n, 3))
    f, t = averaged_force_torque(PairGeometry(r), s, c, np.zeros((n, 3)))
    return r, f, t


@pytest.mark.parametrize("spec", ["groups:2", "pairs"])
def test_the_multiplexed_allocation_realises_the_command_under_the_multiplexed_law(rng, spec):
    n = 4
    plan = Multiplexing.parse(spec, n)
    r, f, t = feasible_command(rng, n)
    allocator = DipoleAllocator(n, AllocatorSettings(multiplexing=plan))
    a = allocator.solve(r, f, t)
    assert a.status == SOLVED and a.residual <= 1e-9
    assert a.mu_sin.shape == (int(plan.members.sum()), 3)
    s, c = (allocator.unknowns.per_frequency(m) for m in (a.mu_sin, a.mu_cos))
    assert not s[~plan.members].any() and not c[~plan.members].any()   # nothing off the assignment
    f_a, t_a = averaged_force_torque(PairGeometry(r), s[0], c[0], np.zeros((n, 3)), s[1:], c[1:])
    scale = np.abs(f).max()
    assert np.abs(f_a - f).max() <= 1e-8 * scale
    assert np.abs(t_a - t).max() <= 1e-8 * scale * 10.0
    peak = (np.sqrt(s ** 2 + c ** 2)).sum(axis=0).max()   # each coil axis, summed over its frequencies
    assert allocator.unknowns.peak(a.mu_sin, a.mu_cos) == pytest.approx(peak, rel=1e-14)
    warm = allocator.solve(r, f * 1.001, t * 1.001)   # the compiled warm path
    assert warm.status == SOLVED and warm.iterations <= 5 and warm.residual <= 1e-9


def test_the_multiplexed_jacobian_is_the_derivative_of_the_averaged_law(rng):
    n = 4
    plan = Multiplexing.parse("groups:2", n)
    r, f, t = feasible_command(rng, n)
    problem = Problem.of(PairGeometry(r), f, t, MinNorm(), AllocatorSettings(multiplexing=plan))
    m = problem.unknowns.count
    x = rng.normal(scale=1e4, size=6 * m)
    res, J, *_ = problem.constraints(x[:3 * m].reshape(m, 3), x[3 * m:].reshape(m, 3))
    step = 1.0
    for i in rng.choice(6 * m, size=8, replace=False):
        d = np.zeros(6 * m)
        d[i] = step
        plus = problem.constraints((x + d)[:3 * m].reshape(m, 3), (x + d)[3 * m:].reshape(m, 3))[0]
        minus = problem.constraints((x - d)[:3 * m].reshape(m, 3), (x - d)[3 * m:].reshape(m, 3))[0]
        np.testing.assert_allclose((plus - minus) / (2 * step), J[:, i], rtol=1e-6, atol=1e-9 * np.abs(J).max())


def test_the_block_kkt_step_solves_the_whole_kkt_system(rng):
    plan = Multiplexing.pairs(4)
    column = Unknowns(plan).column
    sine, cosine, size = frequency_blocks(column)
    nx, nc = 6 * int(plan.members.sum()), 18
    H = np.zeros((nx, nx))
    for a, b, m in zip(sine, cosine, size):
        block = rng.normal(size=(m, m))
        block = block @ block.T + np.eye(m)
        H[a:a + m, a:a + m] = H[b:b + m, b:b + m] = block
    J, grad, res = rng.normal(size=(nc, nx)), rng.normal(size=nx), rng.normal(size=nc)
    finite, step = block_kkt_step(H, J, grad, res, column, 1e-6)
    K = np.block([[H + 1e-6 * np.eye(nx), J.T], [J, np.zeros((nc, nc))]])
    assert finite
    np.testing.assert_allclose(step, np.linalg.solve(K, -np.concatenate((grad, res))), rtol=1e-9, atol=1e-11)



@pytest.mark.parametrize("constrained", [True, False])
def test_the_block_second_order_check_agrees_with_the_reduced_hessian(rng, constrained):
    """Blocks with one negative curvature each: a minimum on null(J) iff J's rows hold those directions."""
    plan = Multiplexing.pairs(4)
    column = Unknowns(plan).column
    sine, cosine, size = frequency_blocks(column)
    nx, nc = 6 * int(plan.members.sum()), 18
    H, J = np.zeros((nx, nx)), rng.normal(size=(nc, nx))
    for q, (a, b, m) in enumerate(zip(sine, cosine, size)):
        v = rng.normal(size=m)
        v /= np.linalg.norm(v)
        block = np.eye(m) - 5.0 * np.outer(v, v) if q < 4 else np.eye(m) + np.diag(rng.uniform(size=m))
        H[a:a + m, a:a + m] = H[b:b + m, b:b + m] = block
        if q < 4 and constrained:   # the negative directions are constrained away
            J[2 * q] = J[2 * q + 1] = 0.0
            J[2 * q, a:a + m], J[2 * q + 1, b:b + m] = v, v
    verdict = block_local_minimum(H, J, column, 1e-8)
    assert verdict == (1 if constrained else 0)
    assert verdict == is_local_minimum(H, J, 0.0, 1e-8)
