"""System tier: the SSP archives, the Gauss-Seidel master and the whole-system scenario FMUs."""
import re
import subprocess
import sys
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.ssp.ssd import read_ssd
from fmpy.validation import validate_fmu

from cosim.algorithm.master import Master
from cosim.errors import MasterError
from cosim.observer.recording import Recording
from cosim.ssp.write import validate_ssp
from emff_controller.kinematics import ControllerParams, control
from emff_system import reference_loop
from emff_system.cli import main as cli_main
from emff_system.runs import RunOptions, run_case
from emff_system.scenarios import reconfiguration_start, scenarios
from emff_system.systems import SYSTEMS
from fmu_driver import Driver
from modelbase.names import base_name
from orbit_plant.environment import Orbit
from orbit_plant.formation import PAPER_INERTIA, paper_targets


@pytest.mark.parametrize("system", list(SYSTEMS))
def test_ssp_validates_and_has_every_scenario(ssp_dir, system):
    path = ssp_dir / f"{system}.ssp"
    assert validate_ssp(path) == []
    ssd = read_ssd(str(path))  # FMPy's reader, schema-validated
    names = [e.name for e in ssd.system.elements]
    assert names == list(SYSTEMS[system].instances)
    with zipfile.ZipFile(path) as archive:
        files = set(archive.namelist())
    for scenario in scenarios():
        for element in names:
            assert f"resources/{scenario}/{element}.ssv" in files


@pytest.mark.parametrize("system", ["EmffProposed", "EmffConventional", "EmffUnloading"])
def test_ssp_wires_every_input_of_the_paper_systems(ssp_dir, system):
    ssd = read_ssd(str(ssp_dir / f"{system}.ssp"))
    unloading = system == "EmffUnloading"
    assert [e.name for e in ssd.system.elements] == (["unloader"] if unloading else []) + ["controller", "allocator",
                                                                                          "plant"]
    ends = {(c.endElement, c.endConnector) for c in ssd.system.connections}
    for base in ("r", "v", "sigma", "omega", "h"):
        assert ("controller", f"{base}[5,3]") in ends
    for base in ("mu_sin", "mu_cos", "hdot_cmd"):
        assert ("plant", f"{base}[4,2]") in ends
    assert ("allocator", "f_cmd[1,1]") in ends and ("allocator", "tau_cmd[5,3]") in ends
    assert ("allocator", "B_earth[3]") in ends   # for its ac_phase option
    assert (("plant", "mu_dc[5,1]") in ends) == unloading
    assert (("controller", "mu_dc[5,1]") in ends) == unloading     # fed forward (μdc × B_e in L̇)
    assert (("controller", "B_earth[3]") in ends) == (system != "EmffConventional")
    assert (("controller", "tau_em[2,2]") in ends) == (system == "EmffConventional")


