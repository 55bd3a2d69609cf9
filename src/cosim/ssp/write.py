"""SSP 1.0 archives of the systems of :mod:`emff_system.systems`, written from the built FMUs (so
names cannot drift).

Each archive holds ``SystemStructure.ssd`` (components, connectors, connections expanded per
element, default experiment, and the master's step size, stepping order and shared parameters as
an annotation), the FMUs in ``resources/`` and one parameter set per scenario and component,
``resources/<scenario>/<component>.ssv``. The SSD binds the default scenario; a master selects
another by swapping the ``.ssv`` sources.
"""
from __future__ import annotations

import re
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from fmpy import read_model_description

from emff_system.scenarios import DEFAULT_SCENARIO, Scenario, scenarios
from emff_system.systems import SYSTEMS, System
from .names import MASTER_ANNOTATION, NS, SSD, q

for prefix, uri in NS.items():
    ET.register_namespace(prefix, uri)

TYPE_TAG = {"Real": "ssc:Real", "Integer": "ssc:Integer", "Boolean": "ssc:Boolean", "String": "ssc:String"}
KIND = ("input", "output", "parameter")


def split(name: str) -> tuple[str, str]:
    """``"r[2,3]"`` → ``("r", "[2,3]")``; a scalar's index is ``""``."""
    match = re.fullmatch(r"(.*?)(\[[\d,]+\])?", name)
    return match[1], match[2] or ""


def connections(system: System, descriptions: dict) -> list[tuple[str, str, str, str]]:
    """(start element, start connector, end element, end connector) of every element of every
    connection, in the order of the targets' inputs."""
    sources = {tuple(target.split(".")): tuple(source.split(".")) for source, target in system.connections}
    outputs = {element: {v.name for v in md.modelVariables if v.causality == "output"}
               for element, md in descriptions.items()}
    used, result = set(), []
    for element, md in descriptions.items():
        for v in md.modelVariables:
            base, index = split(v.name)
            if v.causality != "input" or (element, base) not in sources:
                continue
            start, start_base = sources[(element, base)]
            if start_base + index not in outputs[start]:
                raise ValueError(f"system {system.name}: {start} ({descriptions[start].modelName}) has no output "
                                 f"{start_base + index!r} for input {element}.{v.name}")
            result.append((start, start_base + index, element, v.name))
            used.add((element, base))
    unused = set(sources) - used
    if unused:
        raise ValueError(f"system {system.name}: connections to no input: "
                         f"{sorted('.'.join(end) for end in unused)}")
    return result


def connectors(md) -> ET.Element:
    """The ``<ssd:Connectors>`` of an FMU: every input, output and parameter of a type in
    :data:`TYPE_TAG`, with its unit."""
    element = ET.Element(q("ssd:Connectors"))
    for v in md.modelVariables:
        if v.causality in KIND and v.type in TYPE_TAG:
            c = ET.SubElement(element, q("ssd:Connector"), name=v.name, kind=v.causality)
            attrs = {"unit": v.unit} if v.type == "Real" and v.unit else {}
            ET.SubElement(c, q(TYPE_TAG[v.type]), attrs)
    return element


def parameter_set(name: str, md, values: dict) -> bytes:
    """An SSV file with ``values`` typed after the FMU's variables."""
    variables = {v.name: v for v in md.modelVariables}
    root = ET.Element(q("ssv:ParameterSet"), version="1.0", name=name)
    params = ET.SubElement(root, q("ssv:Parameters"))
    for key, value in values.items():
        if key not in variables or variables[key].causality != "parameter":
            raise KeyError(f"{md.modelName} has no parameter {key!r}")
        p = ET.SubElement(params, q("ssv:Parameter"), name=key)
        kind = variables[key].type
        text = str(bool(value)).lower() if kind == "Boolean" else str(int(value)) if kind == "Integer" else repr(float(value))
        ET.SubElement(p, q(f"ssv:{kind}"), value=text)
    return ET.tostring(root, xml_declaration=True, encoding="UTF-8")


