"""The acceptance figures of a run (emff_system.metrics), on hand-made runs with known answers."""
import numpy as np

from emff_system.metrics import momentum_difference, summary, wheel_spread
from emff_system.scenarios import FormationSpec, formation_scenarios, scenarios
from orbit_plant.environment import Orbit
from orbit_plant.formation import paper_targets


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


def _maintenance_run(drift_per_orbit: float, swing: float = 0.0, orbits: float = 2.0, samples: int = 401) -> dict:
    """Five wheels sharing a periodic L = (0, 0, 30 sin(2πt/T)) N·m·s; wheel 1 departs from L/5 by
    ``drift_per_orbit``·(t/T) + ``swing``·cos(2πt/T) (fractions of max |L| = 30), wheel 2 takes the
    opposite, so Σ h_j = L."""
    T = Orbit().period
    t = np.linspace(0.0, orbits * T, samples)
    L = np.zeros((samples, 3))
    L[:, 2] = 30.0 * np.sin(2.0 * np.pi * t / T)
    h = np.repeat((L / 5.0)[:, None, :], 5, axis=1)
    departure = 30.0 * (drift_per_orbit * t / T + swing * np.cos(2.0 * np.pi * t / T))
    h[:, 0, 0] += departure
    h[:, 1, 0] -= departure
    targets = paper_targets("maintenance")
    return {"t": t, "r": np.repeat(targets[None], samples, axis=0), "sigma": np.zeros((samples, 5, 3)), "h": h,
            "L": L, "mu": np.zeros((samples, 5))}


def _runs(conventional: dict) -> dict:
    targets = paper_targets("maintenance")
    proposed = _maintenance_run(0.0)
    return {system: {"run": run, "summary": summary(run, targets, 5)}
            for system, run in (("EmffProposed", proposed), ("EmffConventional", conventional))}


def test_wheel_spread_per_sample_and_momentum_difference():
    run = _maintenance_run(0.04)
    spread = wheel_spread(run, 5)
    assert np.allclose(spread, 0.04 * run["t"] / Orbit().period, rtol=0, atol=1e-12)
    other = dict(run, L=run["L"] + [0.0, 0.3, 0.0])   # 1 % of max |L| = 30 N·m·s
    assert np.isclose(momentum_difference(other, run), 0.01, rtol=1e-12)


def test_conventional_acceptance_needs_a_secular_spread_beyond_one_percent_and_the_same_L():
    """The conventional h_j spread apart after one orbit while Σ h_j follows the same L.
    A drift of 4 %/orbit passes; a periodic swing of the same size (back after every orbit) fails
    the growth check; a drift of 0.5 %/orbit fails the one-orbit check; a different L fails the last."""
    def verdicts(conventional):
        return {name.split(": ")[1]: ok for name, ok, _ in scenarios()["maintenance"].checks(_runs(conventional))
                if "conventional" in name}
    assert all(verdicts(_maintenance_run(0.04)).values()) and len(verdicts(_maintenance_run(0.04))) == 3
    swing = verdicts(_maintenance_run(0.0, swing=0.04))   # 4 % at every whole orbit
    assert swing["max |h_j - L/5| after 1 orbit > the proposed law's 1% bound"]
    assert not swing["the spread grows secularly (after 2 orbits >= 1.5x after 1)"]
    slow = verdicts(_maintenance_run(0.005))
    assert not slow["max |h_j - L/5| after 1 orbit > the proposed law's 1% bound"]
    assert slow["the spread grows secularly (after 2 orbits >= 1.5x after 1)"]
    shifted = _maintenance_run(0.04)
    shifted["L"] = shifted["L"] * 1.02
    assert not verdicts(shifted)["L within 1% of max |L| of the proposed law's L"]


def test_maintenance_acceptance_applies_at_any_n():
    """The paper's bounds (position error <= 1 mm, |sigma| <= 1e-4, wheels within 1 % of L/m) on a
    generated formation of 8 satellites, and with the wheel count a run had in effect."""
    case = formation_scenarios(FormationSpec("lattice", 8))["maintenance"]
    good = {"wheel_spread_max": 0.009, "position_error_max": 9e-4, "sigma_max": 9e-5}
    checks = case.checks({"EmffProposed": {"summary": good}})
    assert [name for name, _, _ in checks] == ["maintenance, proposed: max |h_j - L/8| <= 1% of max |L|",
                                               "maintenance, proposed: position error <= 1 mm",
                                               "maintenance, proposed: |sigma| <= 1e-4"]
    assert all(ok for _, ok, _ in checks)
    for key, value in (("wheel_spread_max", 0.011), ("position_error_max", 1.1e-3), ("sigma_max", 1.1e-4)):
        failed = [name for name, ok, _ in case.checks({"EmffProposed": {"summary": {**good, key: value}}}) if not ok]
        assert len(failed) == 1, key
    three = case.in_effect(case.targets, 3).checks({"EmffProposed": {"summary": good}})
    assert three[0][0] == "maintenance, proposed: max |h_j - L/3| <= 1% of max |L|"
