"""Core tier: equations of motion (paper eqs. 1, 3, 5), RK4 propagation and momentum (eq. 3-3)."""
import numpy as np
import pytest

from modelbase.errors import ModelInputError
from orbit_plant.attitude import dcm_from_mrp
from orbit_plant.dynamics import PlantInputs, angular_momentum, kinetic_energy, linear_momentum, propagate
from orbit_plant.errors import SeparationError
from orbit_plant.electromagnetics import AVERAGED, INSTANTANEOUS
from orbit_plant.parameters import PlantParams
from orbit_plant.formation import PAPER_INERTIA, PAPER_MASS, paper_targets


def formation_params(n=5, **kw):
    kw.setdefault("gravity_gradient", False)
    return PlantParams(mass=np.full(n, PAPER_MASS), inertia=np.tile(PAPER_INERTIA, (n, 1, 1)),
                       rw_count=kw.pop("rw_count", n), **kw)


def random_state(rng, n=5):
    X = np.zeros((5, n, 3))
    X[0] = paper_targets() if n == 5 else rng.uniform(-10, 10, size=(n, 3))
    X[1] = rng.normal(scale=1e-3, size=(n, 3))
    X[1] -= X[1].mean(0)
    X[2] = rng.uniform(-0.5, 0.5, size=(n, 3))
    X[3] = rng.normal(scale=0.01, size=(n, 3))
    X[4] = rng.normal(scale=0.1, size=(n, 3))
    return X


def run(X, u, p, duration, dt, max_step):
    for k in range(int(round(duration / dt))):
        X = propagate(k * dt, X, u, p, dt, max_step=max_step)
    return X


def test_momentum_conserved_averaged_model_1000_s(rng):
    """Disturbances off, constant random dipoles: |ΔL|/|L| ≤ 1e-9 and |ΔP| ≤ 1e-9 |P|-scale over 1000 s."""
    p = formation_params(em_model=AVERAGED)
    X0 = random_state(rng)
    u = PlantInputs(*rng.normal(scale=2e3, size=(3, 5, 3)), rng.normal(scale=1e-3, size=(5, 3)))
    X = run(X0, u, p, 1000.0, 10.0, 0.1)
    assert np.linalg.norm(X[0] - X0[0], axis=1).max() > 0.1  # the dipoles really moved the formation
    L0, L = angular_momentum(X0, p), angular_momentum(X, p)
    assert np.linalg.norm(L - L0) <= 1e-9 * np.linalg.norm(L0)
    scale = np.abs(p.mass[:, None] * X[1]).sum()
    assert np.linalg.norm(linear_momentum(X, p) - linear_momentum(X0, p)) <= 1e-12 * scale


def test_momentum_conserved_instantaneous_model(rng):
    """Instantaneous model at ω_f = 16π, 32 RK4 substeps per AC period, 100 s: |ΔL|/|L| ≤ 1e-9.

    Measured bound: 1e-12 relative over 100 s; the AC torques do not change L.
    """
    p = formation_params(em_model=INSTANTANEOUS, ac_frequency=16 * np.pi)
    X0 = random_state(rng)
    u = PlantInputs(*rng.normal(scale=2e3, size=(3, 5, 3)), np.zeros((5, 3)))
    X = run(X0, u, p, 100.0, 1.0, 0.1)
    L0 = angular_momentum(X0, p)
    assert np.linalg.norm(angular_momentum(X, p) - L0) <= 1e-9 * np.linalg.norm(L0)
    scale = np.abs(p.mass[:, None] * X[1]).sum()
    assert np.linalg.norm(linear_momentum(X, p) - linear_momentum(X0, p)) <= 1e-12 * scale


def test_gravity_gradient_changes_momentum(rng):
    """The check above is not vacuous: the external gravity gradient does change L."""
    p = formation_params(gravity_gradient=True)
    X0 = random_state(rng)
    X = run(X0, PlantInputs.zeros(5), p, 100.0, 10.0, 0.1)
    assert np.linalg.norm(angular_momentum(X, p) - angular_momentum(X0, p)) > 1e-6 * np.linalg.norm(angular_momentum(X0, p))


