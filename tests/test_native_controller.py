"""System tier: a controller not made with pythonfmu (examples/native_controller/, plain C, built with
``cc`` by its build.py) passes fmpy validate, computes the ConventionalController's commands, refuses
bad calls with a logged fmi2Error, and, swapped into EmffConventional.ssp, runs the conventional
loop like the original in the project's master, in libcosim and in the ecos CLI."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from cosim.algorithm.master import Master
from ecos_tools import install_ecos, moving, simulate
from emff_system.scenarios import DEFAULT_SCENARIO
from emff_system.swap import swap_ssp
from fmu_driver import Driver
from modelbase.names import base_name

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "native_controller"
STATE_SCALES = {"r": 10.0, "v": 1e-3, "sigma": 0.3, "omega": 1e-2, "h": 0.1, "tau_em": 1e-4}
COMMAND_NAMES = ("f_cmd", "tau_cmd", "hdot_cmd")
N = 5
PLANT_OUTPUTS = ("r", "v", "sigma", "omega", "h", "L")
STOP = 20.0          # s simulated
JACOBI_STEP = 0.02   # s: libcosim and ecos step Jacobi-style, unstable at the SSP's 0.1 s (see test_libcosim)


@pytest.fixture(scope="module")
def native_fmu(tmp_path_factory) -> Path:
    """NativePdController.fmu built by the example's own command (which validates it)."""
    out = tmp_path_factory.mktemp("native") / "NativePdController.fmu"
    done = subprocess.run([sys.executable, str(EXAMPLE / "build.py"), "-o", str(out)], capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.splitlines()[-1] == f"{out}: ok"
    return out


def test_the_native_fmu_passes_fmpy_validate(native_fmu):
    assert validate_fmu(str(native_fmu)) == []


def test_its_interface_is_the_conventional_controllers(native_fmu, fmu_dir):
    """Names, causality, variability, type, unit, description and start of every variable, in the
    same order (and so with the same value references)."""
    def start(v):
        if v.start is None:
            return float("nan")
        return v.start.lower() == "true" if v.type == "Boolean" else float(v.start)

    def interface(fmu):
        return [(v.name, v.causality, v.variability, v.type, v.unit, v.description, start(v))
                for v in read_model_description(str(fmu)).modelVariables]
    ours, theirs = interface(native_fmu), interface(fmu_dir / "ConventionalController.fmu")
    assert len(ours) == len(theirs) == 227
    assert [v[:-1] for v in ours] == [v[:-1] for v in theirs]
    # pythonfmu writes start values to 16 significant digits, the native FMU's are exact (repr)
    assert [v[-1] for v in ours] == pytest.approx([v[-1] for v in theirs], rel=1e-15, nan_ok=True)


def random_parameters(rng) -> tuple[dict, dict]:
    """A parameter set unlike the defaults (scalars, arrays): three wheels, another orbit, random
    masses, inertias, targets and gains."""
    r_d = rng.normal(0.0, 10.0, (N, 3))
    mass = rng.uniform(100.0, 300.0, N)
    r_d -= mass @ r_d / mass.sum()
    values = {"rw_count": 3, "altitude": 650e3, "phase0": 0.4, "gravity_gradient": True}
    values.update({f"lambda_{g}": rng.uniform(0.005, 20.0) for g in ("p1", "p2", "a1", "a2")})
    arrays = {"mass": mass, "r_d": r_d, "sigma_d": rng.normal(0.0, 0.2, (N, 3)),
              "inertia": np.array([np.diag(rng.uniform(50.0, 150.0, 3)) + 1.0 for _ in range(N)])}
    return values, arrays


def open_loop(fmu: Path, values: dict, arrays: dict, inputs: list[dict], step: float) -> list[np.ndarray]:
    """The commands after each step of ``step`` s from t = 3 s, the inputs set before each step."""
    driver = Driver(fmu)
    try:
        driver.slave.setupExperiment(startTime=3.0)
        driver.slave.enterInitializationMode()
        driver.set(values)
        for name, array in arrays.items():
            driver.set_array(name, array)
        driver.slave.exitInitializationMode()
        out = []
        for k, state in enumerate(inputs):
            for name, array in state.items():
                driver.set_array(name, array)
            driver.slave.doStep(3.0 + k * step, step)
            out.append(np.array([driver.get_array(name, (N, 3)) for name in COMMAND_NAMES]))
        assert not driver.errors()
        return out
    finally:
        driver.free()


@pytest.mark.parametrize("gravity_gradient", [True, False])
def test_open_loop_commands_equal_the_conventional_controllers(native_fmu, fmu_dir, rng, gravity_gradient):
    """Same parameters, same random states at each step (t moves: ô(t) turns): same commands to
    1e-12 of each command's largest magnitude."""
    values, arrays = random_parameters(rng)
    values["gravity_gradient"] = gravity_gradient
    inputs = [{name: rng.normal(0.0, scale, (N, 3)) for name, scale in STATE_SCALES.items()} for _ in range(6)]
    ours = open_loop(native_fmu, values, arrays, inputs, 97.0)
    theirs = open_loop(fmu_dir / "ConventionalController.fmu", values, arrays, inputs, 97.0)
    for a, b in zip(ours, theirs):
        for name, x, y in zip(COMMAND_NAMES, a, b):
            assert np.abs(x - y).max() <= 1e-12 * np.abs(y).max(), name
        assert np.abs(b[0]).max() > 0 and np.abs(b[2]).max() > 0 and np.all(b[1] == 0)
        assert np.all(b[2][3:] == 0)      # satellites 4, 5 carry no wheels (rw_count = 3)


def refused(driver: Driver, call, *args) -> str:
    """The one error message logged by a call that must return fmi2Error."""
    before = len(driver.messages)
    with pytest.raises(FMICallException):
        call(*args)
    messages = [text for status, text in driver.messages[before:] if status == 3]   # fmi2Error
    assert len(messages) == 1, driver.messages[before:]
    return messages[0]


@pytest.fixture
def native(native_fmu):
    driver = Driver(native_fmu)
    yield driver
    driver.slave.freeInstance()


def test_calls_in_the_wrong_state_or_with_bad_arguments_are_refused(native):
    """fmi2Error and one message naming the call and the reason; the instance stays usable."""
    s, vr = native.slave, {name: v.valueReference for name, v in native.vars.items()}
    assert refused(native, s.getReal, [vr["f_cmd[1,1]"]]) == \
        "fmi2GetReal: not allowed in Instantiated (FMI 2.0 co-simulation state machine)"
    assert refused(native, s.doStep, 0.0, 1.0).startswith("fmi2DoStep: not allowed in Instantiated")
    assert refused(native, s.setReal, [9999], [1.0]) == "fmi2SetReal: value reference 9999 is not a variable of this FMU"
    assert refused(native, s.setReal, [vr["rw_count"]], [2.0]) == \
        f"fmi2SetReal: value reference {vr['rw_count']} is rw_count, of another type"
    assert refused(native, s.setReal, [vr["hdot_cmd[2,3]"]], [1.0]) == \
        "fmi2SetReal: hdot_cmd[2,3] is an output: it cannot be set"
    native.initialise()
    assert refused(native, s.setReal, [vr["mass[1]"]], [100.0]) == \
        "fmi2SetReal: mass[1] is a fixed parameter: it cannot be set after exitInitializationMode"
    assert refused(native, s.enterInitializationMode).startswith("fmi2EnterInitializationMode: not allowed in Step")
    native.set_array("r", np.ones((N, 3)))
    s.doStep(0.0, 1.0)
    assert native.get("f_cmd[2,1]") != 0.0


def test_a_non_finite_input_fails_the_instance_until_reset(native):
    native.initialise()
    s = native.slave
    assert refused(native, native.set, {"omega[2,3]": float("nan")}) == "fmi2SetReal: omega[2,3] = nan is not finite"
    assert refused(native, s.doStep, 0.0, 1.0) == \
        "fmi2DoStep: refused, the instance failed earlier: omega[2,3] = nan is not finite"
    s.reset()
    native.initialise()
    s.doStep(0.0, 1.0)
    assert refused(native, s.doStep, 5.0, 1.0) == ("fmi2DoStep: doStep at currentCommunicationPoint = 5 s, but the "
                                                    "FMU is at t = 1 s (steps must be contiguous)")


@pytest.mark.parametrize("values, message", [
    ({"rw_count": 0}, "rw_count = 0 must lie in 1..5"),
    ({"mass[3]": -1.0}, "mass[3] = -1 kg of satellite 3 must be finite and positive"),
    ({"inertia[2,1,2]": 5.0}, "inertia[2,*,*] of satellite 2 is not symmetric"),
    ({"inertia[4,3,3]": -1.0}, "inertia[4,*,*] of satellite 4 is not positive definite"),
    ({"r_d[1,1]": 30.0}, "the targets r_d have their centre of mass at"),
    ({"lambda_a2": -1.0}, "lambda_a2 = -1 must be finite and non-negative"),
])
def test_bad_parameters_fail_exit_initialization_mode(native, values, message):
    s = native.slave
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    native.set(values)
    assert refused(native, s.exitInitializationMode).startswith(f"fmi2ExitInitializationMode: {message}")


def test_fmu_state_round_trip(native, rng):
    """A state saved (and serialized) after two steps replays the next two steps exactly."""
    s = native.slave
    native.initialise(start_time=10.0)
    states = [{name: rng.normal(0.0, scale, (N, 3)) for name, scale in STATE_SCALES.items()} for _ in range(4)]

    def run(ks):
        for k in ks:
            for name, array in states[k].items():
                native.set_array(name, array)
            s.doStep(10.0 + 2.0 * k, 2.0)
        return np.array([native.get_array(name, (N, 3)) for name in COMMAND_NAMES])

    run(range(2))
    saved = s.getFMUstate()
    blob = s.serializeFMUstate(saved)
    first = run(range(2, 4))
    s.setFMUstate(saved)
    assert np.array_equal(run(range(2, 4)), first)
    s.setFMUstate(s.deSerializeFMUstate(blob))
    assert np.array_equal(run(range(2, 4)), first)
    assert refused(native, s.deSerializeFMUstate, blob[:-1]).endswith("are not a state serialized by this FMU")


@pytest.fixture(scope="module")
def swapped(native_fmu, ssp_dir, tmp_path_factory) -> Path:
    """EmffConventional.ssp with the native FMU as its controller."""
    out = tmp_path_factory.mktemp("swapped") / "EmffNative.ssp"
    swap_ssp(ssp_dir / "EmffConventional.ssp", {"controller": native_fmu}, out)
    return out


def final_plant_outputs(ssp: Path, scenario: str = DEFAULT_SCENARIO, step: float | None = None,
                        jacobi: bool = False) -> dict[str, float]:
    """The plant's outputs (frame I and B_j as the plant gives them) after STOP s in the project's master."""
    master = Master(ssp, scenario=scenario, jacobi=jacobi)
    try:
        master.initialise(0.0)
        h = step or master.step_size
        for _ in range(int(round(STOP / h))):
            master.step(h)
        probe = master.probe([f"plant.{name}" for name in PLANT_OUTPUTS])
        return {name.split(".", 1)[1]: value for name, value in zip(probe.names, probe.read())}
    finally:
        master.close()


def assert_same_run(theirs: dict[str, float], ours: dict[str, float], tolerance: float) -> None:
    """Every plant output of ``ours`` within ``tolerance`` of ``theirs``, relative to each quantity's
    largest magnitude; the wheels must have moved (the controller acted)."""
    for base in PLANT_OUTPUTS:
        keys = [k for k in ours if base_name(k) == base]
        a, b = np.array([theirs[k] for k in keys]), np.array([ours[k] for k in keys])
        assert np.abs(a - b).max() <= tolerance * np.abs(b).max(), base
    assert abs(ours["h[1,3]"]) > 0.1


@pytest.mark.parametrize("scenario", [DEFAULT_SCENARIO, "reconfiguration"])
def test_swapped_in_the_master_it_runs_the_conventional_loop(swapped, ssp_dir, scenario):
    """20 s of the conventional loop (the reconfiguration set: wheels on 1-3 only, geomagnetic field,
    random start) with the native controller and with ConventionalController: the same to 1e-9."""
    assert_same_run(final_plant_outputs(ssp_dir / "EmffConventional.ssp", scenario),
                    final_plant_outputs(swapped, scenario), 1e-9)


@pytest.fixture(scope="module")
def jacobi_reference(ssp_dir) -> dict[str, float]:
    """The unswapped SSP in the project's master, Jacobi at JACOBI_STEP, as libcosim and ecos step it."""
    return final_plant_outputs(ssp_dir / "EmffConventional.ssp", step=JACOBI_STEP, jacobi=True)


def test_swapped_in_libcosim(swapped, jacobi_reference):
    done = subprocess.run([sys.executable, str(Path(__file__).parent / "libcosim_run.py"), str(swapped), str(STOP),
                           str(JACOBI_STEP)], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    assert_same_run(jacobi_reference, json.loads(done.stdout.splitlines()[-1]), 1e-9)


@pytest.fixture(scope="module")
def ecos(tmp_path_factory) -> Path:
    found = install_ecos(tmp_path_factory.mktemp("ecos") / "venv")
    if isinstance(found, str):
        pytest.skip(found)
    return found


def test_swapped_in_the_ecos_cli(swapped, jacobi_reference, ecos, tmp_path):
    """ecos runs the SSP itself; it applies a parameter set only when named (--parameterSet), and
    writes 6 decimals."""
    columns = simulate(ecos, swapped, tmp_path / "ecos", STOP, JACOBI_STEP, "--parameterSet", DEFAULT_SCENARIO)
    moving(columns, "controller::hdot_cmd[1,3]", "the native controller's")
    moving(columns, "plant::h[1,3]", "the plant's")
    for name, value in jacobi_reference.items():   # within the CSV's rounding
        assert abs(float(columns[f"plant::{name}[REAL]"][-1]) - value) <= 1e-6, name
