"""Integration tier: OrbitPlant.fmu built by build.py, validated and simulated with FMPy."""
import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException

from fmu_driver import Driver
from orbit_plant.dynamics import PlantInputs, propagate
from orbit_plant.parameters import PlantParams
from orbit_plant.formation import PAPER_INERTIA, default_positions


@pytest.fixture
def plant(fmu_dir):
    return fmu_dir / "OrbitPlant.fmu"


def test_fmu_has_every_array_of_the_formation(plant):
    """Validation, units and descriptions: tests/test_control_fmus.py, for every model."""
    md = read_model_description(str(plant))
    names = {v.name for v in md.modelVariables}
    for base in ("r", "v", "sigma", "omega", "h", "f_em", "tau_em", "mu_sin", "mu_cos", "mu_dc", "hdot_cmd",
                 "r0", "v0", "sigma0", "omega0", "h0"):
        assert f"{base}[5,3]" in names
    assert {"L[3]", "P[3]", "B_earth[3]", "mass[5]", "inertia[5,3,3]", "rw_count", "em_model"} <= names
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate


def test_fmpy_simulation_equals_core(plant, rng):
    """Constant dipole inputs through fmpy.simulate_fmu, then the same run on the core directly."""
    mu = rng.normal(scale=2e3, size=(3, 5, 3))
    names = [f"{b}[{j + 1},{k + 1}]" for b in ("mu_sin", "mu_cos", "mu_dc") for j in range(5) for k in range(3)]
    signals = np.array([(0.0, *mu.ravel()), (10.0, *mu.ravel())],
                       dtype=[("time", float)] + [(name, float) for name in names])
    result = simulate_fmu(str(plant), stop_time=10.0, step_size=0.5, output_interval=0.5, input=signals,
                          output=[f"r[{j + 1},{k + 1}]" for j in range(5) for k in range(3)] + ["L[3]"])
    assert len(result) == 21
    p = PlantParams(mass=np.full(5, 200.0), inertia=np.tile(PAPER_INERTIA, (5, 1, 1)), rw_count=5)
    X = np.zeros((5, 5, 3))
    X[0] = default_positions(5)
    u = PlantInputs(*mu, np.zeros((5, 3)))
    for k in range(20):
        X = propagate(k * 0.5, X, u, p, 0.5)
    final = np.array([result[-1][f"r[{j + 1},{k + 1}]"] for j in range(5) for k in range(3)]).reshape(5, 3)
    np.testing.assert_allclose(final, X[0], rtol=0, atol=1e-12)
    assert np.abs(final - default_positions(5)).max() > 1e-4  # the dipoles did act


def test_fmu_state_get_set_and_serialise_restore_a_run(plant, rng):
    d = Driver(plant)
    d.initialise()
    d.set_array("mu_sin", rng.normal(scale=2e3, size=(5, 3)))
    for k in range(5):
        d.slave.doStep(k * 1.0, 1.0)
    state = d.slave.getFMUstate()
    blob = d.slave.serializeFMUstate(state)
    reference = []
    for k in range(5, 10):
        d.slave.doStep(k * 1.0, 1.0)
        reference.append(d.get_array("r", (5, 3)))
    d.slave.setFMUstate(state)
    again = []
    for k in range(5, 10):
        d.slave.doStep(k * 1.0, 1.0)
        again.append(d.get_array("r", (5, 3)))
    np.testing.assert_array_equal(np.array(again), np.array(reference))
    d.slave.setFMUstate(d.slave.deSerializeFMUstate(blob))
    d.slave.doStep(5.0, 1.0)
    np.testing.assert_array_equal(d.get_array("r", (5, 3)), reference[0])
    d.slave.freeFMUstate(state)
    d.free()


