"""Core tier: the common AC phase of the allocated dipoles (dipole_allocator.phase)."""
import math
import re

import numpy as np
import pytest

from dipole_allocator.phase import (cancel_drift, drift_phase, drift_rotation, drift_terms,
                                    rotate_phase)
from dipole_allocator.settings import AllocatorSettings
from modelbase.errors import ModelInputError
from orbit_plant.electromagnetics import PairGeometry, averaged_force_torque, dipole_at
from orbit_plant.environment import magnetic_torque
from orbit_plant.formation import paper_targets

OMEGA = 16.0 * np.pi                   # rad/s
B_E = np.array([1.2e-5, -2.3e-5, 3.1e-5])   # T, frame I (LEO magnitude)


def dipoles(rng, n=5):
    return rng.normal(scale=2e4, size=(n, 3)), rng.normal(scale=2e4, size=(n, 3))


def mean_momentum_offset(mu_sin, mu_cos, b_earth, ac_frequency, t):
    """The docstring's ``ΔH_j = (μs_j cos ψ − μc_j sin ψ) × B_e / ω_f``, ψ = ω_f t (n, 3), N·m·s,
    frame I, written out independently of the module."""
    psi = ac_frequency * t
    return magnetic_torque(mu_sin * math.cos(psi) - mu_cos * math.sin(psi), b_earth) / ac_frequency


def drift_q(s, c, b, psi):
    """ω_f² Σ_j |ΔH_j|² at phase ψ, from the mean momentum offset."""
    return OMEGA ** 2 * float(np.sum(mean_momentum_offset(s, c, b, OMEGA, psi / OMEGA) ** 2))


def test_a_common_rotation_leaves_every_averaged_force_torque_and_peak_unchanged(rng):
    g = PairGeometry(paper_targets())
    s, c = dipoles(rng)
    zero = np.zeros_like(s)
    f0, t0 = averaged_force_torque(g, s, c, zero)
    for phi in (0.3, -1.2, 2.9):
        s1, c1 = rotate_phase(s, c, phi)
        f1, t1 = averaged_force_torque(g, s1, c1, zero)
        np.testing.assert_allclose(f1, f0, rtol=0, atol=1e-13 * np.abs(f0).max())
        np.testing.assert_allclose(t1, t0, rtol=0, atol=1e-13 * np.abs(t0).max())
        np.testing.assert_allclose(np.hypot(s1, c1), np.hypot(s, c), rtol=1e-14)   # each coil axis' peak
        # a time shift of the waveform by φ/ω_f
        t = 0.37
        np.testing.assert_allclose(dipole_at(t, OMEGA, s1, c1, zero), dipole_at(t + phi / OMEGA, OMEGA, s, c, zero),
                                   rtol=0, atol=1e-9 * np.abs(s).max())


def test_mean_momentum_offset_is_the_cycle_mean_of_the_integrated_geomagnetic_torque(rng):
    """ΔH_j against direct integration of μ_j(t) × B_e over one AC cycle from t_k."""
    s, c = dipoles(rng, 3)
    zero = np.zeros_like(s)
    t_k = 12.345
    period = 2.0 * np.pi / OMEGA
    times = t_k + np.linspace(0.0, period, 20001)
    torque = np.array([magnetic_torque(dipole_at(t, OMEGA, s, c, zero), B_E) for t in times])   # (N, n, 3)
    dt = times[1] - times[0]
    H = np.concatenate((np.zeros((1,) + torque.shape[1:]), np.cumsum(0.5 * (torque[1:] + torque[:-1]) * dt, axis=0)))
    mean = (0.5 * (H[1:] + H[:-1]) * dt).sum(axis=0) / period
    expected = mean_momentum_offset(s, c, B_E, OMEGA, t_k)
    np.testing.assert_allclose(expected, mean, rtol=0, atol=1e-7 * np.abs(expected).max())
    assert np.abs(expected).max() > 1e-3   # N·m·s: the drift is not negligible at 2e4 A·m²


def test_the_chosen_phase_minimises_the_drift_against_a_dense_scan(rng):
    for _ in range(5):
        s, c = dipoles(rng)
        b = rng.normal(scale=3e-5, size=3)
        psi = drift_phase(drift_terms(s, c, b))
        assert -np.pi / 2 < psi <= np.pi / 2
        scan = np.linspace(-np.pi, np.pi, 20001)
        q = np.array([drift_q(s, c, b, x) for x in scan])
        best = drift_q(s, c, b, psi)
        assert best <= q.min() * (1 + 1e-9) + 1e-30
        assert drift_q(s, c, b, psi + np.pi) == pytest.approx(best, rel=1e-9, abs=1e-30)   # signs flipped
        assert best < 0.999 * q.max()
        # Q(ψ) = ½(A + B) + ½(A − B) cos 2ψ − X sin 2ψ
        A, B, X = drift_terms(s, c, b)
        np.testing.assert_allclose(q, 0.5 * (A + B) + 0.5 * (A - B) * np.cos(2 * scan) - X * np.sin(2 * scan),
                                   rtol=1e-10)


def test_cancel_drift_rotates_by_the_smaller_angle_onto_the_minimum(rng):
    s, c = dipoles(rng)
    for t in (0.0, 0.125 * 7, 3.3, 5926.0):
        theta = OMEGA * t
        phi = drift_rotation(s, c, B_E, theta)
        assert abs(phi) <= np.pi / 2
        psi = drift_phase(drift_terms(s, c, B_E))
        assert math.remainder(theta + phi - psi, np.pi) == pytest.approx(0.0, abs=1e-9)
        s1, c1 = cancel_drift(s, c, B_E, OMEGA, t)
        np.testing.assert_allclose((s1, c1), rotate_phase(s, c, phi), rtol=0, atol=0)
        # the rotated dipoles applied from t have the minimum drift, over every other phase
        q = OMEGA ** 2 * np.sum(mean_momentum_offset(s1, c1, B_E, OMEGA, t) ** 2)
        assert q <= min(drift_q(s, c, B_E, x) for x in np.linspace(0, np.pi, 2001)) * (1 + 1e-9)


def test_no_field_no_dipoles_leave_the_outputs_as_solved_bitwise(rng):
    s, c = dipoles(rng)
    s0, c0 = s.copy(), c.copy()
    out = cancel_drift(s, c, np.zeros(3), OMEGA, 3.7)
    assert out[0] is s and out[1] is c and np.array_equal(s, s0) and np.array_equal(c, c0)
    zero = np.zeros((5, 3))
    assert drift_rotation(zero, zero, B_E, 1.0) == 0.0
    assert drift_phase((2.0, 2.0, 0.0)) is None   # Q constant: any phase


@pytest.mark.parametrize("values, message", [
    (dict(ac_phase=2), "ac_phase = 2 must be 0 (as solved) or 1"),
    (dict(ac_frequency=0.0), "ac_frequency = 0.0 rad/s must be finite and positive"),
    (dict(ac_frequency=math.inf), "ac_frequency = inf rad/s must be finite and positive"),
])
def test_bad_phase_settings_name_the_parameter(values, message):
    with pytest.raises(ModelInputError, match=re.escape(message)):
        AllocatorSettings(**values).validate()
