"""The compiled limit loop against the in-process loop, the allocator's compiled warm path against its
Python path, and the in-process loop against a trajectory stored before the controller and the
allocator were compiled."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dipole_allocator.allocation import DipoleAllocator
from emff_system import limit_loop, reference_loop
from emff_system.scenarios import scenarios
from emff_system.systems import SYSTEMS

REFERENCE = Path(__file__).parent / "data" / "maintenance_300s_reference.npz"


@pytest.mark.parametrize("scenario, system, orbits", [
    ("maintenance", "EmffProposed", 0.05), ("maintenance", "EmffConventional", 0.01),
    ("unloading", "EmffUnloading", 0.01), ("reconfiguration", "EmffProposed", 0.01)])
def test_limit_loop_is_bitwise_the_in_process_loop(scenario, system, orbits):
    compiled = limit_loop.run(scenario, system, orbits=orbits, record_every=1)
    python = reference_loop.run(scenario, system, orbits=orbits, record_every=1)
    assert compiled.keys() == python.keys()
    for key in python:
        np.testing.assert_array_equal(compiled[key], python[key], err_msg=key)


def test_warm_path_compiled_equals_python(monkeypatch):
    """The same commands through the compiled warm path and through the Python strategy (the fast
    path switched off) give the same dipoles, multipliers and residuals, bit for bit."""
    commands = [(s.r.copy(), s.commands.f_cmd.copy(), s.commands.tau_cmd.copy())
                for s in reference_loop.steps(scenarios()["reconfiguration"], SYSTEMS["EmffProposed"], orbits=0.005)]
    fast = DipoleAllocator(5)
    results = [fast.solve(*c) for c in commands]
    slow = DipoleAllocator(5)
    monkeypatch.setattr(slow, "_warm_solve", lambda *args: None)
    for c, a in zip(commands, results):
        b = slow.solve(*c)
        for name in ("mu_sin", "mu_cos", "multipliers"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        assert (a.residual, a.status) == (b.residual, b.status)


def test_in_process_loop_matches_the_stored_trajectory():
    """300 s of maintenance against ``tests/data/maintenance_300s_reference.npz`` (the numpy
    controller and allocator): the state to ~1e-13 of its size (σ absolutely: it is ~4e-8), the peak
    dipoles to 1e-9 (the Newton stop leaves each solution that much freedom)."""
    ref = np.load(REFERENCE)
    run = reference_loop.run("maintenance", orbits=300 / 5926.0, record_every=10)
    np.testing.assert_array_equal(run["t"], ref["t"])
    np.testing.assert_array_equal(run["status"], ref["status"])
    for key in ("r", "h", "L"):
        assert np.abs(run[key] - ref[key]).max() <= 1e-12 * np.abs(ref[key]).max(), key
    assert np.abs(run["sigma"] - ref["sigma"]).max() <= 1e-14
    assert np.abs(run["mu"] - ref["mu"]).max() <= 1e-9 * np.abs(ref["mu"]).max()
