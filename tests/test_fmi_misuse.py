"""FMI misuse refused by the shim (src/fmi_adapter/shim_*.c; docs/runtime.md, "What the shim
refuses"): each crash-prone misuse case runs in a C host process of its own and must give
fmi2Error with one message naming the call and the variable, and a clean exit. Also: a host that
exits without fmi2FreeInstance exits cleanly, and instantiate/free cycles keep memory flat."""
from __future__ import annotations

import re

import pytest

from c_host.script_host import Fmu, compile_failing_allocator, compile_script_host, run
from fmi_adapter.fmu_state import with_header

START = ["instantiate", "setup 0", "enter", "exit"]


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    return compile_script_host(tmp_path_factory.mktemp("script_host"))


@pytest.fixture(scope="module")
def fmus(fmu_dir, tmp_path_factory):
    folder = tmp_path_factory.mktemp("extracted")
    return {name: Fmu(fmu_dir / f"{name}.fmu", folder / name) for name in ("OrbitPlant", "EmffController")}


@pytest.fixture(scope="module")
def plant(fmus):
    return fmus["OrbitPlant"]


def refused(result, line, *words):
    """The (last) call ``line`` of the run returned fmi2Error with one message holding ``words``."""
    call = [c for c in result.calls if c.line == line][-1]
    assert call.status == "Error", (line, call)
    errors = [text for status, text in call.messages if status == "Error"]
    assert len(errors) == 1, (line, call.messages)
    for word in words:
        assert word in errors[0], (word, errors[0])
    return errors[0]


def test_get_of_an_unknown_value_reference_then_another_call(host, plant):
    r = run(host, plant, START + ["getr 99999", f"getr {plant.vr('r[1,1]')}", "step 0 1", "free"])
    assert r.clean, r.stderr
    refused(r, "getr 99999", "fmi2GetReal", "value reference 99999", "not a variable")
    assert r.calls[5].status == "OK"        # getters stay allowed in the error state
    refused(r, "step 0 1", "fmi2DoStep", "error state", "value reference 99999")


@pytest.mark.parametrize("call, kind", [("seti", "Real"), ("setb", "Real"), ("setb", "Integer"), ("setr", "Integer")])
def test_set_of_the_wrong_type_then_exit_initialization_mode(host, plant, call, kind):
    name = plant.first(type=kind, causality="parameter")
    line = f"{call} {plant.vr(name)} 1"
    r = run(host, plant, ["instantiate", "setup 0", "enter", line, "exit", "free"])
    assert r.clean, r.stderr
    refused(r, line, name, f"is a{'n' if kind == 'Integer' else ''} {kind} variable")
    refused(r, "exit", "fmi2ExitInitializationMode", "error state")


@pytest.mark.parametrize("mode", [START[:1], START[:3], START])
def test_set_of_an_output(host, plant, mode):
    line = f"setr {plant.vr('r[2,3]')} 1.0"
    r = run(host, plant, mode + [line, "free"])
    assert r.clean, r.stderr
    refused(r, line, "fmi2SetReal", "r[2,3]", "is an output")


def test_fixed_parameter_set_after_initialization(host, plant):
    mass, em_model = plant.vr("mass[2]"), plant.vr("em_model")
    r = run(host, plant, START + [f"setr {mass} 7", "reset", "setup 0", "enter", f"seti {em_model} 1", "exit",
                                  f"seti {em_model} 7", f"getr {mass}", "free"])
    assert r.clean, r.stderr
    refused(r, f"setr {mass} 7", "fmi2SetReal", "mass[2]", "fixed parameter", "fmi2ExitInitializationMode")
    assert [c.status for c in r.calls[6:9]] == ["OK", "OK", "OK"]     # reset, then allowed in Initialization Mode
    refused(r, f"seti {em_model} 7", "fmi2SetInteger", "em_model", "fixed parameter")
    assert r.calls[-2].status == "OK" and r.calls[-2].values[0][1] != "7"


def test_input_set_in_every_mode_until_terminate(host, plant):
    f = plant.vr(plant.first(causality="input"))
    r = run(host, plant, ["instantiate", f"setr {f} 0", "setup 0", "enter", f"setr {f} 0", "exit", f"setr {f} 0",
                          "step 0 1", "terminate", f"setr {f} 0", "free"])
    assert r.clean, r.stderr
    assert [c.status for c in r.calls[:8]] == ["ok", "OK", "OK", "OK", "OK", "OK", "OK", "OK"], r.calls
    refused(r, f"setr {f} 0", "fmi2SetReal", "not allowed while the instance is terminated")


