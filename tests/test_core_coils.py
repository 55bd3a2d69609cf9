"""Core tier: the near-field coil model (em_model = 2) against exact loop forces, the far-field limit,
its quadrature rule and the conservation laws."""
import numpy as np
import pytest
from scipy.special import ellipe, ellipk

from orbit_plant.attitude import dcm_from_mrp
from orbit_plant.coils import (QUADRATURE_TOLERANCE, convergence_ratio, near_field_force_torque, pair_quadrature,
                               points_per_loop)
from orbit_plant.dynamics import PlantInputs, angular_momentum, linear_momentum, propagate
from orbit_plant.electromagnetics import INSTANTANEOUS, NEAR_FIELD, PairGeometry
from orbit_plant.errors import SeparationError
from orbit_plant.formation import PAPER_INERTIA, PAPER_MASS, paper_targets
from orbit_plant.parameters import InitialState, PlantParams

MU0 = 4e-7 * np.pi


def coaxial_force(a, b, z, turns_current_a, turns_current_b):
    """Exact axial force on loop b (radius b, at height z) from loop a (radius a) with the same axis:
    Maxwell's formula with complete elliptic integrals (parameter k² = 4ab / ((a+b)² + z²)); N."""
    k2 = 4 * a * b / ((a + b) ** 2 + z ** 2)
    return -(MU0 * turns_current_a * turns_current_b * z / np.sqrt((a + b) ** 2 + z ** 2)
             * (-ellipk(k2) + (a * a + b * b + z * z) / ((a - b) ** 2 + z ** 2) * ellipe(k2)))


def random_pair(rng, spacing):
    """Two satellites of random coil radii at ``spacing`` × (a_1 + a_2), random attitudes and dipoles."""
    a = rng.uniform(0.2, 2.0, 2)
    c = rng.normal(size=3)
    r = np.array([np.zeros(3), c * spacing * a.sum() / np.linalg.norm(c)])
    return r, rng.uniform(-0.5, 0.5, (2, 3)), a, rng.normal(scale=1e4, size=(2, 3))


@pytest.mark.parametrize("a, b, z", [(2.0, 2.0, 10.0), (1.0, 1.0, 10.0), (0.5, 0.5, 10.0), (2.0, 2.0, 4.5),
                                     (1.0, 2.0, 3.2), (0.5, 2.0, 6.0)])
def test_coaxial_loops_attract_with_the_exact_elliptic_force(a, b, z):
    """Same-axis coils (body z axes along the line): the force equals Maxwell's to 1e-11 relative (the
    closed form itself loses digits to E ≈ K at small k), it is axial and there is no torque."""
    mu = np.array([[0.0, 0.0, np.pi * a * a], [0.0, 0.0, np.pi * b * b]])   # 1 ampere-turn each
    f, tau = near_field_force_torque(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, z]]), np.zeros((2, 3)),
                                     np.array([a, b]), mu)
    exact = coaxial_force(a, b, z, 1.0, 1.0)
    assert exact < 0.0
    assert abs(f[1, 2] - exact) <= 1e-11 * abs(exact)
    assert np.abs(f[:, :2]).max() <= 1e-14 * abs(exact) and np.array_equal(f[0], -f[1])
    assert np.abs(tau).max() <= 1e-14 * abs(exact) * z


def test_far_field_limit_error_falls_as_the_square_of_radius_over_distance(rng):
    """Random attitudes and dipoles: |f_near − f_far| / |f_far| ∝ (a/d)² as d/a grows from 10 to 1000
    (log-log slope −2 ± 0.05), and the same for the torques."""
    r1 = rng.normal(size=3)
    r1 /= np.linalg.norm(r1)
    sigma, mu, a = rng.uniform(-0.5, 0.5, (2, 3)), rng.normal(scale=1e4, size=(2, 3)), 1.0
    ratios = np.array([10.0, 31.6, 100.0, 316.0, 1000.0])
    errors = []
    for ratio in ratios:
        r = np.array([np.zeros(3), ratio * a * r1])
        f, tau = near_field_force_torque(r, sigma, np.full(2, a), mu)
        f_far, tau_far = PairGeometry(r).force_torque(mu, mu)
        errors.append((np.linalg.norm(f - f_far) / np.linalg.norm(f_far),
                       np.linalg.norm(tau - tau_far) / np.linalg.norm(tau_far)))
    errors = np.array(errors)
    for column in errors.T:
        slope = np.polyfit(np.log(ratios), np.log(column), 1)[0]
        assert abs(slope + 2.0) <= 0.05, slope
    assert 1e-3 < errors[0, 0] < 1e-1   # a real correction at d = 10 a


