"""The controller contract, ``complete`` and ``swap`` as a user meets them.

Validated: the contract agrees with the built controller FMUs and the plant's signals; a plain
pythonfmu FMU fails ``fmpy validate`` and passes after ``complete`` (names and causalities kept,
contract units added); ``swap`` puts ConventionalController or a pythonfmu controller into
EmffProposed.ssp (connections dropped and added, parameter sets rewritten, archive valid) and
refuses FMUs that break the contract with one precise line; the master skips optional variables
a controller lacks, lists every missing required one, and runs a swapped SSP.
"""
from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from cosim.algorithm.master import Master
from cosim.errors import MasterError
from cosim.ssp.names import NS, SSD
from cosim.ssp.write import validate_ssp
from emff_fmus.formation import COMMANDS, SIGNALS, STATE
from emff_system import cli
from emff_system.complete import complete_fmu
from emff_system.contract import ROLE, contract, role_contracts
from emff_system.swap import replaced, swap_ssp

N = 5
# A user's controller, plain pythonfmu 0.7: forces damp the velocities, satellite 1's EM torque
# keeps the angular momentum (so the allocator with objective 0 can realise it).
SOURCE = '''
import numpy as np
import pythonfmu
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class {name}(Fmi2Slave):
    description = "damping test controller"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.kd = 0.02
        self.register_variable(Real("kd", causality=Fmi2Causality.parameter))
        for name, kind in {parameters}:
            setattr(self, name, 0)
            self.register_variable(getattr(pythonfmu, kind)(name, causality=Fmi2Causality.parameter))
        self.arrays = {{}}
        for name, causality in {variables}:
            array = self.arrays[name] = np.zeros(({n}, 3))
            for j in range({n}):
                for k in range(3):
                    self.register_variable(Real(
                        f"{{name}}[{{j + 1}},{{k + 1}}]", causality=getattr(Fmi2Causality, causality),
                        getter=lambda a=array, j=j, k=k: float(a[j, k]),
                        setter=None if causality == "output" else
                        (lambda value, a=array, j=j, k=k: a.__setitem__((j, k), value))))

    def do_step(self, t, dt):
        a = self.arrays
        if "f_cmd" in a and "v" in a:
            f = -self.kd * a["v"]
            a["f_cmd"][...] = f - f.mean(0)
            if "tau_cmd" in a and "r" in a:
                a["tau_cmd"][...] = 0.0
                a["tau_cmd"][0] = -np.cross(a["r"], a["f_cmd"]).sum(0)
        return True
'''


def build_user_fmu(folder: Path, name: str, inputs=STATE, outputs=COMMANDS, n=N, parameters=()) -> Path:
    """A pythonfmu FMU ``folder/<name>.fmu`` with these inputs and outputs (n × 3 each) and scalar
    ``parameters`` ((name, pythonfmu type name), …)."""
    variables = [(v, "input") for v in inputs] + [(v, "output") for v in outputs]
    script = folder / f"{name}.py"
    script.write_text(SOURCE.format(name=name, variables=variables, n=n, parameters=list(parameters)))
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(folder)],
                   check=True, capture_output=True, cwd=folder)
    return folder / f"{name}.fmu"


@pytest.fixture(scope="module")
def user_fmu(tmp_path_factory) -> Path:
    """The user's controller (state in, commands out, no optional variable), completed."""
    folder = tmp_path_factory.mktemp("user")
    fmu = build_user_fmu(folder, "MyPD")
    complete_fmu(fmu)
    return fmu


def ssd(path: Path) -> ET.Element:
    with zipfile.ZipFile(path) as archive:
        return ET.fromstring(archive.read(SSD))


def ssv(path: Path, name: str) -> dict[str, str]:
    with zipfile.ZipFile(path) as archive:
        root = ET.fromstring(archive.read(name))
    return {p.get("name"): next(iter(p)).get("value") for p in root.iterfind("ssv:Parameters/ssv:Parameter", NS)}