@pytest.mark.parametrize("line, words", [
    ("step nan 1", ["fmi2DoStep", "currentCommunicationPoint = nan"]),
    ("step 0 nan", ["communicationStepSize = nan"]),
    ("step 0 inf", ["communicationStepSize = inf"]),
    ("step 0 0", ["communicationStepSize = 0"]),
    ("step 0 -1", ["communicationStepSize = -1"]),
    ("step 1e300 1", ["after currentCommunicationPoint"]),
])
def test_do_step_at_a_bad_time_or_step(host, plant, line, words):
    r = run(host, plant, START + [line, "free"])
    assert r.clean, r.stderr
    refused(r, line, *words)


@pytest.mark.parametrize("script, line, words", [
    (["instantiate", "setup 0", "step 0 1"], "step 0 1", ["fmi2DoStep", "not allowed", "instantiated"]),
    (["instantiate", "setup 0", "enter", "step 0 1"], "step 0 1", ["fmi2DoStep", "Initialization Mode"]),
    (START + ["step 0 1", "terminate", "step 1 1"], "step 1 1", ["fmi2DoStep", "terminated"]),
    (START + ["enter"], "enter", ["fmi2EnterInitializationMode", "Step Mode"]),
    (["instantiate", "exit"], "exit", ["fmi2ExitInitializationMode", "instantiated"]),
    (["instantiate", "terminate"], "terminate", ["fmi2Terminate", "instantiated"]),
    (START + ["setup nan"], "setup nan", ["fmi2SetupExperiment", "Step Mode"]),
    (["instantiate", "setup nan"], "setup nan", ["startTime = nan"]),
    (START + ["getr_null 3"], "getr_null 3", ["fmi2GetReal", "nvr = 3", "NULL"]),
    (START + ["setr_null 2"], "setr_null 2", ["fmi2SetReal", "NULL"]),
    (START + ["setstate 7"], "setstate 7", ["fmi2SetFMUstate", "not a state of this instance"]),
    (START + ["getstate", "serialize 1"], "serialize 1", ["fmi2SerializedFMUstateSize", "not a state of this instance"]),
    (START + ["getstate", "freestate 0", "setstate 0"], "setstate 0", ["not a state of this instance"]),
    (START + ["gets 0"], "gets 0", ["fmi2GetString", "mass[1]", "not String"]),
])
def test_call_in_the_wrong_state_or_with_bad_arguments(host, plant, script, line, words):
    r = run(host, plant, script + ["free"])
    assert r.clean, r.stderr
    refused(r, line, *words)


@pytest.mark.parametrize("line, words", [
    ("deserialize_hex 7b2261223a", ["these 5 bytes", "(no EMFF-FMU-STATE header)"]),
    ("deserialize_hex ff7b7d", ["(no EMFF-FMU-STATE header)"]),
    ("deserialize 1", ["(truncated: its header announces", "bytes after it,"]),
    ("deserialize_hex " + with_header(b"{}", True).hex() + "00", ["(too long: its header announces 2 bytes"]),
    ("deserialize_hex " + b"EMFF-FMU-STATE 99 S 0000000000000002\n{}".hex(), ["header version 99"]),
])
def test_bytes_that_are_no_serialized_state(host, plant, line, words):
    """Bytes without a valid state header (fmi_adapter/fmu_state.py) are refused by the shim's
    fmi2DeSerializeFMUstate with fmi2Error, never fatal; the instance then refuses to step."""
    r = run(host, plant, START + ["getstate", "serialize 0", line, "step 0 1", "free"])
    assert r.clean, r.stderr
    assert "Fatal" not in [c.status for c in r.calls], [(c.line, c.status, c.errors()) for c in r.calls]
    refused(r, line, "fmi2DeSerializeFMUstate: these", "bytes are not an FMU state serialized by this FMU", *words)
    refused(r, "step 0 1", "fmi2DoStep", "error state")