@pytest.mark.parametrize("values, phase, message", [
    ({"mass[3]": -5.0}, "init", "mass[3] = -5.0 kg of satellite 3"),
    ({"mass[2]": float("nan")}, "init", "mass[2] = nan"),
    ({"inertia[2,1,2]": 3.0}, "init", "inertia[2,*,*] of satellite 2 is not symmetric"),
    ({"inertia[4,3,3]": -1.0}, "init", "inertia[4,*,*] of satellite 4 is not positive definite"),
    ({"r0[2,1]": 0.0, "r0[2,2]": 0.0, "r0[2,3]": 0.3}, "init", "satellites 2 and 5 are 0.3 m apart"),
    ({"rw_count": 7}, "init", "rw_count = 7 must lie in 1..5"),
    ({"sigma0[1,2]": float("inf")}, "init", "sigma0[1,2] = inf"),
    ({"mu_sin[2,3]": float("nan")}, "step", "mu_sin[2,3] = nan is not finite (satellite 2)"),
    ({"hdot_cmd[1,1]": float("-inf")}, "step", "hdot_cmd[1,1] = -inf"),
])
def test_bad_input_gives_error_status_naming_variable(plant, values, phase, message):
    d = Driver(plant)
    d.slave.setupExperiment(startTime=0.0)
    d.slave.enterInitializationMode()
    if phase == "init":
        d.set(values)
        with pytest.raises(FMICallException) as info:
            d.slave.exitInitializationMode()
    else:
        d.slave.exitInitializationMode()
        d.set(values)
        with pytest.raises(FMICallException) as info:
            d.slave.doStep(0.0, 1.0)
    assert info.value.status == 3  # fmi2Error, not discard or fatal
    assert message in d.errors()
    r = d.get_array("r", (5, 3))
    assert np.all(np.isfinite(r))
    d.free()


def test_outputs_hold_the_initial_state_in_initialization_mode(plant):
    """FMPy: instantiate, setupExperiment, enterInitializationMode, setReal r0 → getReal r is it,
    before exitInitializationMode; a bad parameter there is a warning, then the error at exit."""
    d = Driver(plant)
    d.slave.setupExperiment(startTime=0.0)
    d.slave.enterInitializationMode()
    np.testing.assert_array_equal(d.get_array("r", (5, 3)), default_positions(5))
    d.set({"r0[1,1]": -7.5, "omega0[2,3]": 1e-3})
    assert d.get("r[1,1]") == -7.5 and d.get("omega[2,3]") == 1e-3
    L = d.get_array("L", (3,))
    assert L[2] != 0.0                                   # J ω of satellite 2
    d.set({"mass[3]": -5.0})
    assert d.get("r[1,1]") == -7.5                       # fmi2OK, the last values
    assert any(status == 1 and "mass[3] = -5.0 kg of satellite 3" in text for status, text in d.messages)
    assert not d.errors()
    with pytest.raises(FMICallException) as info:
        d.slave.exitInitializationMode()
    assert info.value.status == 3 and "mass[3] = -5.0 kg of satellite 3" in d.errors()
    d.free()


def test_collision_during_run_stops_with_error_naming_the_pair(plant):
    d = Driver(plant)
    d.initialise(values={"r0[1,1]": -1.5, "r0[1,2]": 30.0, "r0[1,3]": 0.0, "v0[1,1]": 0.2,
                         "r0[2,1]": 1.5, "r0[2,2]": 30.0, "r0[2,3]": 0.0, "v0[2,1]": -0.2,
                         "gravity_gradient": False})
    with pytest.raises(FMICallException) as info:
        for k in range(20):
            d.slave.doStep(k * 1.0, 1.0)
    assert info.value.status == 3
    assert "satellites 1 and 2 are" in d.errors()
    d.free()


def test_fmpy_cli_simulates_the_plant(plant, tmp_path):
    import subprocess
    import sys
    out = tmp_path / "out.csv"
    subprocess.run([sys.executable, "-m", "fmpy.cli", "simulate", str(plant), "--stop-time", "100",
                    "--output-interval", "0.1", "--output-file", str(out)], check=True)
    lines = out.read_text().splitlines()
    assert len(lines) == 1002 and lines[0].startswith('"time","r[1,1]"')
