#!/usr/bin/env python3
"""Cost of one FMI call into the project's FMUs, and where the master's time per step goes.

1. Per call (µs, median of ``--repeats`` rounds of ``--calls`` calls), on OrbitPlant.fmu: the raw
   FMI functions through ctypes as the master calls them (``fmi2GetReal`` of 1 and of k value
   references, ``fmi2SetReal``, ``fmi2DoStep``), then the same work on the adapter object
   in-process (``get_real``/``set_real``/``do_step`` of the Python slave, no FMI), and the core
   step alone (``_step``). The differences split a call into pythonfmu's C++/Python bridge with
   the shim and ctypes (FMI − adapter), and the adapter's own work (adapter − core);
   ``fmi2SetDebugLogging`` (answered by the shim alone) is the floor of a ctypes call through the shim.
2. The closed loop over the same steps from a fresh start, in turn: the in-process reference loop
   and the Gauss-Seidel master on the SSP (and, with ``--scenario-fmu``, the scenario FMU through
   FMPy, host steps of 1 s): µs per 0.1 s step and the overhead over in-process; the master's
   time inside and outside the components' ``_step`` (the core's work and publishing); and the
   FMI machinery alone, the same legs with every component's ``_step`` emptied (a lower bound:
   with the core's work between its calls it runs on colder caches).

Every part runs in a process of its own, so that no leg runs on another's caches or compiled code.
(Numba fingerprints a namedtuple argument by its class's name; before the records were named per
copy of the sources, :func:`modelbase.compiled.record`, the kernels of a second copy in one
process took numba's Python dispatch path at every call, ~0.3 ms per plant step.)

    python benchmarks/fmi_calls.py [--fmus fmus] [--ssp ssp/EmffProposed.ssp] [--steps 600] [--scenario-fmu]
                                   [--src other/checkout/src]   # that checkout's sources (before/after)
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2Real, fmi2True, fmi2ValueReference

from modelbase.names import base_name

ROOT = Path(__file__).resolve().parents[1]


def per_call(work, calls: int, repeats: int) -> float:
    """Median over ``repeats`` rounds of the mean time of one ``work()`` in µs."""
    rounds = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            work()
        rounds.append((time.perf_counter() - start) / calls * 1e6)
    return statistics.median(rounds)


def fmu_calls(fmu: Path, calls: int, repeats: int) -> dict[str, float]:
    """Per-call costs of the raw FMI functions of an OrbitPlant FMU (µs)."""
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzip = extract(str(fmu), tempfile.mkdtemp(prefix="fmi_calls_"))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="plant")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    c, dll = slave.component, slave.dll   # the C functions, argument types set by FMPy

    def refs(names):
        return (fmi2ValueReference * len(names))(*[vr[n] for n in names])

    state = [n for n in vr if base_name(n) in ("r", "v", "sigma", "omega", "h")]   # 75
    inputs = [n for n in vr if base_name(n) in ("mu_sin", "mu_cos", "hdot_cmd")]    # 45
    one_out, one_in = refs(["r[1,1]"]), refs(["mu_sin[1,1]"])
    many_out, many_in = refs(state), refs(inputs)
    out1, out_k = (fmi2Real * 1)(), (fmi2Real * len(state))()
    in1, in_k = (fmi2Real * 1)(0.0), (fmi2Real * len(inputs))(*([0.0] * len(inputs)))
    get, set_, step, debug = dll.fmi2GetReal, dll.fmi2SetReal, dll.fmi2DoStep, dll.fmi2SetDebugLogging
    empty = (fmi2ValueReference * 0)()
    clock = {"t": 0.0}

    def do_step():
        assert step(c, clock["t"], 0.1, fmi2True) == 0
        clock["t"] += 0.1

    result = {
        "ctypes + shim only (fmi2SetDebugLogging)": per_call(lambda: debug(c, 0, 0, None), calls, repeats),
        "fmi2GetReal, 0 values": per_call(lambda: get(c, empty, 0, out1), calls, repeats),
        "fmi2GetReal, 1 value": per_call(lambda: get(c, one_out, 1, out1), calls, repeats),
        f"fmi2GetReal, {len(state)} values": per_call(lambda: get(c, many_out, len(state), out_k), calls, repeats),
        "fmi2SetReal, 1 value": per_call(lambda: set_(c, one_in, 1, in1), calls, repeats),
        f"fmi2SetReal, {len(inputs)} values": per_call(lambda: set_(c, many_in, len(inputs), in_k), calls, repeats),
        "fmi2DoStep (0.1 s, zero dipoles)": per_call(do_step, calls, repeats),
    }
    slave.terminate()
    slave.freeInstance()
    return result


def adapter_calls(calls: int, repeats: int) -> dict[str, float]:
    """The same work on the OrbitPlant adapter object in-process (µs)."""
    from emff_fmus.orbit_plant_fmu import OrbitPlant

    plant = OrbitPlant(instance_name="plant", resources=None)
    plant.setup_experiment(0.0)
    plant.enter_initialization_mode()
    plant.exit_initialization_mode()
    by_name = {var.name: vr for vr, var in plant.vars.items()}
    state = [by_name[n] for n in by_name if base_name(n) in ("r", "v", "sigma", "omega", "h")]
    inputs = [by_name[n] for n in by_name if base_name(n) in ("mu_sin", "mu_cos", "hdot_cmd")]
    zeros = [0.0] * len(inputs)
    clock = {"t": 0.0}

    def do_step():
        assert plant.do_step(clock["t"], 0.1)
        clock["t"] += 0.1

    def core_step():
        plant._step(clock["t"], 0.1)
        plant.clock.end()
        clock["t"] += 0.1

    result = {
        "get_real, 1 value": per_call(lambda: plant.get_real([state[0]]), calls, repeats),
        f"get_real, {len(state)} values": per_call(lambda: plant.get_real(state), calls, repeats),
        "set_real, 1 value": per_call(lambda: plant.set_real([inputs[0]], [0.0]), calls, repeats),
        f"set_real, {len(inputs)} values": per_call(lambda: plant.set_real(inputs, zeros), calls, repeats),
        "do_step (0.1 s)": per_call(do_step, calls, repeats),
    }
    result["_step alone (core + publishing)"] = per_call(core_step, calls, repeats)
    return result


LOOP_LEGS = ("in-process (reference loop)", "master", "scenario FMU (1 s host steps)")
EMPTY = " with the components' _step emptied"   # a leg's variant: only the FMI machinery's cost

core = [0.0]   # seconds inside the components' _step (the core's work) in the master leg


def patch_component_steps(empty: bool) -> None:
    """Every loaded component adapter's ``_step`` (not the scenario FMU's) timed into :data:`core`,
    or, with ``empty``, doing nothing."""
    for module in [m for name, m in sys.modules.items() if name.endswith("_fmu") and "system_fmu" not in name]:
        for cls in [c for c in vars(module).values() if isinstance(c, type) and "_step" in vars(c)]:
            def timed(self, t, h, step=cls._step):
                start = time.perf_counter()
                try:
                    step(self, t, h)
                finally:
                    core[0] += time.perf_counter() - start
            cls._step = (lambda self, t, h: None) if empty else timed


def closed_loop_leg(leg: str, ssp: Path, scenario_fmu: Path, steps: int, warm_up: int = 20) -> float | dict:
    """µs per 0.1 s step of one leg over the first ``steps`` steps of maintenance, from a fresh start
    after a run of ``warm_up`` steps (imports, numba's cache, extraction, instantiation untimed)."""
    empty = leg.endswith(EMPTY)
    if leg == LOOP_LEGS[0]:
        from emff_system.reference_loop import run

        def run_steps(count):   # run() rounds the orbits to whole steps
            start = time.perf_counter()
            run("maintenance", orbits=count * 0.1 / 5926.0, record_every=10 ** 9)
            return time.perf_counter() - start
        run_steps(warm_up)
        return run_steps(steps) / steps * 1e6
    if leg.startswith(LOOP_LEGS[1]):
        from cosim.algorithm.master import Master
        with Master(ssp, log_level=3) as m:
            walls = []
            for count in (warm_up, steps):
                m.initialise(0.0)   # the second time a reset: the same steps from the start again
                core[0] = 0.0
                start = time.perf_counter()
                for _ in range(count):
                    m.step(0.1)
                walls.append(time.perf_counter() - start)
                if not walls[1:]:
                    patch_component_steps(empty)
        return walls[-1] / steps * 1e6 if empty else {"total": walls[-1] / steps * 1e6, "in _step": core[0] / steps * 1e6}
    md = read_model_description(str(scenario_fmu))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(scenario_fmu), tempfile.mkdtemp(prefix="fmi_calls_")),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="system")
    slave.instantiate()
    walls = []
    for count in (warm_up, steps):   # host steps of 1 s
        if walls:
            slave.reset()
            patch_component_steps(empty)
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        start = time.perf_counter()
        for k in range(count // 10):
            slave.doStep(currentCommunicationPoint=k * 1.0, communicationStepSize=1.0)
        walls.append(time.perf_counter() - start)
    slave.terminate()
    slave.freeInstance()
    return walls[-1] / (steps // 10 * 10) * 1e6


def in_subprocess(*args: str) -> dict:
    """This script's ``--part`` in a process of its own (see the module docstring: why)."""
    done = subprocess.run([sys.executable, __file__, *args], check=True, capture_output=True, text=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fmus", type=Path, default=ROOT / "fmus")
    parser.add_argument("--ssp", type=Path, default=ROOT / "ssp" / "EmffProposed.ssp")
    parser.add_argument("--calls", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--steps", type=int, default=600, help="closed-loop steps of 0.1 s (0: skip)")
    parser.add_argument("--loop-repeats", type=int, default=2)
    parser.add_argument("--scenario-fmu", action="store_true", help="also time fmus/Maintenance.fmu")
    parser.add_argument("--src", type=Path, default=ROOT / "src",
                        help="the sources to import (another checkout's src/, to compare)")
    parser.add_argument("--part", help=argparse.SUPPRESS)
    args = parser.parse_args()
    sys.path.insert(0, str(args.src))
    common = ["--src", str(args.src), "--fmus", str(args.fmus), "--ssp", str(args.ssp), "--calls", str(args.calls),
              "--repeats", str(args.repeats), "--steps", str(args.steps)]
    if args.part == "fmi":
        print(json.dumps(fmu_calls(args.fmus / "OrbitPlant.fmu", args.calls, args.repeats)))
        return
    if args.part == "adapter":
        print(json.dumps(adapter_calls(args.calls, args.repeats)))
        return
    if args.part is not None:
        print(json.dumps(closed_loop_leg(args.part, args.ssp, args.fmus / "Maintenance.fmu", args.steps)))
        return
    print(f"per call, µs (median of {args.repeats} rounds of {args.calls} calls)")
    fmi, adapter = in_subprocess("--part", "fmi", *common), in_subprocess("--part", "adapter", *common)
    for label, value in {**{f"FMI {k}": v for k, v in fmi.items()},
                         **{f"adapter {k}": v for k, v in adapter.items()}}.items():
        print(f"  {label:<58}{value:>9.1f}")
    if not args.steps:
        return
    legs = LOOP_LEGS if args.scenario_fmu else LOOP_LEGS[:2]
    print(f"closed loop, maintenance, first {args.steps} steps of 0.1 s, µs per step (fastest of "
          f"{args.loop_repeats}, each run in a fresh process)")
    runs = {leg: [in_subprocess("--part", leg, *common) for _ in range(args.loop_repeats)] for leg in legs}
    inside = min(runs[LOOP_LEGS[1]], key=lambda run: run["total"])
    runs[LOOP_LEGS[1]] = [run["total"] for run in runs[LOOP_LEGS[1]]]
    best = {leg: min(values) for leg, values in runs.items()}
    for leg, value in best.items():
        extra = f"   overhead {value - best[LOOP_LEGS[0]]:>6.0f}" if leg != LOOP_LEGS[0] else ""
        print(f"  {leg:<58}{value:>9.0f}{extra}", flush=True)
    print(f"  master, inside the components' _step (core and publishing) {inside['in _step']:>6.0f}   "
          f"outside {inside['total'] - inside['in _step']:>6.0f}")
    print("FMI overhead alone, µs per step (the components' _step emptied; fastest of "
          f"{args.loop_repeats})")
    for leg in legs[1:]:
        value = min(in_subprocess("--part", leg + EMPTY, *common) for _ in range(args.loop_repeats))
        print(f"  {leg:<58}{value:>9.1f}", flush=True)

if __name__ == "__main__":
    main()
