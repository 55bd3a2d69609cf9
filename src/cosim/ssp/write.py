"""Writing SSP 1.0 archives for the master: the SSD (components, connectors, connections per
element, default experiment and the master's annotation, :class:`MasterSettings`), the SSV
parameter sets, the archive itself, and FMPy's schema validation of what was written.

An archive holds ``SystemStructure.ssd``, the FMUs as ``resources/<model name>.fmu`` and one
parameter set per scenario and component, ``resources/<scenario>/<component>.ssv``; the SSD binds
the default scenario's and a master selects another by swapping the ``.ssv`` sources
(:mod:`cosim.ssp.read`).
"""
from __future__ import annotations

import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

from .names import MASTER_ANNOTATION, NS, SSD, q

for prefix, uri in NS.items():
    ET.register_namespace(prefix, uri)

TYPE_TAG = {"Real": "ssc:Real", "Integer": "ssc:Integer", "Boolean": "ssc:Boolean", "String": "ssc:String"}
KIND = ("input", "output", "parameter")


@dataclass(frozen=True)
class MasterSettings:
    """The master's annotation of an SSD (see :data:`~cosim.ssp.names.MASTER_ANNOTATION`)."""

    step_size: float                        # s, the communication step
    order: tuple[str, ...]                  # Gauss-Seidel stepping order
    default_scenario: str                   # the scenario whose parameter sets the SSD binds
    shared_parameters: tuple[str, ...] = ()   # base names the components must agree on
    open_inputs: tuple[str, ...] = ()         # "component.base": inputs meant to stay unconnected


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
        text = (str(bool(value)).lower() if kind == "Boolean" else str(int(value)) if kind == "Integer"
                else repr(float(value)))
        ET.SubElement(p, q(f"ssv:{kind}"), value=text)
    return ET.tostring(root, xml_declaration=True, encoding="UTF-8")


def system_structure(name: str, title: str, tool: str, descriptions: dict, connections: list[tuple[str, str, str, str]],
                     stop_time: float, master: MasterSettings,
                     notes: tuple[tuple[str, str, dict[str, str]], ...] = ()) -> bytes:
    """The SSD of system ``name``: one component per element of ``descriptions`` (element → FMPy
    model description) running ``resources/<model name>.fmu`` and binding the default scenario's
    parameter set, the ``connections`` (start element, start connector, end element, end
    connector), a default experiment to ``stop_time`` (s), the master's annotation and one more
    annotation per entry of ``notes``: (annotation type, element tag, the element's attributes)."""
    root = ET.Element(q("ssd:SystemStructureDescription"), version="1.0", name=name,
                      description=title, generationTool=tool)
    sys_el = ET.SubElement(root, q("ssd:System"), name=name, description=title)
    elements = ET.SubElement(sys_el, q("ssd:Elements"))
    for element, md in descriptions.items():
        comp = ET.SubElement(elements, q("ssd:Component"), name=element, type="application/x-fmu-sharedlibrary",
                             source=f"resources/{md.modelName}.fmu")
        comp.append(connectors(md))
        bindings = ET.SubElement(comp, q("ssd:ParameterBindings"))
        ET.SubElement(bindings, q("ssd:ParameterBinding"), source=f"resources/{master.default_scenario}/{element}.ssv")
    conns = ET.SubElement(sys_el, q("ssd:Connections"))
    for a, ac, b, bc in connections:
        ET.SubElement(conns, q("ssd:Connection"), startElement=a, startConnector=ac, endElement=b, endConnector=bc)
    ET.SubElement(root, q("ssd:DefaultExperiment"), startTime="0", stopTime=repr(stop_time))
    annotations = ET.SubElement(root, q("ssd:Annotations"))
    note = ET.SubElement(annotations, q("ssc:Annotation"), type=MASTER_ANNOTATION)
    attributes = {"stepSize": repr(master.step_size), "order": " ".join(master.order),
                  "defaultScenario": master.default_scenario, "sharedParameters": " ".join(master.shared_parameters)}
    if master.open_inputs:
        attributes["openInputs"] = " ".join(master.open_inputs)
    ET.SubElement(note, "Master", attributes)
    for kind, tag, values in notes:
        ET.SubElement(ET.SubElement(annotations, q("ssc:Annotation"), type=kind), tag, values)
    ET.indent(root)
    return ET.tostring(root, xml_declaration=True, encoding="UTF-8")


def write_archive(path: Path, ssd: bytes, fmus: dict[str, Path], members: dict[str, bytes]) -> Path:
    """Write the SSP ``path``: the SSD ``ssd``, the FMU files ``fmus`` (member name → file) and
    ``members`` (member name → bytes), replaced whole, never left half-written."""
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(path.name + ".partial")
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr(SSD, ssd)
        for member, file in fmus.items():
            archive.write(file, member)
        for member, data in members.items():
            archive.writestr(member, data)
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
