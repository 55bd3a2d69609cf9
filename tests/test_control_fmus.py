"""Integration tier: the control FMUs built by build.py, validated, and run in closed loop with the
plant FMU through FMPy (a fixed-step Gauss-Seidel loop: controller → allocator → plant)."""
import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from fmu_driver import Driver
from orbit_plant.formation import paper_targets

CONTROL_FMUS = ("EmffController", "ConventionalController", "MomentumUnloader", "DipoleAllocator")
STATE = ("r", "v", "sigma", "omega", "h")


@pytest.mark.parametrize("name", CONTROL_FMUS)
def test_control_fmus_validate_with_units_and_descriptions(fmu_dir, name):
    fmu = fmu_dir / f"{name}.fmu"
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu))
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type == "Real":
            assert v.unit, v.name


def test_interface_names_match_across_fmus(fmu_dir):
    """Same name for the same quantity on both ends of every connection (interfaces.md)."""
    names = {n: {v.name: v for v in read_model_description(str(fmu_dir / f"{n}.fmu")).modelVariables}
             for n in ("OrbitPlant",) + CONTROL_FMUS}
    plant, ctl, conv, alloc, unl = (names[n] for n in ("OrbitPlant", "EmffController", "ConventionalController",
                                                       "DipoleAllocator", "MomentumUnloader"))
    for base in STATE:
        for c in (ctl, conv):
            assert plant[f"{base}[5,3]"].causality == "output" and c[f"{base}[5,3]"].causality == "input"
            assert plant[f"{base}[5,3]"].unit == c[f"{base}[5,3]"].unit
    for base in ("f_cmd", "tau_cmd"):
        assert ctl[f"{base}[1,1]"].causality == "output" and alloc[f"{base}[1,1]"].causality == "input"
    for base in ("mu_sin", "mu_cos"):
        assert alloc[f"{base}[2,2]"].causality == "output" and plant[f"{base}[2,2]"].causality == "input"
    assert ctl["hdot_cmd[3,1]"].causality == "output" and plant["hdot_cmd[3,1]"].causality == "input"
    assert unl["mu_dc[5,1]"].causality == "output" and plant["mu_dc[5,1]"].causality == "input"
    assert plant["tau_em[1,1]"].causality == "output" and conv["tau_em[1,1]"].causality == "input"
    assert plant["B_earth[1]"].causality == "output" and unl["B_earth[1]"].causality == "input"


def closed_loop(fmu_dir, duration, dt=0.1, controller="EmffController", objective=0):
    plant = Driver(fmu_dir / "OrbitPlant.fmu", "plant")
    ctl = Driver(fmu_dir / f"{controller}.fmu", "controller")
    alloc = Driver(fmu_dir / "DipoleAllocator.fmu", "allocator")
    for d in (plant, ctl, alloc):
        d.slave.setupExperiment(startTime=0.0)
        d.slave.enterInitializationMode()
    ctl.set_array("r_d", paper_targets())
    alloc.set({"objective": objective})
    for d in (plant, ctl, alloc):
        d.slave.exitInitializationMode()
    L_max = 0.0
    for k in range(int(round(duration / dt))):
        t = k * dt
        for name in STATE:
            ctl.set_array(name, plant.get_array(name, (5, 3)))
        if controller == "ConventionalController":
            ctl.set_array("tau_em", plant.get_array("tau_em", (5, 3)))
        ctl.slave.doStep(t, dt)
        alloc.set_array("r", plant.get_array("r", (5, 3)))
        alloc.set_array("f_cmd", ctl.get_array("f_cmd", (5, 3)))
        alloc.set_array("tau_cmd", ctl.get_array("tau_cmd", (5, 3)))
        alloc.slave.doStep(t, dt)
        assert alloc.get("status") == 0, alloc.messages
        plant.set_array("mu_sin", alloc.get_array("mu_sin", (5, 3)))
        plant.set_array("mu_cos", alloc.get_array("mu_cos", (5, 3)))
        plant.set_array("hdot_cmd", ctl.get_array("hdot_cmd", (5, 3)))
        plant.slave.doStep(t, dt)
        L = plant.get_array("L", (3,))
        L_max = max(L_max, np.linalg.norm(L))
    return plant, ctl, alloc, L_max


def test_closed_loop_through_fmus_holds_the_formation_with_uniform_wheels(fmu_dir):
    """Maintenance (paper Sec. V-A), 100 s at 0.1 s through the FMUs: formation held to 1 mm, every
    wheel at L/5 (σ stays ≈ 0, so body and frame I coincide to 1e-4)."""
    plant, _, alloc, L_max = closed_loop(fmu_dir, 100.0)
    assert np.abs(plant.get_array("r", (5, 3)) - paper_targets()).max() < 1e-3
    assert np.abs(plant.get_array("sigma", (5, 3))).max() < 1e-4
    h, L = plant.get_array("h", (5, 3)), plant.get_array("L", (3,))
    assert L_max > 1.0
    assert np.abs(h - L / 5).max() < 1e-3 * L_max
    assert alloc.get("residual") <= 1e-9


def test_allocator_fmu_failure_status_and_rollback(fmu_dir):
    alloc = Driver(fmu_dir / "DipoleAllocator.fmu", "allocator")
    alloc.initialise(values={"mu_max": 10.0, "restarts": 1})
    alloc.set_array("r", paper_targets())
    r = paper_targets()
    f = np.zeros((5, 3))
    f[0] = 1e-3 * (r[0] - r[1]) / np.linalg.norm(r[0] - r[1])  # a central pair: conserves momentum
    f[1] = -f[0]
    alloc.set_array("f_cmd", f)
    alloc.slave.doStep(0.0, 0.1)  # unreachable within mu_max: held, reported, not an error
    assert alloc.get("status") == 2 and alloc.get("failures") == 1
    assert any(status == 1 and "mu_max = 10" in text for status, text in alloc.messages)
    alloc.slave.doStep(0.1, 0.1)
    assert alloc.get("failures") == 2            # counted at every step, for masters that sample
    alloc.free()
    alloc = Driver(fmu_dir / "DipoleAllocator.fmu", "allocator")
    alloc.initialise(values={"mu_max": 10.0, "restarts": 1, "stop_on_failure": True})
    alloc.set_array("r", paper_targets())
    alloc.set_array("f_cmd", f)
    with pytest.raises(FMICallException) as info:
        alloc.slave.doStep(0.0, 0.1)
    assert info.value.status == 3 and "allocation failed" in alloc.errors()
    alloc.free()


def test_allocator_fmu_state_round_trip(fmu_dir):
    _, ctl, alloc, _ = closed_loop(fmu_dir, 1.0)
    state = alloc.slave.getFMUstate()
    alloc.slave.doStep(1.0, 0.1)
    first = alloc.get_array("mu_sin", (5, 3))
    alloc.slave.setFMUstate(state)
    alloc.slave.doStep(1.0, 0.1)
    np.testing.assert_array_equal(alloc.get_array("mu_sin", (5, 3)), first)
