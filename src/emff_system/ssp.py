"""SSP 1.0 archives of the EMFF systems, written from the built FMUs (names cannot drift).

Each archive holds ``SystemStructure.ssd`` (components, connectors, connections, default
experiment, the master's step size and Gauss-Seidel order as an annotation), the FMUs in
``resources/`` and one parameter set per scenario and component, ``resources/<scenario>/<component>.ssv``.
The SSD binds the default scenario; a master selects another by swapping the ``.ssv`` sources.

Connections are made by name: every input of every component is fed by the output of the same
name of another component (interfaces.md: the same name for the same quantity on both ends).
"""
from __future__ import annotations

import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from fmpy import read_model_description

from orbit_plant.environment import Orbit

from .scenarios import SYSTEMS, System, scenarios

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
MASTER_ANNOTATION = "org.emff-fmi.master"
DEFAULT_SCENARIO = "maintenance"
for prefix, uri in NS.items():
    ET.register_namespace(prefix, uri)


def q(tag: str) -> str:
    prefix, name = tag.split(":")
    return f"{{{NS[prefix]}}}{name}"


def components_of(system: System) -> dict[str, str]:
    """Instance name → FMU model name, in Gauss-Seidel order (the plant, holding the state, last;
    the unloader first, so that the controller feeds forward the DC dipole that will act)."""
    names = {"unloader": "MomentumUnloader"} if system.unloader else {}
    names.update({"controller": system.controller, "allocator": "DipoleAllocator", "plant": "OrbitPlant"})
    return names


def connections(descriptions: dict) -> list[tuple[str, str, str, str]]:
    """(start element, start connector, end element, end connector) for every connected input."""
    outputs = {}
    for element, md in descriptions.items():
        for v in md.modelVariables:
            if v.causality == "output":
                outputs.setdefault(v.name, []).append(element)
    result = []
    for element, md in descriptions.items():
        for v in md.modelVariables:
            if v.causality != "input":
                continue
            sources = [s for s in outputs.get(v.name, []) if s != element]
            if len(sources) > 1:
                raise ValueError(f"input {element}.{v.name} has several sources: {sources}")
            if sources:
                result.append((sources[0], v.name, element, v.name))
    return result


TYPE_TAG = {"Real": "ssc:Real", "Integer": "ssc:Integer", "Boolean": "ssc:Boolean"}
KIND = {"input": "input", "output": "output", "parameter": "parameter"}


def _connectors(parent, md):
    connectors = ET.SubElement(parent, q("ssd:Connectors"))
    for v in md.modelVariables:
        if v.causality in KIND:
            c = ET.SubElement(connectors, q("ssd:Connector"), name=v.name, kind=KIND[v.causality])
            attrs = {"unit": v.unit} if v.type == "Real" and v.unit else {}
            ET.SubElement(c, q(TYPE_TAG[v.type]), attrs)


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


def system_structure(system: System, descriptions: dict, stop_time: float, step_size: float) -> bytes:
    root = ET.Element(q("ssd:SystemStructureDescription"), version="1.0", name=system.name,
                      description=system.title, generationTool="EMFF-FMI build.py")
    sys_el = ET.SubElement(root, q("ssd:System"), name=system.name, description=system.title)
    elements = ET.SubElement(sys_el, q("ssd:Elements"))
    for element, md in descriptions.items():
        comp = ET.SubElement(elements, q("ssd:Component"), name=element, type="application/x-fmu-sharedlibrary",
                             source=f"resources/{md.modelName}.fmu")
        _connectors(comp, md)
        bindings = ET.SubElement(comp, q("ssd:ParameterBindings"))
        ET.SubElement(bindings, q("ssd:ParameterBinding"), source=f"resources/{DEFAULT_SCENARIO}/{element}.ssv")
    conns = ET.SubElement(sys_el, q("ssd:Connections"))
    for a, ac, b, bc in connections(descriptions):
        ET.SubElement(conns, q("ssd:Connection"), startElement=a, startConnector=ac, endElement=b, endConnector=bc)
    ET.SubElement(root, q("ssd:DefaultExperiment"), startTime="0", stopTime=repr(stop_time))
    notes = ET.SubElement(root, q("ssd:Annotations"))
    note = ET.SubElement(notes, q("ssc:Annotation"), type=MASTER_ANNOTATION)
    ET.SubElement(note, "Master", stepSize=repr(step_size), order=" ".join(descriptions),
                  defaultScenario=DEFAULT_SCENARIO)
    ET.indent(root)
    return ET.tostring(root, xml_declaration=True, encoding="UTF-8")


def write_ssp(system: System, fmu_dir: Path, dest: Path) -> Path:
    """Write ``dest/<system.name>.ssp`` from the FMUs in ``fmu_dir``."""
    instances = components_of(system)
    descriptions = {element: read_model_description(str(fmu_dir / f"{model}.fmu"))
                    for element, model in instances.items()}
    cases = scenarios()
    period = Orbit().period
    default = cases[DEFAULT_SCENARIO]
    path = dest / f"{system.name}.ssp"
    dest.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("SystemStructure.ssd",
                         system_structure(system, descriptions, default.orbits * period, default.step_size))
        for model in sorted(set(instances.values())):
            archive.write(fmu_dir / f"{model}.fmu", f"resources/{model}.fmu")
        for case in cases.values():
            for element, md in descriptions.items():
                values = dict(case.parameters.get(element, {}))
                if element == "allocator":
                    values["objective"] = system.objective
                if element == "controller" and system.controller == "ConventionalController":
                    values.pop("L_d", None)
                archive.writestr(f"resources/{case.name}/{element}.ssv", parameter_set(case.name, md, values))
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
    return [write_ssp(system, fmu_dir, dest) for system in SYSTEMS]
