"""Integration tier: the component FMUs built by build.py, validated, run in closed loop by the
master and fed the in-process reference loop's commands."""
import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from cosim.algorithm.master import Master
from emff_system.archives import connections
from emff_system.reference_loop import steps
from emff_system.scenarios import scenarios
from emff_system.systems import SYSTEMS, models
from fmu_driver import Driver
from modelbase.names import base_name
from orbit_plant.formation import paper_targets

@pytest.mark.parametrize("name", models())
def test_fmus_validate_with_units_and_descriptions(fmu_dir, name):
    fmu = fmu_dir / f"{name}.fmu"
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu))
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type == "Real":
            assert v.unit, v.name


@pytest.mark.parametrize("name", models())
def test_outputs_in_initialization_mode_are_the_initial_outputs(fmu_dir, name):
    """Every output read in Initialization Mode (FMPy) equals its value after exitInitializationMode."""
    d = Driver(fmu_dir / f"{name}.fmu", name)
    outputs = [v.name for v in d.md.modelVariables if v.causality == "output"]
    d.slave.setupExperiment(startTime=0.0)
    d.slave.enterInitializationMode()
    during = [d.get(output) for output in outputs]
    d.slave.exitInitializationMode()
    assert during == [d.get(output) for output in outputs] and not d.messages
    d.free()


def test_allocator_fmu_allocates_the_inputs_set_in_initialization_mode(fmu_dir):
    alloc = Driver(fmu_dir / "DipoleAllocator.fmu", "allocator")
    alloc.slave.setupExperiment(startTime=0.0)
    alloc.slave.enterInitializationMode()
    assert alloc.get("status") == 2 and not alloc.get_array("mu_sin", (5, 3)).any()   # no positions yet
    step = next(steps(scenarios()["maintenance"], SYSTEMS["EmffProposed"], orbits=1.0 / 5926.0))
    alloc.set_array("r", step.r)
    alloc.set_array("f_cmd", step.commands.f_cmd)
    alloc.set_array("tau_cmd", step.commands.tau_cmd)
    assert alloc.get("status") == 0
    mu_sin = alloc.get_array("mu_sin", (5, 3))
    alloc.slave.exitInitializationMode()
    np.testing.assert_array_equal(alloc.get_array("mu_sin", (5, 3)), mu_sin)
    alloc.free()


@pytest.mark.parametrize("system", list(SYSTEMS))
def test_every_connection_joins_an_output_to_an_input_of_the_same_name_and_unit(fmu_dir, system):
    """Same name for the same quantity on both ends of every connection, every element connected."""
    descriptions = {element: read_model_description(str(fmu_dir / f"{model}.fmu"))
                    for element, model in SYSTEMS[system].instances.items()}
    variables = {element: {v.name: v for v in md.modelVariables} for element, md in descriptions.items()}
    expanded = connections(SYSTEMS[system], descriptions)
    for source, output, target, input_ in expanded:
        a, b = variables[source][output], variables[target][input_]
        assert (a.causality, b.causality, output) == ("output", "input", input_)
        assert a.unit == b.unit, (output, a.unit, b.unit)
    for source, target in SYSTEMS[system].connections:
        element, base = target.split(".")
        assert sum(base_name(name) == base for name in variables[element]) == \
            sum(end == element and base_name(name) == base for _, _, end, name in expanded)


def test_closed_loop_through_fmus_holds_the_formation_with_uniform_wheels(ssp_dir):
    """Maintenance (paper Sec. V-A), 100 s at 0.1 s through the FMUs: formation held to 1 mm, every
    wheel at L/5 (σ stays ≈ 0, so body and frame I coincide to 1e-4)."""
    with Master(ssp_dir / "EmffProposed.ssp") as master:
        rec = master.run(stop_time=100.0, record=["plant.r", "plant.sigma", "plant.h", "plant.L", "allocator.status",
                                                  "allocator.residual"], output_interval=0.1)
    data = rec.array()
    r, sigma, h = (data[-1, 1 + 15 * k:16 + 15 * k].reshape(5, 3) for k in range(3))
    L, status, residual = data[:, 46:49], data[1:, 49], data[-1, 50]
    L_max = np.linalg.norm(L, axis=1).max()
    assert np.abs(r - paper_targets()).max() < 1e-3
    assert np.abs(sigma).max() < 1e-4
    assert L_max > 1.0
    assert np.abs(h - L[-1] / 5).max() < 1e-3 * L_max
    assert (status == 0).all() and residual <= 1e-9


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
    """Warmed up on the reference loop's first second of commands, the allocator's FMU state
    restores its warm start: the next step repeats bitwise."""
    alloc = Driver(fmu_dir / "DipoleAllocator.fmu", "allocator")
    alloc.initialise()
    for step in steps(scenarios()["maintenance"], SYSTEMS["EmffProposed"], orbits=1.0 / 5926.0):
        alloc.set_array("r", step.r)
        alloc.set_array("f_cmd", step.commands.f_cmd)
        alloc.set_array("tau_cmd", step.commands.tau_cmd)
        alloc.slave.doStep(step.t, 0.1)
    state = alloc.slave.getFMUstate()
    alloc.slave.doStep(1.0, 0.1)
    first = alloc.get_array("mu_sin", (5, 3))
    alloc.slave.setFMUstate(state)
    alloc.slave.doStep(1.0, 0.1)
    np.testing.assert_array_equal(alloc.get_array("mu_sin", (5, 3)), first)
    alloc.free()
