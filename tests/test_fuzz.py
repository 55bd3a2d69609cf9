"""Fuzz every FMU through the C host tests/c_host/fmi_script.c, one process per FMU: a fixed-seed
random sequence of FMI calls (bad values — NaN, inf, 1e300, extreme integers —, wrong types,
unknown value references, NULL arrays, calls out of order, FMU states and random bytes to
deserialize) mixed with sensible ones so that the instance also steps. Every violation is reported
with the calls that led to it (from the last fmi2Instantiate or fmi2Reset):

- crash: the process did not exit cleanly (a signal, an abort, a corrupted heap);
- hang: one call took more than 10 s (the host's alarm), or the run more than its time bound;
- fatal: a call returned fmi2Fatal (nothing a host sends may be fatal);
- silent error: fmi2Error without a logged message;
- non-finite: a Real read back as NaN or ±inf with status OK or Warning (after a step, all the
  outputs are read back).
"""
from __future__ import annotations

import math
import random

import pytest

from c_host.script_host import compile_script_host, Fmu, run

CALLS = 200
FMUS = ("OrbitPlant", "EmffController", "DipoleAllocator", "ConventionalController", "MomentumUnloader",
        "Maintenance", "MaintenanceConventional", "Reconfiguration", "Unloading", "UnloadingOff")
BAD_REALS = ("nan", "-nan", "inf", "-inf", "1e300", "-1e300", "1e-300", "5e-324", "0", "-1", "1e20")
BAD_INTEGERS = ("-2147483648", "2147483647", "-1", "0", "1", "2", "7", "99", "100000")
BAD_STEPS = ("nan", "inf", "-inf", "0", "-1", "1e300", "1e-300", "1e-9", "3.7", "1e6")


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    return compile_script_host(tmp_path_factory.mktemp("script_host"))


def script(fmu: Fmu, rng: random.Random, calls: int) -> list[str]:
    """A random call sequence for ``fmu`` in episodes: (re)start the instance, maybe set some
    parameters and inputs (often to bad values), initialise, take a few steps reading back every
    output, with random calls (mostly misuse) thrown in and a few after terminate."""
    names = list(fmu.variables)
    by_type = {kind: [v.vr for v in fmu.variables.values() if v.type == kind] for kind in ("Real", "Integer", "Boolean")}
    outputs = [v.vr for v in fmu.variables.values() if v.type == "Real" and v.causality == "output"]
    settable = [n for n in names if fmu.variables[n].causality in ("parameter", "input")]
    step = fmu.step or 1.0
    lines, time, states = ["instantiate"], 0.0, 0

    def vrs(kind: str) -> list[int]:
        chosen = []
        for _ in range(rng.randint(1, 4)):
            roll = rng.random()
            if roll < 0.75 and by_type.get(kind):
                chosen.append(rng.choice(by_type[kind]))
            elif roll < 0.9:
                chosen.append(fmu.vr(rng.choice(names)))             # any type
            else:
                chosen.append(rng.choice((len(names), len(names) + 17, 2 ** 31, 2 ** 32 - 1)))
        return chosen

    def value(kind: str) -> str:
        if kind == "Real":
            return rng.choice(BAD_REALS) if rng.random() < 0.6 else f"{rng.gauss(0.0, 10.0):.6g}"
        return rng.choice(BAD_INTEGERS)

    def set_settable() -> str:
        name = rng.choice(settable)
        kind = fmu.variables[name].type
        return f"set{kind[0].lower()} {fmu.vr(name)} {value(kind)}"

    def random_call() -> str:
        nonlocal states
        roll = rng.random()
        if roll < 0.2:
            return f"step {repr(time) if rng.random() < 0.5 else rng.choice(BAD_REALS)} {rng.choice(BAD_STEPS)}"
        if roll < 0.4:
            kind = rng.choice(("Real", "Integer", "Boolean", "String"))
            return f"get{kind[0].lower()} " + " ".join(map(str, vrs(kind)))
        if roll < 0.6:
            kind = rng.choice(("Real", "Real", "Integer", "Boolean"))
            return f"set{kind[0].lower()} " + " ".join(f"{vr} {value(kind)}" for vr in vrs(kind))
        if roll < 0.65:
            return f"{rng.choice(('getr_null', 'setr_null'))} {rng.randint(1, 3)}"
        if roll < 0.85:
            k = rng.randint(-1, states)
            line = rng.choice(["getstate", f"setstate {k}", f"freestate {k}", f"serialize {k}",
                               f"deserialize {rng.choice((0, 0, 1, 7))}",
                               "deserialize_hex " + rng.randbytes(rng.randint(1, 24)).hex()])
            states += line == "getstate" or line.startswith("deserialize")
            return line
        return rng.choice(["enter", "exit", "terminate", f"setup {rng.choice(BAD_REALS)}"])

    def take(line: str) -> None:
        lines.append(line)
        if len(lines) % 40 == 0:
            lines.append("getr " + " ".join(map(str, outputs)))

    while len(lines) < calls:
        if rng.random() < 0.15:
            lines += ["free", "instantiate"]
            states = 0
        elif len(lines) > 1:
            lines.append("reset")
        time = 0.0
        lines.append("setup 0")
        for _ in range(rng.choice((0, 0, 0, 1, 2))):
            take(set_settable() if settable else random_call())
        lines.append("enter")
        for _ in range(rng.choice((0, 0, 1, 2))):
            take(rng.choice((set_settable() if settable else random_call(), random_call())))
        lines.append("exit")
        for _ in range(rng.randint(1, 6)):
            if rng.random() < 0.3:
                take(rng.choice((random_call(), set_settable() if settable else random_call())))
            lines += [f"step {time!r} {step!r}", "getr " + " ".join(map(str, outputs))]
            time += step
        if rng.random() < 0.4:
            lines.append("terminate")
            take(random_call())
    return lines + ["free"]