def test_master_initialises_consistently(ssp_dir):
    """The controller's first step sees the real initial state (reconfiguration's random start)."""
    with Master(ssp_dir / "EmffProposed.ssp", scenario="reconfiguration") as master:
        master.initialise()
        r0, sigma0 = reconfiguration_start(paper_targets())
        np.testing.assert_allclose(master.probe(["plant.r"]).read().reshape(5, 3), r0, rtol=0, atol=1e-15)
        master.step(0.1)
        f = master.probe(["controller.f_cmd"]).read().reshape(5, 3)
    p = ControllerParams(mass=np.full(5, 200.0), inertia=np.tile(PAPER_INERTIA, (5, 1, 1)), rw_count=3,
                         r_d=paper_targets(), sigma_d=np.zeros((5, 3)))
    z = np.zeros((5, 3))
    np.testing.assert_allclose(f, control(0.0, r0, z, sigma0, z, z, p).f_cmd, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("system, scenario", [
    (system.name, scenario) for system in SYSTEMS.values() for scenario in dict.fromkeys(system.scenario_fmus.values())
    if system.instances["controller"] in reference_loop.CONTROLLERS])
def test_master_equals_the_reference_loop(ssp_dir, system, scenario):
    """Gauss-Seidel through the FMUs computes the same closed loop as the core functions in-process,
    bitwise."""
    with Master(ssp_dir / f"{system}.ssp", scenario=scenario) as master:
        rec = master.run(stop_time=10.0, record=["plant.r", "plant.h"], output_interval=10.0)
    reference = reference_loop.run(scenario, system, orbits=10.0 / Orbit().period, record_every=10 ** 9)
    assert abs(reference["t"][-1] - 10.0) < 1e-9
    np.testing.assert_array_equal(rec.array()[-1, 1:16].reshape(5, 3), reference["r"][-1])
    np.testing.assert_array_equal(rec.array()[-1, 16:31].reshape(5, 3), reference["h"][-1])


@pytest.mark.parametrize("system", list(SYSTEMS))
def test_every_system_runs_its_default_scenario_through_the_master(ssp_dir, system):
    with Master(ssp_dir / f"{system}.ssp") as master:
        rec = master.run(stop_time=1.0, record=["plant.r", "plant.sigma"], output_interval=1.0)
    assert rec.array().shape == (2, 31) and np.isfinite(rec.array()).all()


@pytest.mark.parametrize("jacobi", [False, True])
def test_master_transfers_once_per_component_and_step(ssp_dir, jacobi):
    """Per step one fmi2GetReal per source (all its connected outputs, each once) and one
    fmi2SetReal per target (all its connected inputs); the plant's unconnected mu_dc is never set."""
    with Master(ssp_dir / "EmffProposed.ssp", jacobi=jacobi) as master:
        plan = [(inst.name, [outputs.source.name for outputs in pulls], inputs) for inst, pulls, inputs in master.plan]
        assert [name for name, _, _ in plan] == ["controller", "allocator", "plant"]
        pulls = {name: sources for name, sources, _ in plan}
        assert pulls == ({"controller": [], "allocator": [], "plant": []} if jacobi else
                         {"controller": ["plant"], "allocator": ["controller"], "plant": ["allocator"]})
        plant = master.components["plant"]
        names = {v.valueReference: v.name for v in plant.md.modelVariables}
        assert sorted({base_name(names[vr]) for vr in master.inputs["plant"].vrs}) == ["hdot_cmd", "mu_cos",
                                                                                             "mu_sin"]
        for outputs in master.outputs.values():
            assert len(set(outputs.vrs)) == len(outputs.vrs)


def test_runs_of_copies_consecutive_positions_at_once():
    from cosim.algorithm.links import _runs_of

    assert _runs_of([4, 5, 6, 0, 1, 9], to=1000, from_=2000, size=8) == [
        (1000, 2032, 24), (1024, 2000, 16), (1040, 2072, 8)]


def test_gauss_seidel_and_jacobi_agree_closely(ssp_dir):
    """Over 30 s the one-step delay per link of Jacobi stepping moves the formation by < 0.1 mm; over
    300 s it destabilises the paper's attitude loop at 0.1 s (docs/validation.md, "Gauss-Seidel
    versus Jacobi")."""
    out = {}
    for jacobi in (False, True):
        with Master(ssp_dir / "EmffProposed.ssp", jacobi=jacobi) as master:
            rec = master.run(stop_time=30.0, record=["plant.r", "plant.L"], output_interval=30.0)
        out[jacobi] = rec.array()[-1]
    np.testing.assert_allclose(out[True][1:16], out[False][1:16], rtol=0, atol=1e-4)


@pytest.mark.parametrize("system, scenario, jacobi", [("EmffProposed", "maintenance", False),
                                                     ("EmffProposed", "maintenance", True),
                                                     ("EmffUnloading", "unloading", False),
                                                     ("EmffConventional", "maintenance", False)])
def test_in_process_components_equal_the_fmus(ssp_dir, system, scenario, jacobi):
    """The components' Python slaves run in-process (as the scenario FMUs run them) compute the
    same loop as their FMUs, bitwise, with the same serialised FMU states, each restorable into the other."""
    runs = {}
    for in_process in (False, True):
        with Master(ssp_dir / f"{system}.ssp", scenario=scenario, jacobi=jacobi, in_process=in_process) as master:
            rec = master.run(stop_time=3.0, record=["plant.r", "plant.h", "allocator.mu_sin", "allocator.status"],
                             output_interval=1.0)
            runs[in_process] = rec.array(), master.get_state()
    np.testing.assert_array_equal(runs[True][0], runs[False][0])
    assert runs[True][1] == runs[False][1]
    with Master(ssp_dir / f"{system}.ssp", scenario=scenario, jacobi=jacobi, in_process=True) as master:
        master.initialise()
        master.set_state(runs[False][1])   # an FMU's state into the in-process slaves
        master.step(0.1)
        after = master.probe(["plant.r"]).read()
    with Master(ssp_dir / f"{system}.ssp", scenario=scenario, jacobi=jacobi) as master:
        master.initialise()
        master.set_state(runs[True][1])
        master.step(0.1)
        np.testing.assert_array_equal(master.probe(["plant.r"]).read(), after)


def test_in_process_components_refuse_and_fail_as_the_fmus(ssp_dir):
    """The in-process slaves return the statuses and messages of the FMUs' shim: a doStep that
    does not advance is refused, the instance is then in the error state, its FMU state still readable."""
    messages = {}
    for in_process in (False, True):
        with Master(ssp_dir / "EmffProposed.ssp", log_level=5, in_process=in_process) as master:
            master.initialise()
            master.step(0.1)
            for h in (1e-300, 0.1):
                with pytest.raises(MasterError) as failed:
                    master.step(h)
                messages.setdefault(in_process, []).append(str(failed.value))
            assert set(master.get_state()["components"]) == {"controller", "allocator", "plant"}
    assert messages[True] == messages[False]
    assert "failed in doStep at t = 0.1 s with status ERROR: fmi2DoStep: currentCommunicationPoint" in messages[True][0]
    assert "failed in setReal at t = 0.1 s with status ERROR: fmi2SetReal: refused" in messages[True][1]


@pytest.mark.parametrize("in_process", [False, True])
def test_master_reports_component_errors_with_name_and_time(ssp_dir, in_process):
    with Master(ssp_dir / "EmffProposed.ssp", in_process=in_process) as master:
        with pytest.raises(MasterError, match=r"component plant \(OrbitPlant\) failed in exitInitializationMode "
                                              r"at t = 0 s with status ERROR: .*mass\[3\] = -1.0 kg"):
            master.run(stop_time=1.0, overrides={"plant": {"mass[3]": -1.0}, "controller": {"mass[3]": -1.0}})


def test_master_rejects_missing_and_corrupt_files(tmp_path, ssp_dir):
    with pytest.raises(MasterError, match="no such SSP file"):
        Master(tmp_path / "nothing.ssp")
    bad = tmp_path / "bad.ssp"
    bad.write_bytes(b"not a zip archive")
    with pytest.raises(MasterError, match="not a readable SSP archive"):
        Master(bad)
    with pytest.raises(MasterError, match="scenario 'nonexistent' has no parameter set"):
        Master(ssp_dir / "EmffProposed.ssp", scenario="nonexistent")


def test_cli_run_writes_results_and_fails_cleanly(ssp_dir, tmp_path):
    out = tmp_path / "out"
    command = [sys.executable, "-m", "emff_system", "run", str(ssp_dir / "EmffUnloading.ssp"), "--scenario",
               "unloading", "--stop-time", "5", "--output-interval", "1", "-o", str(out), "--quiet"]
    done = subprocess.run(command, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert (out / "EmffUnloading_unloading.csv").is_file() and (out / "EmffUnloading_unloading.png").is_file()
    assert re.search(r"^allocator failures\s+0\s", done.stdout, re.M), done.stdout
    failed = subprocess.run(command[:4] + [str(tmp_path / "missing.ssp")] + command[5:], capture_output=True, text=True)
    assert failed.returncode == 2 and "error:" in failed.stderr and "Traceback" not in failed.stderr


def test_scenario_fmu_validates_and_equals_the_master(fmu_dir, ssp_dir):
    fmu = fmu_dir / "Maintenance.fmu"
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu))
    names = {v.name for v in md.modelVariables}
    assert {"r[5,3]", "sigma[1,1]", "omega[2,2]", "h[3,3]", "L[3]", "mu_sin[1,1]", "mu_cos[5,3]", "residual",
            "status"} <= names
    result = simulate_fmu(str(fmu), stop_time=10.0, step_size=1.0, output_interval=1.0,
                          output=["r[1,1]", "h[1,3]", "L[3]", "status"])
    with Master(ssp_dir / "EmffProposed.ssp") as master:
        rec = master.run(stop_time=10.0, record=["plant.r", "plant.h", "plant.L"], output_interval=1.0)
    for name in ("r[1,1]", "h[1,3]", "L[3]"):   # host steps of whole inner steps: bitwise the master's
        np.testing.assert_array_equal(result[name], rec.column(f"plant.{name}"))
    assert result["status"][-1] == 0