def parameter_values(system: System, case: Scenario, element: str, md) -> dict:
    """The values of one component in one scenario: the scenario's formation parameters that the
    FMU declares, the system's values for the instance, the scenario's."""
    unshared = set(case.formation) - set(system.shared_parameters)
    if unshared:
        raise ValueError(f"scenario {case.name}: formation parameters {sorted(unshared)} are not shared "
                         f"parameters of system {system.name}")
    declared = {split(v.name)[0] for v in md.modelVariables if v.causality == "parameter"}
    return {**{k: v for k, v in case.formation.items() if k in declared}, **system.parameters.get(element, {}),
            **case.values(element)}


def system_structure(system: System, descriptions: dict, stop_time: float, step_size: float) -> bytes:
    root = ET.Element(q("ssd:SystemStructureDescription"), version="1.0", name=system.name,
                      description=system.title, generationTool="EMFF-FMI build.py")
    sys_el = ET.SubElement(root, q("ssd:System"), name=system.name, description=system.title)
    elements = ET.SubElement(sys_el, q("ssd:Elements"))
    for element, md in descriptions.items():
        comp = ET.SubElement(elements, q("ssd:Component"), name=element, type="application/x-fmu-sharedlibrary",
                             source=f"resources/{md.modelName}.fmu")
        comp.append(connectors(md))
        bindings = ET.SubElement(comp, q("ssd:ParameterBindings"))
        ET.SubElement(bindings, q("ssd:ParameterBinding"), source=f"resources/{DEFAULT_SCENARIO}/{element}.ssv")
    conns = ET.SubElement(sys_el, q("ssd:Connections"))
    for a, ac, b, bc in connections(system, descriptions):
        ET.SubElement(conns, q("ssd:Connection"), startElement=a, startConnector=ac, endElement=b, endConnector=bc)
    ET.SubElement(root, q("ssd:DefaultExperiment"), startTime="0", stopTime=repr(stop_time))
    notes = ET.SubElement(root, q("ssd:Annotations"))
    note = ET.SubElement(notes, q("ssc:Annotation"), type=MASTER_ANNOTATION)
    ET.SubElement(note, "Master", stepSize=repr(step_size), order=" ".join(system.order),
                  defaultScenario=DEFAULT_SCENARIO, sharedParameters=" ".join(system.shared_parameters))
    ET.indent(root)
    return ET.tostring(root, xml_declaration=True, encoding="UTF-8")


def write_ssp(system: System, fmu_dir: Path, dest: Path, cases: dict[str, Scenario] | None = None) -> Path:
    """Write ``dest/<system.name>.ssp`` from the FMUs in ``fmu_dir`` with a parameter set per case of
    ``cases`` (default the paper's :func:`~emff_system.scenarios.scenarios`; it must hold
    DEFAULT_SCENARIO)."""
    descriptions = {element: read_model_description(str(fmu_dir / f"{model}.fmu"))
                    for element, model in system.instances.items()}
    cases = scenarios() if cases is None else cases
    default = cases[DEFAULT_SCENARIO]
    path = dest / f"{system.name}.ssp"
    dest.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(path.name + ".partial")   # replaced whole, never left half-written
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr(SSD,
                         system_structure(system, descriptions, default.stop_time, default.step_size))
        for model in sorted(set(system.instances.values())):
            archive.write(fmu_dir / f"{model}.fmu", f"resources/{model}.fmu")
        for case in cases.values():
            for element, md in descriptions.items():
                archive.writestr(f"resources/{case.name}/{element}.ssv",
                                 parameter_set(case.name, md, parameter_values(system, case, element, md)))
    partial.replace(path)
    return path


def validate_ssp(path: Path) -> list[str]:
    """Problems found by FMPy's SSP 1.0 schema validation of the SSD and every SSV."""
    from lxml import etree
    from fmpy.ssp.ssd import validate_tree

    problems = []
    with zipfile.ZipFile(path) as archive:
        for name in archive.namelist():
            schema = ("SystemStructureDescription.xsd" if name.endswith(".ssd")
                      else "SystemStructureParameterValues.xsd" if name.endswith(".ssv") else None)
            if schema:
                try:
                    validate_tree(etree.fromstring(archive.read(name)), schema)
                except Exception as exc:  # fmpy raises a plain Exception listing the schema errors
                    problems.append(f"{path.name}/{name}: {exc}")
    return problems


def write_all(fmu_dir: Path, dest: Path) -> list[Path]:
    return [write_ssp(system, fmu_dir, dest) for system in SYSTEMS.values()]