def test_quadrature_rule_reaches_its_tolerance(rng):
    """:func:`points_per_loop` meets QUADRATURE_TOLERANCE (force, relative) against a 200-point
    reference on random geometries from near contact (d = 1.4 (a_j + a_k): q ≈ 0.6) to far."""
    worst = 0.0
    for spacing in np.geomspace(1.4, 20.0, 30):
        r, sigma, a, mu = random_pair(rng, spacing)
        C = dcm_from_mrp(sigma)
        d = np.linalg.norm(r[1] - r[0])
        assert convergence_ratio(a[0], a[1], d) < 1.0
        reference, rule = np.empty((2, 3, 3, 3)), np.empty((2, 3, 3, 3))
        pair_quadrature(r[0], C[0], a[0], r[1], C[1], a[1], 200, reference)
        pair_quadrature(r[0], C[0], a[0], r[1], C[1], a[1], points_per_loop(a[0], a[1], d), rule)
        mu_B = np.einsum("jab,jb->ja", C, mu)
        f_ref, f_rule = (np.einsum("a,b,abi->i", mu_B[0], mu_B[1], x[0]) for x in (reference, rule))
        worst = max(worst, np.linalg.norm(f_rule - f_ref) / np.linalg.norm(f_ref))
    assert worst <= QUADRATURE_TOLERANCE


def test_momentum_balance_exact_and_matches_each_satellites_own_quadrature(rng):
    """Σ f = 0 and Σ (r × f + τ) = 0 to rounding by construction; the force and torque on satellite
    2 integrated over its own coils (roles swapped) agree with them to the quadrature's accuracy."""
    for spacing in (1.5, 3.0, 10.0):
        r, sigma, a, mu = random_pair(rng, spacing)
        r += rng.normal(size=3)   # not about the origin
        f, tau = near_field_force_torque(r, sigma, a, mu)
        scale = np.abs(f).max() * np.abs(r).max() + np.abs(tau).max()
        assert np.abs(f.sum(0)).max() <= 1e-15 * np.abs(f).max() * 4
        assert np.abs(np.cross(r, f).sum(0) + tau.sum(0)).max() <= 1e-14 * scale
        C = dcm_from_mrp(sigma)
        own = np.empty((2, 3, 3, 3))
        pair_quadrature(r[1], C[1], a[1], r[0], C[0], a[0], points_per_loop(a[1], a[0], np.linalg.norm(r[1] - r[0])),
                        own)
        mu_B = np.einsum("jab,jb->ja", C, mu)
        f_own, tau_own = (np.einsum("a,b,abi->i", mu_B[1], mu_B[0], own[i]) for i in (0, 1))
        assert np.linalg.norm(f_own - f[1]) <= 1e-11 * np.linalg.norm(f[1])
        assert np.linalg.norm(tau_own - tau[1]) <= 1e-11 * np.linalg.norm(tau[1])


def test_small_coils_approach_the_far_field_model(rng):
    """Coils of 1 mm at the paper's spacing: the near-field force and torque equal the far-field
    model's to (a/d)² ≈ 1e-8 (the paper's idealisation is the limit)."""
    r, sigma, mu = paper_targets(), rng.uniform(-0.3, 0.3, (5, 3)), rng.normal(scale=1e4, size=(5, 3))
    f, tau = near_field_force_torque(r, sigma, np.full(5, 1e-3), mu)
    f_far, tau_far = PairGeometry(r).force_torque(mu, mu)
    assert np.abs(f - f_far).max() <= 1e-7 * np.abs(f_far).max()
    assert np.abs(tau - tau_far).max() <= 1e-7 * np.abs(tau_far).max()