@pytest.mark.parametrize("payload, words", [(b"\xff{}", "UnicodeDecodeError"), (b'{"a":', "JSONDecodeError"),
                                            (b"[1, 2]", "list")])
def test_a_valid_header_before_bytes_that_are_no_state(host, plant, payload, words):
    """Refused by the model when set (fmi_adapter/slave.py reads the bytes without raising) with
    fmi2Error, never fatal; the instance then refuses to step."""
    line = "deserialize_hex " + with_header(payload, True).hex()
    r = run(host, plant, START + [line, "setstate 0", "step 0 1", "free"])
    assert r.clean, r.stderr
    assert [c.status for c in r.calls if c.line == line] == ["OK"]
    refused(r, "setstate 0", "setFMUstate: these bytes are not an FMU state serialized by this FMU", words)
    refused(r, "step 0 1", "fmi2DoStep")


def test_out_of_memory_in_the_shim_is_an_error_never_a_crash(host, plant, tmp_path):
    """Each allocation of the shim failing in turn (tests/c_host/failing_alloc.c): the call that
    needed it returns fmi2Error (fmi2Instantiate NULL) after one "out of memory" message naming it,
    and the host exits cleanly."""
    preload = compile_failing_allocator(tmp_path)
    script = START + ["getstate", "serialize 0", "deserialize", "setstate 1", "step 0 1", "free"]
    failed = []
    for nth in range(1, 20):
        r = run(host, plant, script, env={"LD_PRELOAD": str(preload), "FAIL_IN": "/binaries/linux64/OrbitPlant.so",
                                          "FAIL_ALLOCATION": str(nth)})
        assert r.clean, (nth, r.returncode, r.stderr[-2000:])
        calls = [c for c in r.calls if re.match(r"fmi2\w+: out of memory", c.errors())]
        if not calls:
            break
        assert len(calls) == 1 and calls[0].status in ("Error", "NULL"), (nth, calls)
        failed.append(calls[0].errors().partition(":")[0])
    else:
        raise AssertionError("more allocations than expected")
    assert all(c.status in ("OK", "ok", "done") for c in r.calls), [(c.line, c.status, c.errors()) for c in r.calls]
    assert failed == ["fmi2Instantiate"] * 6 + ["fmi2GetFMUstate", "fmi2DeSerializeFMUstate"], failed


def test_state_round_trip_through_a_fresh_instance(host, plant):
    """What the checks must allow: a state serialized after a step, deserialized into a fresh
    instance (which is then stepping) and reset back to the start."""
    r = run(host, plant, START + ["step 0 1", "getstate", "serialize 0", "free", "instantiate", "deserialize",
                                  "setstate 1", "step 1 1", "reset", "setup 0", "enter", "exit", "step 0 1", "free"])
    assert r.clean, r.stderr
    assert all(c.status in ("OK", "ok", "done") for c in r.calls), [(c.line, c.status, c.errors()) for c in r.calls]


@pytest.mark.parametrize("name", ["OrbitPlant", "EmffController"])
def test_exit_without_free_instance_is_clean(host, fmus, name):
    """Before the fix about half of these runs aborted with "corrupted double-linked list"."""
    fmu = fmus[name]
    for k in range(20):
        r = run(host, fmu, START + [f"step 0 {fmu.step or 1}", "quit"] if k % 2 else START + ["instantiate"])
        assert r.clean, (k, r.returncode, r.stderr[-2000:])


def test_instantiate_free_cycles_keep_memory_flat(host, plant):
    """300 instantiate/free cycles after 400 of warm-up keep less than 1 kB each (pythonfmu alone
    kept about 30 kB; the shim reuses its instances). The warm-up takes a one-off step (measured
    with PyYAML installed, which numba then imports: +784 kB between cycles 100 and 400, then 0.0 kB
    per cycle over 1200 more). benchmarks/instantiate_cycles.py: 10 000."""
    r = run(host, plant, ["rss", "cycles 400", "rss", "cycles 300", "rss", "instantiate", "setup 0", "enter", "exit",
                          "step 0 1", "free"], timeout=300)
    assert r.clean, r.stderr
    rss = [int(line.split()[1]) for line in r.output if line.startswith("rss")]
    assert (rss[2] - rss[1]) / 300 < 1.0, rss
    assert r.calls[-2].status == "OK"         # a reused instance works