def test_scenario_fmu_is_bitwise_deterministic_across_processes(fmu_dir, tmp_path):
    """``fmpy simulate`` of the Unloading scenario FMU (all components, geomagnetic field) twice, in
    two processes: the CSV files are byte for byte the same."""
    outputs = []
    for k in range(2):
        out = tmp_path / f"run{k}.csv"
        subprocess.run([sys.executable, "-m", "fmpy", "simulate", str(fmu_dir / "Unloading.fmu"),
                        "--stop-time", "60", "--output-interval", "1", "--output-file", str(out)],
                       check=True, capture_output=True, timeout=600)
        outputs.append(out.read_bytes())
    assert len(outputs[0]) > 10_000 and outputs[0] == outputs[1]


def test_scenario_fmu_takes_any_host_step_ending_with_a_shorter_inner_step(fmu_dir, ssp_dir):
    """Two host steps of 0.15 s: each is an inner step of 0.1 s and one of 0.05 s, bitwise as the
    master computes them directly with the time rebased at the exact communication points."""
    d = Driver(fmu_dir / "Maintenance.fmu", "maintenance")
    d.initialise()
    d.slave.doStep(0.0, 0.15)
    d.slave.doStep(0.15, 0.15)
    record = ["plant.r", "plant.omega", "plant.h", "allocator.mu_sin"]
    with Master(ssp_dir / "EmffProposed.ssp") as master:
        master.initialise()
        for t in (0.0, 0.15):
            master.rebase(t)
            master.step(0.1)
            master.rebase(t + 0.1)
            master.step(0.15 - 0.1)
        assert master.time == (0.15 + 0.1) + (0.15 - 0.1)   # rebased, not 0.1 + 0.05 + 0.1 + 0.05
        expected = master.probe(record).arrays()
    for spec, values in zip(record, expected):
        np.testing.assert_array_equal(d.get_array(spec.split(".")[1], (5, 3)).ravel(), values)
    assert d.get("status") == 0 and not d.errors()
    d.free()