def rewrite_model_description(fmu: Path, out: Path, edit) -> Path:
    """``fmu`` with ``edit(root)`` applied to its model description, written to ``out``."""
    with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(out, "w") as target:
        for item in source.infolist():
            data = source.read(item)
            if item.filename == "modelDescription.xml":
                root = ET.fromstring(data)
                edit(root)
                data = ET.tostring(root, xml_declaration=True, encoding="UTF-8")
            target.writestr(item, data)
    return out


# -- the contract -----------------------------------------------------------------------------
def test_contract_agrees_with_the_built_controllers(fmu_dir):
    terms = contract(ROLE)
    assert [t.name for t in terms.values() if t.required] == list(STATE) + list(COMMANDS)
    assert {"B_earth", "mu_dc", "tau_em"} <= {t.name for t in terms.values() if t.kind == "input" and not t.required}
    assert {"rw_count", "r_d", "sigma_d", "mass", "inertia", "altitude", "k1_position", "lambda_p1"} <= \
        {t.name for t in terms.values() if t.kind == "parameter"}
    for name in ("EmffController", "ConventionalController"):
        variables = {v.name: v for v in read_model_description(str(fmu_dir / f"{name}.fmu")).modelVariables}
        for term in terms.values():
            if name in term.models or term.required:
                for element in term.elements(N):
                    assert variables[element].causality == term.kind, element
                    assert (variables[element].unit or "") == term.unit, element
    for term in terms.values():
        if term.name in SIGNALS:
            assert term.unit == SIGNALS[term.name][0]
    assert contract("plant") == {}


# -- complete ---------------------------------------------------------------------------------
def test_complete_makes_a_pythonfmu_fmu_pass_fmpy_validate(tmp_path, capsys):
    fmu = build_user_fmu(tmp_path, "Raw")
    assert validate_fmu(str(fmu)), "pythonfmu's FMU was expected to fail fmpy validate"
    out = complete_fmu(fmu, tmp_path / "Completed.fmu")
    assert "units on" in capsys.readouterr().out
    assert validate_fmu(str(out)) == []
    with zipfile.ZipFile(fmu) as archive:
        raw = ET.fromstring(archive.read("modelDescription.xml"))
    before = {sv.get("name"): sv.get("causality") for sv in raw.iter("ScalarVariable")}
    after = {v.name: v for v in read_model_description(str(out)).modelVariables}
    assert {name: v.causality for name, v in after.items()} == before
    assert after["r[2,1]"].unit == "m" and after["h[5,3]"].unit == "N.m.s" and after["f_cmd[1,1]"].unit == "N"
    assert after["kd"].unit is None and after["kd"].variability == "fixed"
    assert validate_fmu(str(fmu)), "without -o the input must stay as it was"
    complete_fmu(fmu)
    assert validate_fmu(str(fmu)) == []


