"""Build NativePdController.fmu: the conventional comparison law as a plain C FMI 2.0 co-simulation
FMU, compiled with the system C compiler (``cc``), no Python at run time.

    python examples/native_controller/build.py                 # -> examples/native_controller/NativePdController.fmu
    python examples/native_controller/build.py -o /tmp/x.fmu   # elsewhere

The interface (names, causality, units, descriptions naming frames, start values, in the order and
with the value references of the project's ConventionalController) is generated from the project's
declarations: the controller parameters (``ControllerParams``, ``ConventionalGains``) and the
signals (``emff_fmus.formation.SIGNALS``). They go into ``modelDescription.xml`` and into the C
header ``model_variables.h`` that ``native_pd_controller.c`` is compiled with. The number of
satellites is fixed at compile time (``--satellites``, default the paper's 5).
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement, indent, tostring

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1] / "src"))

from emff_controller.conventional import ConventionalGains  # noqa: E402
from emff_controller.kinematics import ControllerParams  # noqa: E402
from emff_fmus.formation import COMMANDS, EARTH_FIELD, SIGNALS, STATE  # noqa: E402
from fmi_adapter.variables import AXES, UNITS  # noqa: E402
from modelbase.declared import declarations, default_for, shape_for  # noqa: E402
from modelbase.names import indexed_elements  # noqa: E402
from orbit_plant.environment import MU_EARTH, R_EARTH  # noqa: E402
from orbit_plant.formation import PAPER_SATELLITES  # noqa: E402

MODEL = "NativePdController"
DEFAULT_OUT = HERE / f"{MODEL}.fmu"
SOURCE = HERE / "native_pd_controller.c"
DESCRIPTION = ("Conventional EMFF comparison law in plain C (no pythonfmu): PD position control by EM force "
               "with gravity-gradient cancellation, attitude by the wheels absorbing the generated EM torque "
               "(paper eq. 4-2)")
CFLAGS = ["-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-ffp-contract=off", "-Wall", "-Wextra"]


@dataclass(frozen=True)
class Variable:
    """One FMI scalar variable; ``kind`` is parameter, input or output, ``type`` Real, Integer or Boolean."""

    name: str
    kind: str
    type: str
    unit: str | None
    description: str
    start: float | int | bool | None


def interface(n: int) -> tuple[list[Variable], dict[str, int]]:
    """The variables in value-reference order (that of ConventionalController's registration) and
    the value reference of each name (of its first element for an array)."""
    variables: list[Variable] = []
    first: dict[str, int] = {}

    def add_array(name, kind, unit, description, values: np.ndarray):
        first[name] = len(variables)
        for index, full in indexed_elements(name, values.shape):
            labels = {"j": index[0] + 1, "axis": AXES[index[-1]] if values.shape[-1] == 3 else ""}
            labels.update({key: index[pos] + 1 for key, pos in (("k", 1), ("l", 2)) if values.ndim > pos})
            start = None if kind == "output" else float(values[index])
            variables.append(Variable(full, kind, "Real", unit, description.format(**labels), start))

    def add_declared(cls):
        for field in declarations(cls):
            name, meta = field.name, field.metadata
            if name in EARTH_FIELD + ("L_d", "gains"):
                continue
            if "group" in meta:
                add_declared(meta["group"])
            elif meta["shape"]:
                values = np.asarray(default_for(field, n), dtype=float).reshape(shape_for(field, n))
                add_array(name, "parameter", meta["unit"], meta["description"], values)
            else:
                kind, cast = {"float": ("Real", float), "int": ("Integer", int), "bool": ("Boolean", bool)}[
                    field.type if isinstance(field.type, str) else field.type.__name__]
                first[name] = len(variables)
                variables.append(Variable(name, "parameter", kind, meta["unit"] if kind == "Real" else None,
                                          meta["description"], cast(default_for(field, n))))

    def add_signals(kind, names):
        for name in names:
            unit, description = SIGNALS[name]
            add_array(name, kind, unit, description, np.zeros((n, 3)))

    add_declared(ControllerParams)
    add_signals("input", STATE)
    add_signals("output", COMMANDS)
    add_declared(ConventionalGains)
    add_signals("input", ("tau_em",))
    return variables, first


def guid(variables: list[Variable], n: int) -> str:
    """A GUID that changes with the interface and the source."""
    return "{%s}" % uuid.uuid5(uuid.NAMESPACE_URL, f"{MODEL}/{n}/{variables!r}/{SOURCE.read_text()}")


def model_description(variables: list[Variable], model_guid: str) -> bytes:
    """modelDescription.xml: units, descriptions, ModelStructure (every output with no direct
    dependency on the inputs; at initialisation, on the parameters)."""
    root = Element("fmiModelDescription", fmiVersion="2.0", modelName=MODEL, guid=model_guid,
                   description=DESCRIPTION, author="EMFF-FMI developers", version="0.1.0",
                   generationTool="EMFF-FMI examples/native_controller/build.py",
                   variableNamingConvention="structured", numberOfEventIndicators="0")
    SubElement(root, "CoSimulation", modelIdentifier=MODEL, needsExecutionTool="false",
               canHandleVariableCommunicationStepSize="true", canInterpolateInputs="false",
               maxOutputDerivativeOrder="0", canRunAsynchronuously="false",
               canBeInstantiatedOnlyOncePerProcess="false", canNotUseMemoryManagementFunctions="true",
               canGetAndSetFMUstate="true", canSerializeFMUstate="true", providesDirectionalDerivative="false")
    units = SubElement(root, "UnitDefinitions")
    for unit in sorted({v.unit for v in variables if v.unit is not None}):
        SubElement(SubElement(units, "Unit", name=unit), "BaseUnit", {k: str(e) for k, e in UNITS[unit].items()})
    categories = SubElement(root, "LogCategories")
    SubElement(categories, "Category", name="logStatusError", description="refused calls and model errors")
    SubElement(categories, "Category", name="logAll", description="everything (with debug logging on)")
    model_variables = SubElement(root, "ModelVariables")
    for vr, v in enumerate(variables):
        attributes = {"name": v.name, "valueReference": str(vr), "description": v.description, "causality": v.kind}
        if v.kind == "parameter":
            attributes.update(variability="fixed", initial="exact")
        elif v.type != "Real":
            attributes["variability"] = "discrete"
        sv = SubElement(model_variables, "ScalarVariable", attributes)
        typed = SubElement(sv, v.type)
        if v.start is not None:
            typed.set("start", str(v.start).lower() if v.type == "Boolean" else repr(v.start))
        if v.unit is not None:
            typed.set("unit", v.unit)
    structure = SubElement(root, "ModelStructure")
    outputs, initial = SubElement(structure, "Outputs"), SubElement(structure, "InitialUnknowns")
    for index, v in enumerate(variables, start=1):
        if v.kind == "output":
            SubElement(outputs, "Unknown", index=str(index), dependencies="")
            SubElement(initial, "Unknown", index=str(index))
    indent(root)
    return tostring(root, encoding="UTF-8", xml_declaration=True)


def header(variables: list[Variable], first: dict[str, int], n: int, model_guid: str) -> str:
    """model_variables.h: what the C code knows of the interface."""
    def c_string(text):
        return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'

    lines = ["/* Generated by build.py from the project's declarations: do not edit. */",
             f"#define N_SAT {n}", f"#define N_VARS {len(variables)}", f"#define MODEL_GUID {c_string(model_guid)}",
             f"#define MU_EARTH {MU_EARTH!r}   /* m^3/s^2 */", f"#define R_EARTH {R_EARTH!r}   /* m */", "",
             "enum {   /* value reference of each variable, of the first element of an array (row-major) */"]
    lines += [f"    VR_{name} = {vr}," for name, vr in first.items()]
    lines += ["};", "", "/* R Real, I Integer, B Boolean */",
              f"static const char VAR_TYPE[N_VARS + 1] = {c_string(''.join(v.type[0] for v in variables))};",
              "/* p parameter, i input, o output */",
              f"static const char VAR_CAUSALITY[N_VARS + 1] = {c_string(''.join(v.kind[0] for v in variables))};",
              "static const char *const VAR_NAME[N_VARS] = {"]
    lines += [f"    {c_string(v.name)}," for v in variables]
    lines += ["};", "static const double VAR_START[N_VARS] = {   /* outputs: 0 until the first doStep */"]
    lines += [f"    {float(v.start or 0)!r},   /* {v.name} */" for v in variables]
    lines += ["};", ""]
    return "\n".join(lines)


def compile_library(source_header: str, work: Path) -> Path:
    """``cc`` the C source with the vendored FMI 2.0 headers and the generated header into work/."""
    cc = shutil.which("cc")
    if cc is None:
        raise SystemExit("build.py: no C compiler: 'cc' is not on PATH (install gcc or clang)")
    (work / "model_variables.h").write_text(source_header)
    library = work / f"{MODEL}.so"
    command = [cc, *CFLAGS, f"-I{HERE / 'fmi2'}", f"-I{work}", "-o", str(library), str(SOURCE), "-lm"]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"build.py: {' '.join(command)} failed:\n{done.stderr}")
    if done.stderr.strip():
        print(done.stderr, file=sys.stderr)
    return library


def build(out: Path = DEFAULT_OUT, n: int = PAPER_SATELLITES) -> Path:
    """Build the FMU for n satellites into ``out``; returns ``out``."""
    variables, first = interface(n)
    model_guid = guid(variables, n)
    with tempfile.TemporaryDirectory() as tmp:
        library = compile_library(header(variables, first, n, model_guid), Path(tmp))
        out.parent.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as fmu:
            fmu.writestr("modelDescription.xml", model_description(variables, model_guid))
            fmu.write(library, f"binaries/linux64/{MODEL}.so")
            fmu.write(HERE / "fmi2" / "LICENSE.txt", "documentation/licenses/fmi2-headers.txt")
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--out", type=Path, default=DEFAULT_OUT, help=f"FMU to write (default {DEFAULT_OUT})")
    parser.add_argument("--satellites", type=int, default=PAPER_SATELLITES,
                        help=f"number of satellites, fixed at compile time (default {PAPER_SATELLITES})")
    args = parser.parse_args(argv)
    if args.satellites < 2:
        parser.error(f"--satellites {args.satellites}: an EMFF formation needs at least 2")
    print(f"compiling {SOURCE.name} with cc ...", flush=True)
    out = build(args.out, args.satellites)
    from fmpy.validation import validate_fmu
    problems = validate_fmu(str(out))
    for problem in problems:
        print(f"{out}: {problem}", file=sys.stderr)
    print(f"{out}: {'ok' if not problems else 'INVALID'}")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