def test_torque_free_spacecraft_with_wheels_conserves_momentum_and_energy(rng):
    """No dipoles, no disturbances, idle wheels (ḣ = 0): L and ½ωᵀJω conserved; with a commanded
    internal wheel torque L is still conserved while the body's energy changes."""
    n = 2
    J = np.array([np.diag([107.0, 90.0, 134.0]), [[100.0, 3.0, -2.0], [3.0, 120.0, 1.0], [-2.0, 1.0, 80.0]]])
    p = PlantParams(mass=np.full(n, 200.0), inertia=J, rw_count=n, gravity_gradient=False)
    X0 = np.zeros((5, n, 3))
    X0[0] = [[-20.0, 0.0, 0.0], [20.0, 0.0, 0.0]]
    X0[2] = rng.uniform(-0.3, 0.3, size=(n, 3))
    X0[3] = rng.normal(scale=0.3, size=(n, 3))
    X0[4] = rng.normal(scale=5.0, size=(n, 3))
    X = run(X0, PlantInputs.zeros(n), p, 200.0, 1.0, 0.01)
    L0 = angular_momentum(X0, p)
    assert np.linalg.norm(angular_momentum(X, p) - L0) <= 1e-10 * np.linalg.norm(L0)
    assert abs(kinetic_energy(X, p) / kinetic_energy(X0, p) - 1.0) <= 1e-10
    u = PlantInputs.zeros(n)
    u.hdot_cmd[:] = rng.normal(scale=0.05, size=(n, 3))
    X = run(X0, u, p, 50.0, 1.0, 0.01)
    assert np.linalg.norm(angular_momentum(X, p) - L0) <= 1e-10 * np.linalg.norm(L0)
    assert abs(kinetic_energy(X, p) / kinetic_energy(X0, p) - 1.0) > 1e-3


def test_wheels_absent_beyond_rw_count(rng):
    p = formation_params(rw_count=3)
    X0 = random_state(rng)
    X0[4, 3:] = 0.0
    u = PlantInputs.zeros(5)
    u.hdot_cmd[:] = 0.1
    X = propagate(0.0, X0, u, p, 1.0)
    np.testing.assert_array_equal(X[4, 3:], 0.0)
    np.testing.assert_allclose(X[4, :3], X0[4, :3] + 0.1, rtol=1e-14)


def test_tumble_across_shadow_switches_is_continuous_in_dcm():
    """Spin about the principal z axis at 0.5 rad/s for 60 s (≈ 4.8 turns): σ switches to its shadow
    set each turn, C^{B/I} stays continuous and equals the analytic rotation to 1e-9."""
    n, w = 2, 0.5
    p = PlantParams(mass=np.full(n, 200.0), inertia=np.tile(PAPER_INERTIA, (n, 1, 1)), rw_count=n,
                    gravity_gradient=False)
    X = np.zeros((5, n, 3))
    X[0] = [[-10.0, 0.0, 0.0], [10.0, 0.0, 0.0]]
    X[3, :, 2] = w
    dt, switches, previous = 0.1, 0, dcm_from_mrp(X[2])
    for k in range(600):
        sigma_before = X[2].copy()
        X = propagate(k * dt, X, PlantInputs.zeros(n), p, dt, max_step=0.02)
        switches += int(np.linalg.norm(X[2, 0] - sigma_before[0]) > 0.5)
        C = dcm_from_mrp(X[2])
        assert np.abs(C - previous).max() < 1.1 * w * dt
        theta = w * (k + 1) * dt
        Rz = np.array([[np.cos(theta), np.sin(theta), 0], [-np.sin(theta), np.cos(theta), 0], [0, 0, 1]])
        np.testing.assert_allclose(C[0], Rz, atol=1e-9)
        previous = C
        assert np.all(np.linalg.norm(X[2], axis=1) <= 1.0)
    assert switches >= 4


def test_collision_raises_separation_error():
    p = formation_params(n=2)
    X = np.zeros((5, 2, 3))
    X[0] = [[-1.5, 0.0, 0.0], [1.5, 0.0, 0.0]]
    X[1] = [[0.2, 0.0, 0.0], [-0.2, 0.0, 0.0]]
    with pytest.raises(SeparationError, match="satellites 1 and 2"):
        propagate(0.0, X, PlantInputs.zeros(2), p, 10.0)