def test_scenario_fmu_default_experiment_runs_with_fmpy_defaults(fmu_dir, tmp_path):
    """The DefaultExperiment is the scenario's whole orbits at a 1 s step: ``fmpy simulate`` with no
    options steps 16 s and ends with a shorter step (its last inner step shorter than 0.1 s), which
    the FMU takes. The full two-orbit run takes ~3 min (run by hand: exit 0, 161 s CPU); here
    the same command with a stop time that also ends with a shorter step."""
    md = read_model_description(str(fmu_dir / "Maintenance.fmu"))
    experiment = md.defaultExperiment
    assert float(experiment.startTime) == 0.0 and float(experiment.stepSize) == 1.0
    assert float(experiment.stopTime) == scenarios()["maintenance"].stop_time   # 2 orbits, 11 852.76 s
    interval = float(experiment.stepSize)
    while float(experiment.stopTime) / interval > 1000:   # FMPy's choice of the output interval
        interval *= 2
    last = float(experiment.stopTime) % interval
    assert interval == 16.0 and abs(last / 0.1 - round(last / 0.1)) > 0.01   # ends with a shorter inner step
    out = tmp_path / "m.csv"
    done = subprocess.run([sys.executable, "-m", "fmpy", "simulate", str(fmu_dir / "Maintenance.fmu"),
                           "--stop-time", "2.345", "--output-file", str(out)], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr
    lines = out.read_text().splitlines()
    assert lines[0].startswith('"time","r[1,1]"') and [line.split(",")[0] for line in lines[1:]] == \
        ["0.0", "1.0", "2.0", "2.345"]


def test_scenario_fmu_outputs_hold_the_initial_state_in_initialization_mode(fmu_dir):
    """Reconfiguration's seeded random start, read before exitInitializationMode."""
    d = Driver(fmu_dir / "Reconfiguration.fmu", "reconfiguration")
    d.slave.setupExperiment(startTime=0.0)
    d.slave.enterInitializationMode()
    r0, sigma0 = reconfiguration_start(paper_targets())
    np.testing.assert_allclose(d.get_array("r", (5, 3)), r0, rtol=0, atol=1e-15)
    np.testing.assert_allclose(d.get_array("sigma", (5, 3)), sigma0, rtol=0, atol=1e-15)
    outputs = [v.name for v in d.md.modelVariables if v.causality == "output"]
    during = [d.get(name) for name in outputs]
    d.slave.exitInitializationMode()
    assert [d.get(name) for name in outputs] == during and not d.errors()
    d.free()


def test_scenario_fmu_state_round_trip(fmu_dir):
    """20 s, get state, 10 s, set state, 10 s again: bitwise the same outputs; the serialised state
    restores the run in the same instance and in a fresh one."""
    def run(d, start):
        rows = []
        for k in range(10):
            d.slave.doStep(start + k, 1.0)
            rows.append(np.concatenate([d.get_array(base, (5, 3)).ravel() for base in ("r", "h", "mu_sin")]
                                       + [[d.get("status"), d.get("failures"), d.get("residual")]]))
        return np.array(rows)

    d = Driver(fmu_dir / "Unloading.fmu", "unloading")
    assert d.md.coSimulation.canGetAndSetFMUstate and d.md.coSimulation.canSerializeFMUstate
    d.initialise()
    for k in range(20):
        d.slave.doStep(float(k), 1.0)
    state = d.slave.getFMUstate()
    blob = d.slave.serializeFMUstate(state)
    first = run(d, 20.0)
    d.slave.setFMUstate(state)
    np.testing.assert_array_equal(run(d, 20.0), first)
    d.slave.setFMUstate(d.slave.deSerializeFMUstate(blob))
    np.testing.assert_array_equal(run(d, 20.0), first)
    d.slave.freeFMUstate(state)
    d.free()
    fresh = Driver(fmu_dir / "Unloading.fmu", "fresh")
    fresh.slave.setFMUstate(fresh.slave.deSerializeFMUstate(blob))
    np.testing.assert_array_equal(run(fresh, 20.0), first)
    assert not fresh.errors()
    fresh.free()


def test_scenario_fmu_warns_when_an_instantaneous_step_is_not_whole_ac_periods(fmu_dir):
    def run(inner_step_size, host_step=0.5):
        messages = []

        def logger(component, instance, status, category, message):
            messages.append((status, message.decode()))

        simulate_fmu(str(fmu_dir / "Reconfiguration.fmu"), stop_time=0.5, output_interval=host_step,
                     start_values={"em_model": 1, "inner_step_size": inner_step_size}, logger=logger)
        return [message for status, message in messages if status == 1 and "AC periods" in message]
    assert run(0.1) == ["em_model = 1: inner_step_size = 0.1 s is not a whole number of AC periods (0.125 s): "
                        "the controller samples the AC oscillation at a different phase every step"]
    assert run(0.125) == []
    assert run(0.25, host_step=0.375) == []              # 0.25 s + 0.125 s: whole periods throughout
    assert run(0.125, host_step=0.2) == [                  # said once, not at every host step
        "em_model = 1: communicationStepSize = 0.2 s ends with an inner step of 0.075 s, which is not a whole "
        "number of AC periods (0.125 s): the controller samples the AC oscillation at a different phase every step"]


def test_master_rejects_a_controller_plant_mismatch_before_the_first_step(ssp_dir):
    """A shared parameter set on one component is set on every component that declares it (one
    value feeds all); different values for two components are refused before the first step."""
    with Master(ssp_dir / "EmffProposed.ssp") as master:
        with pytest.raises(MasterError, match=r"parameter mass\[2\] differs between components: controller = "
                                              r"200.0, plant = 150.0"):
            master.initialise(overrides={"plant": {"mass[2]": 150.0}, "controller": {"mass[2]": 200.0}})
    with Master(ssp_dir / "EmffProposed.ssp") as master:   # one ω_f feeds the plant and the allocator
        master.initialise(overrides={"plant": {"ac_frequency": 50.0, "inertia[2,1,1]": 120.0}})
        assert master.probe(["allocator.ac_frequency", "plant.ac_frequency"]).read().tolist() == [50.0, 50.0]
        assert master.probe(["controller.inertia[2,1,1]"]).read().tolist() == [120.0]


def test_master_takes_the_shared_parameters_from_the_ssp(ssp_dir, tmp_path):
    """The SSP's annotation names the parameters the components must agree on: without mass
    among them, the master lets a mass mismatch pass."""
    edited = tmp_path / "EmffProposed.ssp"
    with zipfile.ZipFile(ssp_dir / "EmffProposed.ssp") as src, zipfile.ZipFile(edited, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "SystemStructure.ssd":
                assert b'sharedParameters="mass inertia rw_count ' in data
                data = data.replace(b'sharedParameters="mass ', b'sharedParameters="')
            dst.writestr(item, data)
    with Master(edited) as master:
        assert "mass" not in master.shared_parameters and "rw_count" in master.shared_parameters
        master.initialise(overrides={"plant": {"mass[2]": 150.0}})
        with pytest.raises(MasterError, match="parameter rw_count differs"):
            master.initialise(overrides={"controller": {"rw_count": 3}, "plant": {"rw_count": 5}})


def test_collision_course_stops_the_run_naming_the_satellites(ssp_dir):
    """Satellites 2 and 5 start 1.1 m apart closing at 0.2 m/s: the plant stops the run with an error
    naming them (min_distance 1 m), the master reports component and time."""
    from emff_system.scenarios import expand

    r0 = paper_targets()
    r0[1] = [0.0, 1.1, 0.0]
    r0 -= r0.mean(axis=0)
    v0 = np.zeros((5, 3))
    v0[1, 1], v0[4, 1] = -0.1, 0.1
    with Master(ssp_dir / "EmffProposed.ssp", log_level=5) as master:
        with pytest.raises(MasterError, match=r"component plant \(OrbitPlant\) failed in doStep at t = .* "
                                              r"satellites 2 and 5 are .* m apart"):
            master.run(stop_time=5.0, overrides={"plant": {**expand("r0", r0), **expand("v0", v0)},
                                                 "controller": expand("r_d", r0)})


def test_reset_rerun_is_identical_and_instances_share_nothing(ssp_dir):
    """Run → reset → run gives bitwise the same results; two masters stepped in lockstep in one
    process give the same results as one alone (no shared state between instances)."""
    record = ["plant.r", "plant.h", "allocator.mu_sin"]
    with Master(ssp_dir / "EmffProposed.ssp") as a:
        first = a.run(stop_time=3.0, record=record, output_interval=1.0).array()
        again = a.run(stop_time=3.0, record=record, output_interval=1.0).array()
    np.testing.assert_array_equal(first, again)
    with Master(ssp_dir / "EmffProposed.ssp") as a, Master(ssp_dir / "EmffProposed.ssp", scenario="reconfiguration") as b:
        a.initialise()
        b.initialise()
        rec = Recording(a.probe(record))
        rec.sample()
        for _ in range(30):
            a.step(0.1)
            b.step(0.1)
            if abs(a.time % 1.0) < 1e-9 or abs(a.time % 1.0 - 1.0) < 1e-9:
                rec.sample()
    np.testing.assert_array_equal(rec.array(), first)


def test_cli_instantaneous_runs_step_whole_ac_periods(ssp_dir, tmp_path, capsys):
    """Instantaneous model: one AC period per step by default (2π/16π = 0.125 s in the
    reconfiguration); ``step_mean`` feeds the controller the plant's step means; ``--step-size ac``
    gives the averaged model the same step; a bad step is refused."""
    ssp = ssp_dir / "EmffProposed.ssp"
    instantaneous = run_case(ssp, RunOptions(tmp_path, scenario="reconfiguration", stop_time=1.0, em_model=1,
                                             output_interval=0.125, plot=False, progress=False))
    assert instantaneous.summary["step_size"] == 0.125 and not instantaneous.summary["step_mean"]
    assert instantaneous.stem == "EmffProposed_reconfiguration_instantaneous"
    assert np.allclose(np.diff(instantaneous.run["t"]), 0.125, rtol=0, atol=1e-12)
    averaged = run_case(ssp, RunOptions(tmp_path, scenario="reconfiguration", stop_time=1.0, step_size="ac",
                                        plot=False, progress=False))
    assert averaged.summary["step_size"] == 0.125 and averaged.stem == "EmffProposed_reconfiguration_ac"
    mean = run_case(ssp, RunOptions(tmp_path, scenario="reconfiguration", stop_time=1.0, em_model=1, step_mean=True,
                                    plot=False, progress=False))
    assert mean.stem == "EmffProposed_reconfiguration_instantaneous_mean"
    # L is published from the end state either way: it differs because the controller saw another state
    assert not np.array_equal(mean.run["L"][-1], instantaneous.run["L"][-1])
    assert run_case(ssp, RunOptions(tmp_path, scenario="maintenance", stop_time=0.5, em_model=1, plot=False,
                                    progress=False)).summary["step_size"] == 0.25   # ω_f = 8π
    with pytest.raises(SystemExit) as exit_info:
        cli_main(["run", str(ssp), "--step-size", "fast"])
    assert exit_info.value.code == 2 and "neither a step in s nor 'ac'" in capsys.readouterr().err


def test_cli_near_field_model_runs_the_coils_of_the_set_radius(ssp_dir, tmp_path):
    """``--em-model 2``: the near-field plant, one AC period per step like model 1, its own result
    name; 2 m coils move the formation differently from the far-field dipoles, 1 mm coils far less."""
    ssp = ssp_dir / "EmffProposed.ssp"

    def run(em_model, radius=None):
        overrides = tuple(("plant", f"coil_radius[{j}]", str(radius)) for j in range(1, 6)) if radius else ()
        return run_case(ssp, RunOptions(tmp_path / f"{em_model}_{radius}", scenario="reconfiguration", stop_time=2.0,
                                        em_model=em_model, output_interval=0.125, plot=False, progress=False,
                                        overrides=overrides))

    far, large, small = run(1), run(2, 2.0), run(2, 1e-3)
    assert large.stem == "EmffProposed_reconfiguration_nearfield" and large.summary["step_size"] == 0.125
    moved = np.abs(far.run["r"][-1] - far.run["r"][0]).max()
    large_change = np.abs(large.run["r"][-1] - far.run["r"][-1]).max()
    small_change = np.abs(small.run["r"][-1] - far.run["r"][-1]).max()
    assert large_change > 1e-2 * moved          # measured 0.06
    assert small_change < 0.1 * large_change    # measured 0.03: the closed loop amplifies even 1e-8 force changes
