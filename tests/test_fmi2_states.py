"""The FMI 2.0 state machine has one home, src/modelbase/fmi2_states.py: the table compiled into the
shim is generated from it, and the shim (in a C host), fmi_adapter.lifecycle.Guard and the
in-process PythonSlave each refuse exactly the calls it forbids."""
from __future__ import annotations

import re
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException

from c_host.script_host import Fmu, compile_script_host, run
from cosim.fmi.python_slave import PythonSlave
from fmi_adapter import shim_table
from fmi_adapter.lifecycle import Guard
from modelbase.fmi2_states import (ALLOWED, DESCRIPTIONS, ERROR_STATE_ALLOWS, LEAVES_ERROR, SETTABLE, State,
                                   allowed_after_error)

START = ["instantiate", "setup 0", "enter", "exit"]
PREFIX = {State.INSTANTIATED: ["instantiate"], State.INITIALIZATION: START[:3], State.STEP: START,
          State.TERMINATED: START + ["terminate"], State.ERROR: START + ["getr 99999"]}


def test_the_shims_table_is_the_spec():
    header = shim_table.spec_header()
    masks = dict(re.findall(r'\{"(fmi2\w+)", (0x[0-9a-f]+)u\}', header))
    assert {name: int(mask, 16) for name, mask in masks.items()} == {
        name: sum(1 << state for state in states) for name, states in ALLOWED.items()}
    assert list(masks) == re.findall(r"^    F_(fmi2\w+),$", header, re.M)   # F_<name> indexes the table
    for kind, states in SETTABLE.items():
        assert f"#define SETTABLE_{kind.upper().replace(' ', '_')} 0x{sum(1 << s for s in states):02x}u" in header
    assert "enum { " + ", ".join(f"{s.name} = {s.value}" for s in State) + " };" in header
    assert re.findall(r'^    "([^"]+)", \\$', header, re.M) == [DESCRIPTIONS[s] for s in State]


def test_the_error_state_allows_what_its_message_says():
    assert ERROR_STATE_ALLOWS == "get calls, FMU states, fmi2Terminate, fmi2Reset and fmi2FreeInstance"
    forbidden = {name for name in ALLOWED if not allowed_after_error(name)}
    assert forbidden == {"fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode",
                         "fmi2DoStep", "fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean", "fmi2SetString"}
    assert all(allowed_after_error(name) for name in LEAVES_ERROR)
    assert ALLOWED["fmi2FreeInstance"] == frozenset(State)
    assert [name for name, states in ALLOWED.items() if State.FATAL in states] == ["fmi2FreeInstance"]


def test_guard_refuses_after_a_failure_what_the_spec_forbids():
    class Slave:
        def __init__(self):
            self.messages = []

        def log(self, message, status):
            self.messages.append(message)

    for name in ALLOWED:
        what = name[4].lower() + name[5:]   # pythonfmu's name: fmi2DoStep -> doStep
        slave = Slave()
        guard = Guard(slave)
        assert guard.run(what, lambda: None)
        guard.error = "an earlier failure"
        ran = []
        assert guard.run(what, lambda: ran.append(1)) is allowed_after_error(name), name
        assert bool(ran) is allowed_after_error(name)
        assert bool(slave.messages) is not allowed_after_error(name)


# -- the built FMUs ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def host(tmp_path_factory):
    return compile_script_host(tmp_path_factory.mktemp("script_host"))


@pytest.fixture(scope="module")
def plant(fmu_dir, tmp_path_factory):
    return Fmu(fmu_dir / "OrbitPlant.fmu", tmp_path_factory.mktemp("extracted") / "OrbitPlant")


def lines_of(plant: Fmu) -> list[tuple[str, list[str]]]:
    """A line of the C host's script for every FMI function of an instance (but fmi2FreeInstance)."""
    real, integer, boolean = (plant.vr(plant.first(type=kind, causality="parameter"))
                              for kind in ("Real", "Integer", "Boolean"))
    f = plant.vr(plant.first(causality="input"))
    lines = [("debug", ["fmi2SetDebugLogging"]), ("setup 0", ["fmi2SetupExperiment"]),
             ("enter", ["fmi2EnterInitializationMode"]), ("exit", ["fmi2ExitInitializationMode"]),
             ("terminate", ["fmi2Terminate"]), ("reset", ["fmi2Reset"]), (f"getr {real}", ["fmi2GetReal"]),
             (f"geti {integer}", ["fmi2GetInteger"]), (f"getb {boolean}", ["fmi2GetBoolean"]),
             ("gets", ["fmi2GetString"]), (f"setr {f} 0", ["fmi2SetReal"]), (f"seti {integer} 1", ["fmi2SetInteger"]),
             (f"setb {boolean} 0", ["fmi2SetBoolean"]), ("sets", ["fmi2SetString"]), ("getstate", ["fmi2GetFMUstate"]),
             ("setstate 0", ["fmi2SetFMUstate"]), ("freestate 99", ["fmi2FreeFMUstate"]),
             ("serialize 0", ["fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate"]),
             ("deserialize", ["fmi2DeSerializeFMUstate"]), ("dirder", ["fmi2GetDirectionalDerivative"]),
             ("setder", ["fmi2SetRealInputDerivatives"]), ("getder", ["fmi2GetRealOutputDerivatives"]),
             (f"step 0 {plant.step or 1}", ["fmi2DoStep"]), ("cancel", ["fmi2CancelStep"])]
    lines += [(f"status {kind}", [f"fmi2Get{name}Status"])
              for kind, name in (("s", ""), ("r", "Real"), ("i", "Integer"), ("b", "Boolean"), ("t", "String"))]
    assert {name for _, names in lines for name in names} == set(ALLOWED) - {"fmi2FreeInstance"}
    return lines


