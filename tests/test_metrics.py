"""The acceptance figures of a run (emff_system.metrics), on hand-made runs with known answers."""
import numpy as np

from emff_system.metrics import summary


def test_wheel_spread_is_the_euclidean_deviation_relative_to_max_L():
    """h_j − L/5 = (3, 4, 0)·1e-2 N·m·s on one wheel, |L| up to 10 N·m·s: spread 5e-3 (not 4e-3)."""
    t = np.array([0.0, 1.0])
    L = np.array([[0.0, 0.0, 5.0], [0.0, 0.0, 10.0]])
    h = np.repeat((L / 5)[:, None, :], 5, axis=1)
    h[1, 2] += [0.03, 0.04, 0.0]
    targets = np.arange(15.0).reshape(5, 3)
    r = np.repeat(targets[None], 2, axis=0)
    r[1, 4, 1] += 2e-4
    run = {"t": t, "r": r, "sigma": np.zeros((2, 5, 3)), "h": h, "L": L, "mu": np.full((2, 5), 7.0)}
    figures = summary(run, targets, 5)
    assert np.isclose(figures["wheel_spread_max"], 0.05 / 10.0, rtol=1e-12)
    assert np.isclose(figures["wheel_spread_final"], 0.05 / 10.0, rtol=1e-12)
    assert np.isclose(figures["position_error_max"], 2e-4, rtol=1e-9)
    assert figures["max_L"] == 10.0 and figures["mu_peak"] == 7.0
