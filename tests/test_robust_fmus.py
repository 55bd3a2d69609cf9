"""FMU tier: bad values through the built FMUs (FMPy) — fmi2Error with a message, never a
non-finite output with status OK, never a traceback; FMU states checked. Cases that fed pythonfmu's
fatal path (serialized states) run in a subprocess each."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from fmu_driver import Driver
from orbit_plant.formation import paper_targets

ROOT = Path(__file__).resolve().parents[1]


def outputs(d: Driver) -> list[float]:
    return [d.get(v.name) for v in d.md.modelVariables if v.causality == "output"]


def assert_refused(d: Driver, call, *args, message: str):
    with pytest.raises(FMICallException) as info:
        call(*args)
    assert info.value.status == 3
    assert message in d.errors(), d.errors()
    assert "Traceback" not in d.errors() and "internal error" not in d.errors()


@pytest.mark.parametrize("values, h, message", [
    ({"r0[1,1]": 1e300}, None, "r0[1,1] = 1e+300 m of satellite 1 is beyond the orbit radius"),
    ({"altitude": 1e300}, None, "altitude = 1e+300 m must be positive and at most 1e+09 m"),
    ({"v0[1,1]": 1e307, "v0[1,2]": 1e307}, None, "output L[1] = inf is not finite"),
    ({"max_step": 1e-300}, 0.1, "needs more than 1e+06 RK4 substeps"),
    ({}, math.inf, "communicationStepSize = inf s must be finite and positive"),
    ({}, 1e300, "communicationStepSize = 1e+300 s needs more than 1e+06 RK4 substeps"),
    ({"em_model": 1, "steps_per_ac_period": 2 ** 31 - 1}, 0.1, "take shorter communication steps"),
])
def test_plant_fmu_refuses_absurd_values(fmu_dir, values, h, message):
    d = Driver(fmu_dir / "OrbitPlant.fmu", "plant")
    d.slave.setupExperiment(startTime=0.0)
    d.slave.enterInitializationMode()
    d.set(values)
    if h is None:
        assert_refused(d, d.slave.exitInitializationMode, message=message)
    else:
        d.slave.exitInitializationMode()
        started = time.perf_counter()
        assert_refused(d, d.slave.doStep, 0.0, h, message=message)
        assert time.perf_counter() - started < 5.0
    assert all(math.isfinite(x) for x in outputs(d))
    d.free()


def test_plant_fmu_refuses_a_nan_communication_point(fmu_dir):
    d = Driver(fmu_dir / "OrbitPlant.fmu", "plant")
    d.initialise()
    assert_refused(d, d.slave.doStep, math.nan, 0.1, message="currentCommunicationPoint = nan s")
    d.free()


def test_controller_fmu_overflow_is_an_error_not_45_nan_outputs(fmu_dir):
    d = Driver(fmu_dir / "EmffController.fmu", "controller")
    d.initialise()
    d.set_array("r", paper_targets())
    d.slave.doStep(0.0, 0.1)
    good = outputs(d)
    d.set({"r[1,1]": 1e300, "r[1,2]": 1e300})
    assert_refused(d, d.slave.doStep, 0.1, 0.1, message="output f_cmd[1,1] = nan is not finite")
    assert outputs(d) == good
    d.free()


def test_allocator_fmu_restarts_and_nan_command(fmu_dir):
    d = Driver(fmu_dir / "DipoleAllocator.fmu", "allocator")
    d.slave.setupExperiment(startTime=0.0)
    d.slave.enterInitializationMode()
    d.set({"restarts": -1})
    assert_refused(d, d.slave.exitInitializationMode, message="restarts = -1 must lie in 0..100")
    d.free()
    d = Driver(fmu_dir / "DipoleAllocator.fmu", "allocator")
    d.initialise()
    d.set_array("r", paper_targets())
    d.set({"f_cmd[2,1]": math.nan})
    assert_refused(d, d.slave.doStep, 0.0, 0.1, message="f_cmd[2,1] = nan is not finite (satellite 2)")
    assert all(math.isfinite(x) for x in outputs(d))
    d.free()


def test_a_parameter_set_after_initialisation_never_takes_effect(fmu_dir):
    """Formerly: after a getFMUstate/setFMUstate round trip the illegal mass took effect. The FMI
    layer may refuse the set itself; either way the mass in effect stays 200 kg."""
    d = Driver(fmu_dir / "OrbitPlant.fmu", "plant")
    reference = Driver(fmu_dir / "OrbitPlant.fmu", "reference")
    for x in (d, reference):
        x.initialise()
        x.set({"mu_sin[1,1]": 3e3, "mu_sin[2,1]": 3e3})
        x.slave.doStep(0.0, 1.0)
    try:
        d.set({"mass[2]": 1.0})
    except FMICallException:
        d.free()
        reference.free()
        return   # refused at the FMI level
    state = d.slave.getFMUstate()
    d.slave.setFMUstate(state)
    d.slave.freeFMUstate(state)
    assert d.get("mass[2]") == 200.0
    for x in (d, reference):
        x.slave.doStep(1.0, 1.0)
    np.testing.assert_array_equal(d.get_array("r", (5, 3)), reference.get_array("r", (5, 3)))
    d.free()
    reference.free()


def test_scenario_fmu_refuses_a_step_of_absurdly_many_inner_steps(fmu_dir):
    d = Driver(fmu_dir / "Maintenance.fmu", "maintenance")
    d.initialise()
    started = time.perf_counter()
    assert_refused(d, d.slave.doStep, 0.0, 1e6, message="communicationStepSize = 1000000.0 s is more than 1e+06 "
                                                         "inner steps of inner_step_size = 0.1 s")
    assert time.perf_counter() - started < 5.0
    d.free()


# -- serialized FMU states, one process each ---------------------------------------------------
STATE_CASE = r"""
import json, sys
from fmpy.fmi1 import FMICallException
from fmu_driver import Driver
from fmi_adapter.fmu_state import HEADER_SIZE, with_header
fmu, case = sys.argv[1], sys.argv[2]
d = Driver(fmu, "robust")
d.initialise()
d.slave.doStep(0.0, 0.1)
state = d.slave.getFMUstate()
blob = bytes(d.slave.serializeFMUstate(state))
d.slave.freeFMUstate(state)
values = json.loads(blob[HEADER_SIZE:])
if case == "garbage":
    blob = with_header(b"\xff not json", True)