def plant(**kw):
    kw.setdefault("gravity_gradient", False)
    return PlantParams(mass=np.full(5, PAPER_MASS), inertia=np.tile(PAPER_INERTIA, (5, 1, 1)), rw_count=5,
                       ac_frequency=16 * np.pi, **kw)


def start(rng):
    X = np.zeros((5, 5, 3))
    X[0], X[2] = paper_targets(), rng.uniform(-0.3, 0.3, (5, 3))
    return X


def test_plant_conserves_momentum_in_the_near_field_model(rng):
    """100 s at 16π with constant random dipoles and 2 m coils: P to rounding, L as well as the
    instantaneous far-field model's RK4 conserves it (measured 2.2e-9 vs 2.0e-9 N·m·s)."""
    X0 = start(rng)
    u = PlantInputs(*rng.normal(scale=2e4, size=(2, 5, 3)), np.zeros((5, 3)), np.zeros((5, 3)))
    drift = {}
    for model in (INSTANTANEOUS, NEAR_FIELD):
        p = plant(em_model=model, coil_radius=np.full(5, 2.0))
        X = X0
        for k in range(800):
            X = propagate(k * 0.125, X, u, p, 0.125)
        assert np.abs(X[0] - X0[0]).max() > 0.1   # the dipoles moved the formation
        assert np.abs(linear_momentum(X, p)).max() <= 1e-13 * np.abs(PAPER_MASS * X[1]).sum()
        drift[model] = np.linalg.norm(angular_momentum(X, p) - angular_momentum(X0, p))
    assert drift[NEAR_FIELD] <= 2.0 * drift[INSTANTANEOUS] + 1e-12


def test_step_tabulation_error_is_first_order_and_small(rng):
    """The coil corrections are tabulated at each communication step's start: 10 s of strong random
    dipoles (the bodies spin up to 0.02 rad/s) in steps of one AC period against steps of 1/8 and
    1/16 of it (same RK4 substeps): the difference falls with the step (first order) and is below
    2e-3 of the near-field effect itself (measured 7e-4: 0.9 µm against 1.3 mm)."""
    X0 = start(rng)
    u = PlantInputs(*rng.normal(scale=2e4, size=(2, 5, 3)), np.zeros((5, 3)), np.zeros((5, 3)))

    def run(p, step):
        X = X0
        for k in range(int(round(10.0 / step))):
            X = propagate(k * step, X, u, p, step)
        return X

    near = plant(em_model=NEAR_FIELD, coil_radius=np.full(5, 2.0))
    X1, X8, X16 = run(near, 0.125), run(near, 0.125 / 8), run(near, 0.125 / 16)
    e1, e8 = np.abs(X1[0] - X16[0]).max(), np.abs(X8[0] - X16[0]).max()
    assert 10.0 < e1 / e8 < 22.0   # first order: (1 − 1/16) / (1/8 − 1/16) = 15 (measured 16.0)
    far = run(plant(em_model=INSTANTANEOUS), 0.125)
    assert e1 <= 2e-3 * np.abs(X1[0] - far[0]).max()


def test_coils_that_would_overlap_are_refused():
    """Satellites at most a_j + a_k apart: the start, and a step that brings them there, raise
    naming both coil radii."""
    r0 = paper_targets()
    state = InitialState(r0=r0, v0=np.zeros((5, 3)), sigma0=np.zeros((5, 3)), omega0=np.zeros((5, 3)),
                         h0=np.zeros((5, 3)))
    with pytest.raises(SeparationError, match=r"coil_radius\[1\] \+ coil_radius\[5\] = 1 \+ 9.5 m"):
        state.validate(plant(em_model=NEAR_FIELD, coil_radius=np.array([1.0, 1.0, 1.0, 1.0, 9.5])))
    p = plant(em_model=NEAR_FIELD, coil_radius=np.full(5, 4.5))   # 9 m < 10.2 m between 1 and the chief
    state.validate(p)
    X = state.state()
    X[1, 0] = -0.6 * r0[0] / np.linalg.norm(r0[0])                  # satellite 1 heads for the chief
    with pytest.raises(SeparationError, match="satellites 1 and 5 .* bounding spheres overlap"):
        for k in range(40):
            X = propagate(k * 0.125, X, PlantInputs.zeros(5), p, 0.125)