def refused_by_the_state_machine(call) -> set[str]:
    """The FMI functions the shim refused during ``call`` for the instance's state."""
    return {text.partition(":")[0] for status, text in call.messages if status == "Error"
            and re.match(r"fmi2\w+: (not allowed while the instance is|refused: the instance is in the error state)",
                         text)}


@pytest.mark.parametrize("state", list(PREFIX), ids=[state.name for state in PREFIX])
def test_the_shim_refuses_in_each_state_what_the_spec_forbids(host, plant, state):
    """Every FMI function called in ``state`` (the state restored after each call by setting an FMU
    state taken in it): refused as not allowed in that state exactly when the spec says so."""
    lines = lines_of(plant)
    prefix = PREFIX[state] + ["getstate"]
    r = run(host, plant, prefix + [line for line, _ in lines for line in (line, "setstate 0")] + ["free"])
    assert r.clean, r.stderr
    assert r.calls[0].status == "ok" and r.calls[len(prefix) - 1].status == "OK", r.calls[:len(prefix)]
    for k, (line, names) in enumerate(lines):
        call, restore = r.calls[len(prefix) + 2 * k], r.calls[len(prefix) + 2 * k + 1]
        assert call.line == line and restore.status == "OK", (line, call, restore)
        expected = {name for name in names if state not in ALLOWED[name]}
        assert refused_by_the_state_machine(call) == expected, (state, line, call.messages)


def test_the_shim_leaves_the_error_state_as_the_spec_says(host, plant):
    f = plant.vr(plant.first(causality="input"))
    h = plant.step or 1
    assert LEAVES_ERROR == {"fmi2SetFMUstate": None, "fmi2Reset": State.INSTANTIATED,
                            "fmi2Terminate": State.TERMINATED}
    script = START + ["getstate", "getr 99999", "setstate 0", f"step 0 {h}",   # back to Step Mode
                      "getr 99999", "reset", "setup 0",                          # instantiated
                      "enter", "exit", "getr 99999", "terminate", f"getr {f}", f"setr {f} 0", "free"]
    r = run(host, plant, script)
    assert r.clean, r.stderr
    statuses = [c.status for c in r.calls]
    assert statuses == ["ok", "OK", "OK", "OK", "OK", "Error", "OK", "OK", "Error", "OK", "OK", "OK", "OK", "Error",
                        "OK", "OK", "Error", "done"], [(c.line, c.status, c.errors()) for c in r.calls]
    assert "not allowed while the instance is terminated" in r.calls[-2].errors()


def test_the_in_process_slave_refuses_after_an_error_what_the_spec_forbids(fmu_dir, tmp_path):
    """PythonSlave (the scenario FMUs' components): after a failed call, each of its calls is
    refused exactly when the spec forbids it in the error state; fmi2Reset and fmi2SetFMUstate
    leave the error state."""
    fmu = fmu_dir / "OrbitPlant.fmu"
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(tmp_path)
    md = read_model_description(str(fmu))
    vrs = {kind: next(v.valueReference for v in md.modelVariables if v.type == kind) for kind in
           ("Real", "Integer", "Boolean")}
    messages = []
    slave = PythonSlave(tmp_path, md, "plant", lambda status, text: messages.append(text.decode()))
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    state = slave.getFMUstate()
    blob = slave.serializeFMUstate(state)
    out = np.zeros(1)
    calls = {"fmi2SetupExperiment": lambda: slave.setupExperiment(startTime=0.0),
             "fmi2EnterInitializationMode": slave.enterInitializationMode,
             "fmi2ExitInitializationMode": slave.exitInitializationMode, "fmi2Terminate": slave.terminate,
             "fmi2Reset": slave.reset, "fmi2GetReal": lambda: slave.getReal([vrs["Real"]]),
             "fmi2GetInteger": lambda: slave.getInteger([vrs["Integer"]]),
             "fmi2GetBoolean": lambda: slave.getBoolean([vrs["Boolean"]]),
             "fmi2SetReal": lambda: slave.setReal([vrs["Real"]], [1.0]),
             "fmi2SetInteger": lambda: slave.setInteger([vrs["Integer"]], [1]),
             "fmi2SetBoolean": lambda: slave.setBoolean([vrs["Boolean"]], [False]),
             "fmi2GetFMUstate": slave.getFMUstate, "fmi2SerializeFMUstate": lambda: slave.serializeFMUstate(state),
             "fmi2DeSerializeFMUstate": lambda: slave.deSerializeFMUstate(blob),
             "fmi2SetFMUstate": lambda: slave.setFMUstate(state),
             "fmi2DoStep": lambda: slave.do_step(None, 0.0, 0.1)}
    fast = {"fmi2GetReal": lambda: slave.get_into([vrs["Real"]], out),
            "fmi2SetReal": lambda: slave.set_from([vrs["Real"]], out)}
    for name, call in [*calls.items(), *fast.items()]:
        slave.do_step(None, 0.0, 0.0)   # refused: the error state
        assert slave.failed is not None
        messages.clear()
        try:
            call()
        except FMICallException:
            pass
        refused = any(m.startswith(f"{name}: refused: the instance is in the error state") for m in messages)
        assert refused is not allowed_after_error(name), (name, messages)
        if name in LEAVES_ERROR and name != "fmi2Terminate":   # PythonSlave keeps no Terminated state
            assert slave.failed is None, name