elif case == "no header":
    blob = blob[HEADER_SIZE:]
elif case == "wrong-shape X":
    values["_lifecycle"]["internal"]["X"] = [[0.0, 0.0, 0.0]]
elif case == "extra attribute":
    values["n"] = 7
elif case == "other build":
    values["_lifecycle"]["identity"]["guid"] = "{00000000-0000-0000-0000-000000000000}"
elif case == "good":
    pass
if case not in ("garbage", "no header"):
    blob = with_header(json.dumps(values).encode(), True)
status = "ok"
try:
    restored = d.slave.deSerializeFMUstate(blob)
    d.slave.setFMUstate(restored)
    d.slave.freeFMUstate(restored)
except FMICallException as exc:
    status = exc.status
try:
    d.slave.doStep(0.1, 0.1)
    step = "ok"
except FMICallException as exc:
    step = exc.status
d.free()
print(json.dumps({"set": status, "step": step, "errors": d.errors()}))
"""


@pytest.mark.parametrize("case, message", [
    ("garbage", "these bytes are not an FMU state serialized by this FMU (UnicodeDecodeError"),
    ("no header", "bytes are not an FMU state serialized by this FMU (no EMFF-FMU-STATE header)"),
    ("wrong-shape X", "X has shape (1, 3), expected numbers of shape (5, 5, 3)"),
    ("extra attribute", "this FMU state does not hold this FMU's variables: unknown n"),
    ("other build", "this FMU state was saved by another build of OrbitPlant"),
    ("good", None),
])
def test_a_bad_serialized_state_is_an_error_in_its_own_process(fmu_dir, case, message):
    done = subprocess.run([sys.executable, "-c", STATE_CASE, str(fmu_dir / "OrbitPlant.fmu"), case],
                          capture_output=True, text=True, timeout=120, cwd=ROOT,
                          env={**os.environ, "PYTHONPATH": f"{ROOT / 'src'}{os.pathsep}{ROOT / 'tests'}"})
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout.splitlines()[-1])
    if message is None:
        assert result == {"set": "ok", "step": "ok", "errors": ""}
        return
    assert result["set"] == 3 and result["step"] == 3, result
    assert message in result["errors"] and "Traceback" not in result["errors"], result["errors"]