def violations(fmu: Fmu, result) -> list[str]:
    """Every violation in ``result``, each with the calls that led to it."""
    found, since = [], []
    reals = {v.vr for v in fmu.variables.values() if v.type == "Real"}
    every_output = "getr " + " ".join(str(v.vr) for v in fmu.variables.values()
                                      if v.type == "Real" and v.causality == "output")
    for i, call in enumerate(result.calls):
        if call.line.split()[:1] in (["instantiate"], ["reset"]):
            since = []
        since.append("getr (all Real outputs)" if call.line == every_output else call.line[:120])
        problems = []
        if call.status is None:
            problems.append(f"crash or hang: the process ended in this call (exit status {result.returncode}; "
                            f"-14: the 10 s alarm, a hang) {result.stderr[-300:]!r}")
        elif call.status == "Fatal":
            problems.append(f"fatal: {call.errors()[:300]}")
        elif call.status == "Error" and not call.errors():
            problems.append("silent error: fmi2Error without a message")
        elif call.status in ("OK", "Warning") and call.line.startswith("getr"):
            bad = [(vr, v) for vr, v in call.values if vr in reals and not math.isfinite(float(v))]
            if bad:
                named = {f.vr: n for n, f in fmu.variables.items()}
                problems.append("non-finite with status OK: " + ", ".join(f"{named[vr]} = {v}" for vr, v in bad[:8])
                                + (f" and {len(bad) - 8} more" if len(bad) > 8 else ""))
        elif call.line == "instantiate" and call.status != "ok":
            problems.append("fmi2Instantiate failed: " + call.errors()[:300])
        found += [f"{fmu.name}: {p}\n    at call {i + 1}: {since[-1]}\n    calls since instantiate/reset: "
                  + " | ".join(since[-30:]) for p in problems]
    if result.returncode != 0 and all(c.status is not None for c in result.calls):
        found.append(f"{fmu.name}: the process exited with status {result.returncode}: {result.stderr[-300:]!r}")
    return found


@pytest.mark.parametrize("name", FMUS)
def test_fuzz(host, fmu_dir, tmp_path, name):
    fmu = Fmu(fmu_dir / f"{name}.fmu", tmp_path / name)
    lines = script(fmu, random.Random(f"fuzz-{name}"), CALLS)
    result = run(host, fmu, lines, timeout=300)
    found = violations(fmu, result)
    statuses = [c.status for c in result.calls]
    print(f"{name}: {len(result.calls)} calls, {statuses.count('OK')} OK, {statuses.count('Error')} fmi2Error, "
          f"{len(found)} violation(s)")
    assert not found, "\n".join(found)