# -- swap -------------------------------------------------------------------------------------
def test_swap_in_the_conventional_controller(fmu_dir, ssp_dir, tmp_path):
    out = tmp_path / "Swapped.ssp"
    notes = swap_ssp(ssp_dir / "EmffProposed.ssp", {"controller": fmu_dir / "ConventionalController.fmu"}, out)
    assert any("B_earth[1]..[3]" in note and "dropped" in note for note in notes)
    assert any("tau_em[1,1]..[5,3]" in note and "connected from plant" in note for note in notes)
    assert any("objective = 1" in note for note in notes)
    root = ssd(out)
    component = root.find("ssd:System/ssd:Elements/ssd:Component[@name='controller']", NS)
    assert component.get("source") == "resources/ConventionalController.fmu"
    ends = {(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
            for c in root.iterfind("ssd:System/ssd:Connections/ssd:Connection", NS)}
    assert ("plant", "tau_em[3,2]", "controller", "tau_em[3,2]") in ends
    assert not any(end[3].startswith("B_earth") and end[2] == "controller" for end in ends)
    with zipfile.ZipFile(out) as archive:
        assert "resources/EmffController.fmu" not in archive.namelist()
    assert ssv(out, "resources/maintenance/allocator.ssv")["objective"] == "0"   # the SSP's, unchanged
    assert ssv(out, "resources/reconfiguration/controller.ssv") == \
        ssv(ssp_dir / "EmffProposed.ssp", "resources/reconfiguration/controller.ssv")
    assert validate_ssp(out) == []


def test_swap_in_a_pythonfmu_controller_and_run_it(user_fmu, ssp_dir, tmp_path):
    out = tmp_path / "Mine.ssp"
    notes = swap_ssp(ssp_dir / "EmffProposed.ssp", {"controller": user_fmu}, out)
    assert any(note.startswith("controller (MyPD) has no parameter r_d[1,1]..[5,3]") for note in notes)
    assert any("rw_count" in note for note in notes)
    assert "rw_count" not in ssv(out, "resources/unloading/controller.ssv")
    with zipfile.ZipFile(out) as archive:   # the inputs meant to stay unconnected travel along
        assert 'openInputs="controller.mu_dc plant.mu_dc"' in archive.read(SSD).decode()
    with Master(out, contracts=role_contracts()) as master:
        assert not [line for line in master.notes + master.warnings if line.startswith("controller")]   # none to skip
        recording = master.run(stop_time=20.0, record=["controller.f_cmd", "allocator.failures", "plant.v"])
    assert recording.column("allocator.failures")[-1] == 0
    assert np.abs(recording.column("controller.f_cmd[2,1]")).max() > 0.0


def test_swap_gives_the_new_fmu_a_unique_file_name(user_fmu, fmu_dir, ssp_dir, tmp_path):
    named = tmp_path / "OrbitPlant.fmu"
    named.write_bytes(user_fmu.read_bytes())
    out = tmp_path / "Two.ssp"
    swap_ssp(ssp_dir / "EmffProposed.ssp", {"controller": named, "allocator": fmu_dir / "DipoleAllocator.fmu"}, out)
    sources = {c.get("name"): c.get("source") for c in ssd(out).iterfind("ssd:System/ssd:Elements/ssd:Component", NS)}
    assert sources == {"controller": "resources/OrbitPlant_2.fmu", "allocator": "resources/DipoleAllocator.fmu",
                       "plant": "resources/OrbitPlant.fmu"}
    with zipfile.ZipFile(out) as archive:
        assert archive.read("resources/OrbitPlant_2.fmu") == user_fmu.read_bytes()
        assert sorted(n for n in archive.namelist() if n.endswith(".fmu")) == sorted(sources.values())


def test_swap_types_the_values_after_the_new_fmu(ssp_dir, tmp_path):
    real = build_user_fmu(tmp_path, "RealCount", parameters=[("rw_count", "Real")])
    complete_fmu(real)
    out = tmp_path / "Real.ssp"
    swap_ssp(ssp_dir / "EmffProposed.ssp", {"controller": real}, out)
    with zipfile.ZipFile(out) as archive:
        root = ET.fromstring(archive.read("resources/maintenance/controller.ssv"))
    value = root.find("ssv:Parameters/ssv:Parameter[@name='rw_count']/ssv:Real", NS)
    original = ssv(ssp_dir / "EmffProposed.ssp", "resources/maintenance/controller.ssv")
    assert float(value.get("value")) == float(original["rw_count"])
    boolean = build_user_fmu(tmp_path, "BoolCount", parameters=[("rw_count", "Boolean")])
    complete_fmu(boolean)
    with pytest.raises(MasterError, match=r"controller\.rw_count = 5 \(Integer\) in "
                                          r"resources/maintenance/controller.ssv cannot become a Boolean"):
        swap_ssp(ssp_dir / "EmffProposed.ssp", {"controller": boolean}, tmp_path / "Bool.ssp")


def test_run_replace_runs_a_one_off_swap(user_fmu, ssp_dir, tmp_path, capsys):
    status = cli.main(["run", str(ssp_dir / "EmffProposed.ssp"), "--replace", f"controller={user_fmu}",
                       "--stop-time", "2", "--no-plot", "--quiet", "--results", str(tmp_path)])
    assert status == 0
    assert "info: controller (MyPD) has no input B_earth[1]..[3]" in capsys.readouterr().err


@pytest.mark.parametrize("case, expected", [
    ("missing output", "no output hdot_cmd[1,1]..[5,3]"),
    ("wrong causality", "hdot_cmd[1,1]..[5,3] is input, the contract needs output"),
    ("wrong unit", "r[1,1]..[5,3] has unit 'm/s', the contract needs 'm'"),
    ("wrong size", "satellites"),
])
def test_swap_refuses_what_breaks_the_contract(case, expected, ssp_dir, tmp_path):
    if case == "wrong unit":
        def wrong_unit(root):
            for sv in root.iter("ScalarVariable"):
                if sv.get("name").startswith("r["):
                    sv.find("Real").set("unit", "m/s")
        fmu = rewrite_model_description(build_user_fmu(tmp_path, "Units"), tmp_path / "Units2.fmu", wrong_unit)
    else:
        outputs = [c for c in COMMANDS if c != "hdot_cmd"] if case != "wrong size" else COMMANDS
        inputs = STATE + (("hdot_cmd",) if case == "wrong causality" else ())
        fmu = build_user_fmu(tmp_path, "Broken", inputs=inputs, outputs=outputs, n=3 if case == "wrong size" else N)
    complete_fmu(fmu)
    with pytest.raises(MasterError) as error:
        swap_ssp(ssp_dir / "EmffProposed.ssp", {"controller": fmu}, tmp_path / "out.ssp")
    message = str(error.value)
    assert expected in message and fmu.name in message and "controller" in message and "\n" not in message
    assert not (tmp_path / "out.ssp").exists()


def test_swap_names_the_valid_components(user_fmu, ssp_dir, tmp_path, capsys):
    status = cli.main(["swap", str(ssp_dir / "EmffProposed.ssp"), f"controler={user_fmu}",
                       "-o", str(tmp_path / "x.ssp")])
    err = capsys.readouterr().err
    assert status == 1 and "'controler'" in err and "controller, allocator, plant" in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_replaced_removes_its_temporary_ssp(user_fmu, ssp_dir):
    with replaced(ssp_dir / "EmffProposed.ssp", {"controller": user_fmu}) as path:
        assert path.is_file() and path.name == "EmffProposed+MyPD.ssp"
    assert not path.exists()


# -- the master -------------------------------------------------------------------------------
def archive_with_controller(ssp: Path, fmu: Path, out: Path) -> Path:
    """``ssp`` with its controller's FMU file replaced by ``fmu`` and nothing else changed (by hand)."""
    with zipfile.ZipFile(ssp) as source, zipfile.ZipFile(out, "w") as target:
        for item in source.infolist():
            data = fmu.read_bytes() if item.filename == "resources/EmffController.fmu" else source.read(item)
            target.writestr(item, data)
    return out


def test_master_skips_optional_variables_the_controller_lacks(user_fmu, ssp_dir, tmp_path, capsys):
    ssp = archive_with_controller(ssp_dir / "EmffUnloading.ssp", user_fmu, tmp_path / "Hand.ssp")
    with Master(ssp, contracts=role_contracts()) as master:
        notes = master.notes
    err = capsys.readouterr().err
    for expected in ("controller (MyPD) has no input B_earth[1]..[3]: not connected",
                     "controller (MyPD) has no input mu_dc[1,1]..[5,3]: not connected",
                     "controller (MyPD) has no parameter rw_count: not set"):
        assert expected in notes and f"info: {expected}" in err


def test_master_lists_every_missing_required_variable(ssp_dir, tmp_path):
    fmu = build_user_fmu(tmp_path, "NoState", inputs=("v", "sigma", "omega", "h"), outputs=("f_cmd", "tau_cmd"))
    complete_fmu(fmu)
    ssp = archive_with_controller(ssp_dir / "EmffProposed.ssp", fmu, tmp_path / "Hand.ssp")
    with pytest.raises(MasterError) as error:
        Master(ssp, contracts=role_contracts())
    message = str(error.value)
    assert "controller (NoState) has no input r[1,1]..[5,3], connected from plant" in message
    assert "no output hdot_cmd[1,1]..[5,3], connected to plant" in message
    assert "controller contract" in message and "different formations" not in message


def test_unknown_scenario_lists_the_valid_ones(ssp_dir):
    with pytest.raises(MasterError, match="scenario 'maintenance2' has no parameter set in this SSP; valid "
                                          "scenarios: maintenance, reconfiguration, unloading"):
        Master(ssp_dir / "EmffProposed.ssp", scenario="maintenance2")