@pytest.mark.parametrize("change, message", [
    (dict(mass=np.array([200.0, -1.0])), r"mass\[2\] = -1.0 kg of satellite 2"),
    (dict(mass=np.array([200.0, np.nan])), r"mass\[2\]"),
    (dict(inertia=np.array([PAPER_INERTIA, np.diag([1.0, -1.0, 1.0])])), r"inertia\[2,\*,\*\] .* not positive definite"),
    (dict(inertia=np.array([PAPER_INERTIA, PAPER_INERTIA + np.triu(np.ones((3, 3)), 1)])), r"inertia\[2,\*,\*\] .* not symmetric"),
    (dict(rw_count=0), r"rw_count = 0"),
    (dict(mass=np.full(3, 200.0)), r"inconsistent counts"),
    (dict(min_distance=0.0), r"min_distance"),
])
def test_bad_parameters_are_named(change, message):
    base = dict(mass=np.full(2, 200.0), inertia=np.tile(PAPER_INERTIA, (2, 1, 1)), rw_count=2)
    base.update(change)
    with pytest.raises(ModelInputError, match=message):
        PlantParams(**base).validate()


def test_step_mean_is_exact_for_motion_linear_in_time():
    """Free drift and a constant wheel torque about a principal axis (ω ∥ h ∥ ż, so ω × (Jω + h) = 0):
    r, h and ω are linear in t, and the step mean is their value at mid-step (trapezoidal rule)."""
    p = formation_params(n=2)
    u = PlantInputs.zeros(2)
    u.hdot_cmd[0, 2] = 2e-3
    X = np.zeros((5, 2, 3))
    X[0] = [[5.0, 0.0, 0.0], [-5.0, 0.0, 0.0]]
    X[1] = [[1e-3, 2e-3, 0.0], [-1e-3, -2e-3, 0.0]]
    X[3, 0, 2], X[4, 0, 2] = 1e-3, 0.5
    mean = np.empty_like(X)
    T = 0.7
    end = propagate(0.0, X, u, p, T, mean=mean)
    np.testing.assert_allclose(mean[0], X[0] + 0.5 * T * X[1], rtol=0, atol=1e-15)
    np.testing.assert_allclose(mean[4, 0, 2], 0.5 + 0.5 * T * 2e-3, rtol=1e-15)
    np.testing.assert_allclose(mean[3, 0, 2], 1e-3 - 0.5 * T * 2e-3 / PAPER_INERTIA[2, 2], rtol=1e-13)
    np.testing.assert_allclose(end[3, 0, 2], 1e-3 - T * 2e-3 / PAPER_INERTIA[2, 2], rtol=1e-13)


def test_step_mean_over_an_ac_period_holds_the_oscillation_offset():
    """One AC dipole μs sin ω_f t in the Earth's field (τ = μ(t) × B_e), at rest at t = 0:
    ω(t) = J⁻¹(μs × B)(1 − cos ω_f t)/ω_f, so after one period the end value is back at 0 while the
    period's mean is J⁻¹(μs × B)/ω_f — the offset a once-per-period sample of the end state misses."""
    omega_f = 16 * np.pi
    p = formation_params(n=2, em_model=INSTANTANEOUS, ac_frequency=omega_f, geomagnetic_field=True)
    u = PlantInputs.zeros(2)
    u.mu_sin[0] = [2e4, -1e4, 5e3]
    X = np.zeros((5, 2, 3))
    X[0] = [[5.0, 0.0, 0.0], [-5.0, 0.0, 0.0]]
    mean = np.empty_like(X)
    end = propagate(0.0, X, u, p, 2 * np.pi / omega_f, mean=mean)
    expected = np.linalg.solve(PAPER_INERTIA, np.cross(u.mu_sin[0], p.orbit.earth_field(0.0))) / omega_f
    np.testing.assert_allclose(mean[3, 0], expected, rtol=2e-3)
    assert np.abs(end[3, 0]).max() < 1e-3 * np.abs(expected).max()
    np.testing.assert_array_equal(mean[3, 1], 0.0)


def test_step_mean_of_an_mrp_that_switched_sets_is_its_end_value():
    p = formation_params(n=2)
    X = np.zeros((5, 2, 3))
    X[0] = [[5.0, 0.0, 0.0], [-5.0, 0.0, 0.0]]
    X[2, 0, 0], X[3, 0, 0] = 0.99, 0.2   # |σ| passes 1 within 0.1 s
    X[2, 1, 1] = 0.3
    mean = np.empty_like(X)
    end = propagate(0.0, X, PlantInputs.zeros(2), p, 1.0, mean=mean)
    assert end[2, 0, 0] < 0.0                      # switched to the shadow set
    np.testing.assert_array_equal(mean[2, 0], end[2, 0])
    np.testing.assert_allclose(mean[2, 1], X[2, 1], rtol=1e-15)   # at rest: the mean of a constant
