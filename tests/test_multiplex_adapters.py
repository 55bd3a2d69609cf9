"""Adapter tier: the plant and allocator slaves of a multiplexed build (``build.py --frequencies``),
driven directly, against the core."""
import json

import numpy as np
import pytest

from dipole_allocator.allocation import DipoleAllocator as CoreAllocator
from dipole_allocator.settings import AllocatorSettings
from emff_controller.kinematics import ControllerParams, control
from emff_fmus.dipole_allocator_fmu import DipoleAllocator
from emff_fmus.orbit_plant_fmu import OrbitPlant
from fmi_adapter.build_config import FILE_NAME
from orbit_plant.dynamics import PlantInputs, propagate
from orbit_plant.formation import PAPER_AC_FREQUENCY, PAPER_INERTIA, PAPER_MASS, default_positions
from orbit_plant.multiplexing import Multiplexing
from orbit_plant.parameters import PlantParams

N, ASSIGNMENT = 4, "groups:2"   # K = 3: frequency 1 {1, 2}, 2 {1..4}, 3 {3, 4}


@pytest.fixture
def resources(tmp_path):
    (tmp_path / FILE_NAME).write_text(json.dumps({"satellites": N, "frequencies": ASSIGNMENT}))
    return str(tmp_path)


def start(slave):
    slave.setup_experiment(0.0)
    slave.enter_initialization_mode()
    return slave


def command():
    r = default_positions(N)
    p = ControllerParams(mass=np.full(N, PAPER_MASS), inertia=np.tile(PAPER_INERTIA, (N, 1, 1)), rw_count=N,
                         r_d=r + 0.01, sigma_d=np.zeros((N, 3)))
    z = np.zeros((N, 3))
    out = control(100.0, r, z, z, z, z, p)
    return r, out.f_cmd, out.tau_cmd


def test_a_multiplexed_build_adds_the_amplitudes_of_frequencies_2_to_k(resources):
    names = {v.name for v in start(DipoleAllocator(instance_name="a", resources=resources)).vars.values()}
    plant = {v.name for v in start(OrbitPlant(instance_name="p", resources=resources)).vars.values()}
    for q in (2, 3):
        for base in ("mu_sin", "mu_cos"):
            assert f"{base}_{q}[{N},3]" in names and f"{base}_{q}[{N},3]" in plant
    assert not any(name.startswith(("mu_sin_4", "mu_sin_1")) for name in names | plant)
    assert "mu_sin[1,1]" in names and "mu_sin[1,1]" in plant   # frequency 1 keeps its names


def test_multiplexed_allocator_and_plant_slaves_equal_the_core(resources):
    plan = Multiplexing.parse(ASSIGNMENT, N)
    allocator = start(DipoleAllocator(instance_name="a", resources=resources))
    r, f, tau = command()
    allocator.r[...], allocator.f_cmd[...], allocator.tau_cmd[...] = r, f, tau
    allocator.exit_initialization_mode()
    assert allocator.guard.error is None and allocator.status == 0 and allocator.residual <= 1e-9
    expected = CoreAllocator(N, AllocatorSettings(multiplexing=plan)).solve(r, f, tau)
    per = [CoreAllocator(N, AllocatorSettings(multiplexing=plan)).unknowns.per_frequency(m)
           for m in (expected.mu_sin, expected.mu_cos)]
    np.testing.assert_array_equal(allocator.mu_sin, per[0][0])
    np.testing.assert_array_equal(allocator.mu_sin_q, per[0][1:])
    np.testing.assert_array_equal(allocator.mu_cos_q, per[1][1:])
    assert allocator.mu_sin_q[0].any()   # frequency 2 is every satellite's: used

    plant = start(OrbitPlant(instance_name="p", resources=resources))
    plant.r0[...] = r
    u = plant.inputs
    u.mu_sin[...], u.mu_cos[...] = allocator.mu_sin, allocator.mu_cos
    u.mu_sin_q[...], u.mu_cos_q[...] = allocator.mu_sin_q, allocator.mu_cos_q
    plant.exit_initialization_mode()
    assert plant.guard.error is None
    np.testing.assert_allclose(plant.f_em[1:], f[1:], rtol=0, atol=1e-9 * np.abs(f).max())
    assert plant.do_step(0.0, 0.1)
    p = PlantParams(mass=np.full(N, PAPER_MASS), inertia=np.tile(PAPER_INERTIA, (N, 1, 1)), rw_count=N,
                    ac_frequency=PAPER_AC_FREQUENCY["maintenance"], multiplexing=plan)
    X0 = np.zeros((5, N, 3))
    X0[0] = r
    inputs = PlantInputs(u.mu_sin, u.mu_cos, np.zeros((N, 3)), np.zeros((N, 3)), u.mu_sin_q, u.mu_cos_q)
    np.testing.assert_array_equal(plant.X, propagate(0.0, X0, inputs, p, 0.1))


def test_a_multiplexed_allocator_refuses_the_drift_phase(resources):
    allocator = start(DipoleAllocator(instance_name="a", resources=resources))
    allocator.ac_phase = 1
    allocator.exit_initialization_mode()
    assert "needs one AC frequency" in str(allocator.guard.error)
