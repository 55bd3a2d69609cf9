"""``python -m emff_system swap SSP COMPONENT=FMU [COMPONENT=FMU …] -o OUT.ssp``: an SSP with other
FMUs in some of its components, checked and rewritten the way the project's SSP writer
(:mod:`cosim.ssp.write`) would have written it.

For each replacement the new FMU is checked against the component's role: the controller contract
(:mod:`emff_system.contract`: required variables present, every contract variable it has with the
contract's causality, unit where it declares one, and the formation's number of satellites) or,
for the other roles, everything the SSP connects or binds there. Then the FMU goes into the
archive as ``resources/<its file name, made unique>`` and the SSD and SSVs are rewritten: the
component's ``source`` and connectors; its connections, dropping those to optional variables it
lacks and adding one for each of its inputs that exactly one other component outputs under the
same name; each scenario's parameter set, dropping the parameters it does not declare and typing
the values after its variables. The result must pass the SSP schema and load in the master.
"""
from __future__ import annotations

import contextlib
import shutil
import sys
import tempfile
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from fmpy import read_model_description

from cosim.algorithm.master import Master
from cosim.errors import MasterError
from cosim.fmi.instance import typed
from cosim.ssp.names import NS, SSD, q
from cosim.ssp.read import member_name, open_archive, parse, read_member, read_structure, scenario_names
from cosim.ssp.write import connectors, parameter_set, validate_ssp
from modelbase.names import base_name, parse_name, span

from .contract import contract, role_contracts


def _model_description(fmu: Path):
    if not fmu.is_file():
        raise MasterError(f"{fmu}: no such FMU")
    try:
        return read_model_description(str(fmu))
    except Exception as exc:   # FMPy raises plain Exceptions (schema, zip)
        raise MasterError(f"{fmu}: not a valid FMI 2.0 FMU ({' '.join(str(exc).split())}); if it was made with "
                          f"pythonfmu, python -m emff_system complete {fmu} adds what it lacks") from None


def _grouped(names: list[str]) -> list[str]:
    """Element names grouped by base name, each group as a :func:`~modelbase.names.span`."""
    groups: dict[str, list[str]] = {}
    for name in names:
        groups.setdefault(base_name(name), []).append(name)
    return [span(group) for group in groups.values()]


def satellites(root: ET.Element) -> int | None:
    """The formation's number of satellites: the largest j of a connector ``r[j,k]`` in the SSD."""
    found = [index[0] for c in root.iterfind(".//ssd:Connector", NS)
             for base, index in [parse_name(c.get("name"))] if base == "r" and len(index) == 2]
    return max(found) if found else None


def contract_problems(role: str, md, n: int | None, needed: dict[str, str]) -> list[str]:
    """What keeps an FMU (FMPy model description ``md``) from the component in ``role`` of a
    formation of ``n`` satellites; ``needed``: variable → causality the SSP connects or binds
    there (all required for a role without a contract)."""
    variables = {v.name: v for v in md.modelVariables}
    problems, sizes = [], {}
    terms = contract(role)
    for term in terms.values():
        present = [name for name in variables if base_name(name) == term.name]
        if not present:
            if term.required:
                problems.append(f"no {term.kind} {span(term.elements(n or 1))} ({term.unit or term.type}): "
                                f"required by the controller contract")
            continue
        if n is not None and sorted(present) != sorted(term.elements(n)):
            sizes[span(present)] = f"{term.label} for {n} satellites is {span(term.elements(n))}"
        wrong = [name for name in present if variables[name].causality != term.kind]
        if wrong:
            problems.append(f"{span(wrong)} is {variables[wrong[0]].causality}, the contract needs {term.kind}")
        units = [name for name in present if variables[name].unit and variables[name].unit != term.unit]
        if units:
            problems.append(f"{span(units)} has unit {variables[units[0]].unit!r}, the contract needs {term.unit!r}")
        if term.kind != "parameter" and any(variables[name].type != term.type for name in present):
            problems.append(f"{term.label} is {variables[present[0]].type}, the contract needs {term.type}")
    if sizes:
        problems.insert(0, f"sized for another formation than the SSP's {n} satellites: has "
                        + ", ".join(sizes) + f" ({next(iter(sizes.values()))}, …)")
    if not terms:
        missing = [name for name in needed if name not in variables]
        wrong = [name for name in needed if name in variables and variables[name].causality != needed[name]]
        problems += [f"no {needed[group.split('..')[0]]} {group}" for group in _grouped(missing)]
        problems += [f"{group} is {variables[group.split('..')[0]].causality}, the SSP needs "
                     f"{needed[group.split('..')[0]]}" for group in _grouped(wrong)]
    return problems


def _typed(value: str, old: str, new: str):
    """The SSV value ``value`` of type ``old`` as a value of type ``new`` (:func:`~cosim.fmi.instance.typed`,
    the master's rule), or None if that would change it."""
    try:
        return typed(new, (value == "true") if old == "Boolean" else float(value))
    except ValueError:
        return None


class _Archive:
    """An SSP's files in memory, with its parsed SSD."""

    def __init__(self, path: Path):
        self.path = path
        with open_archive(path) as archive:
            self.root = read_structure(path, archive)
            self.files = {name: read_member(path, archive, name, "member") for name in archive.namelist()}
        self.components = {c.get("name"): c for c in self.root.iterfind("ssd:System/ssd:Elements/ssd:Component", NS)}
        system = self.root.find("ssd:System", NS)
        self.connections = system.find("ssd:Connections", NS)
        if self.connections is None:
            self.connections = ET.SubElement(system, q("ssd:Connections"))
        self.scenarios = scenario_names(self.files)
        for name, component in self.components.items():   # what the master would refuse, refused on reading
            source = member_name(path, component.get("source"), f"component {name}: FMU")
            if source not in self.files:
                raise MasterError(f"{path}: component {name}: FMU {source} is not in the archive")
            for ssv in self.parameter_sets(component):
                self.parameter_root(ssv)

    def parameter_sets(self, component: ET.Element) -> list[str]:
        """The archive's SSV files of ``component`` in every scenario."""
        found = []
        for binding in component.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            source = binding.get("source")
            if not source:
                continue
            folder, _, file = source.rpartition("/")
            candidates = [source] + [f"resources/{s}/{file}" for s in self.scenarios if folder.startswith("resources/")]
            found += [c for c in dict.fromkeys(candidates) if c in self.files and c not in found]
        return found

    def bound(self, component: ET.Element) -> dict[str, tuple[str, str]]:
        """Parameter name → (type, value text) over every scenario's set of ``component``."""
        values = {}
        for source in self.parameter_sets(component):
            for p in self.parameter_root(source).iterfind("ssv:Parameters/ssv:Parameter", NS):
                kind = next(iter(p))
                values[p.get("name")] = (kind.tag.split("}")[1], kind.get("value"))
        return values

    def parameter_root(self, source: str) -> ET.Element:
        """The parsed SSV ``source``, schema-valid."""
        return parse(self.path, source, self.files[source], "SystemStructureParameterValues.xsd")

    def needed(self, name: str) -> dict[str, str]:
        """Variable → causality of what the SSP connects or binds at component ``name``."""
        needed = {}
        for c in self.connections.iterfind("ssd:Connection", NS):
            if c.get("endElement") == name:
                needed[c.get("endConnector")] = "input"
            if c.get("startElement") == name:
                needed[c.get("startConnector")] = "output"
        return {**needed, **{p: "parameter" for p in self.bound(self.components[name])}}


def _unique(name: str, taken: set[str]) -> str:
    stem, suffix, i = Path(name).stem, Path(name).suffix, 1
    candidate = f"resources/{name}"
    while candidate in taken:
        i += 1
        candidate = f"resources/{stem}_{i}{suffix}"
    return candidate


def _replace(archive: _Archive, name: str, fmu: Path, md, notes: list[str]) -> None:
    """Put ``fmu`` (model description ``md``) into component ``name``; info lines into ``notes``."""
    component = archive.components[name]
    others = {c.get("source") for key, c in archive.components.items() if key != name}
    if component.get("source") not in others:
        archive.files.pop(component.get("source"), None)
    source = _unique(fmu.name, set(archive.files))
    archive.files[source] = fmu.read_bytes()
    component.set("source", source)
    old = component.find("ssd:Connectors", NS)
    position = list(component).index(old) if old is not None else 0
    if old is not None:
        component.remove(old)
    component.insert(position, connectors(md))
    who = f"{name} ({md.modelName})"
    notes += _rewire(archive, name, md, who)
    notes += _rewrite_parameter_sets(archive, name, fmu, md, who)


def _rewire(archive: _Archive, name: str, md, who: str) -> list[str]:
    """Drop the connections of component ``name`` to variables ``md`` lacks; connect each of its
    unconnected Real inputs that exactly one other component outputs under the same name."""
    variables = {v.name for v in md.modelVariables}
    dropped: dict[tuple[str, str], list[str]] = {}   # (kind, direction, other component) -> variables
    connected = set()
    for c in list(archive.connections):
        for element, connector, other, how in (("endElement", "endConnector", "startElement", "input from"),
                                               ("startElement", "startConnector", "endElement", "output to")):
            if c.get(element) == name and c.get(connector) not in variables:
                archive.connections.remove(c)
                dropped.setdefault((how, c.get(other)), []).append(c.get(connector))
                break
        else:
            if c.get("endElement") == name:
                connected.add(c.get("endConnector"))
    notes = [f"{who} has no {how.split()[0]} {group}: its connection {how.split()[1]} {other} dropped"
             for (how, other), names in dropped.items() for group in _grouped(names)]
    outputs: dict[str, list[str]] = {}
    for key, c in archive.components.items():
        if key != name:
            for connector in c.iterfind("ssd:Connectors/ssd:Connector[@kind='output']", NS):
                outputs.setdefault(connector.get("name"), []).append(key)
    added: dict[tuple[str, ...], list[str]] = {}       # source components -> inputs
    for v in md.modelVariables:
        if v.causality == "input" and v.type == "Real" and v.name not in connected and v.name in outputs:
            sources = tuple(outputs[v.name])
            if len(sources) == 1:
                ET.SubElement(archive.connections, q("ssd:Connection"), startElement=sources[0],
                              startConnector=v.name, endElement=name, endConnector=v.name)
            added.setdefault(sources, []).append(v.name)
    for sources, names in added.items():
        notes += [f"{who} input {group}: " + (f"connected from {sources[0]}" if len(sources) == 1 else
                                               f"not connected, output by {' and '.join(sources)}")
                  for group in _grouped(names)]
    return notes


def _rewrite_parameter_sets(archive: _Archive, name: str, fmu: Path, md, who: str) -> list[str]:
    """Every scenario's parameter set of component ``name``, without the parameters ``md`` does not
    declare and with the values typed after its variables."""
    variables = {v.name: v for v in md.modelVariables}
    unset: dict[str, list[str]] = {}   # parameter -> the sets it was dropped from
    for path in archive.parameter_sets(archive.components[name]):
        parameter_root = archive.parameter_root(path)
        values = {}
        for p in parameter_root.iterfind("ssv:Parameters/ssv:Parameter", NS):
            key, kind = p.get("name"), next(iter(p))
            v = variables.get(key)
            if v is None or v.causality != "parameter":
                unset.setdefault(key, []).append(path)
                continue
            old_type = kind.tag.split("}")[1]
            values[key] = _typed(kind.get("value"), old_type, v.type)
            if values[key] is None:
                raise MasterError(f"{name}.{key} = {kind.get('value')} ({old_type}) in {path} cannot become a "
                                  f"{v.type}, its type in {fmu.name}")
        archive.files[path] = parameter_set(parameter_root.get("name"), md, values)
    return [f"{who} has no parameter {group}: dropped from {len(unset[group.split('..')[0]])} scenario "
            f"parameter set(s)" for group in _grouped(list(unset))]


def _objective_note(archive: _Archive, replacements: dict[str, object]) -> list[str]:
    """A hint when a new controller reads tau_em (it leaves the EM torque to its wheels, as the
    conventional law does) but the allocator minimises the dipole norm."""
    notes = []
    for name, md in replacements.items():
        if not contract(name) or not any(base_name(v.name) == "tau_em" and v.causality == "input"
                                         for v in md.modelVariables):
            continue
        for key, component in archive.components.items():
            objective = archive.bound(component).get("objective")
            if objective is not None and objective[1] != "1":
                notes.append(f"{name} ({md.modelName}) reads tau_em, as a law that leaves the EM torque to the "
                             f"wheels does: such a law usually wants {key}.objective = 1 (minimum generated "
                             f"torque); this SSP keeps objective = {objective[1]}")
    return notes


def swap_ssp(ssp: Path, replacements: dict[str, Path], out: Path) -> list[str]:
    """Write ``out``: ``ssp`` with component → FMU ``replacements`` (see the module docstring).
    Prints each info line to stderr and returns them; raises :class:`MasterError` naming the
    component, variable and file of what does not fit."""
    ssp, out = Path(ssp), Path(out)
    archive = _Archive(ssp)
    unknown = [name for name in replacements if name not in archive.components]
    if unknown:
        raise MasterError(f"{ssp}: no component {', '.join(map(repr, unknown))}; its components are "
                          f"{', '.join(archive.components)}")
    n = satellites(archive.root)
    descriptions = {name: _model_description(Path(fmu)) for name, fmu in replacements.items()}
    for name, md in descriptions.items():
        problems = contract_problems(name, md, n, archive.needed(name))
        if problems:
            raise MasterError(f"{replacements[name]} cannot be component {name} of {ssp.name}: " + "; ".join(problems))
    notes: list[str] = []
    for name, fmu in replacements.items():
        _replace(archive, name, Path(fmu), descriptions[name], notes)
    notes += _objective_note(archive, descriptions)
    ET.indent(archive.root)
    archive.files[SSD] = ET.tostring(archive.root, xml_declaration=True, encoding="UTF-8")
    with tempfile.TemporaryDirectory(prefix="emff_swap_") as tmp:
        partial = Path(tmp) / out.name
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as target:
            for file, data in archive.files.items():
                target.writestr(file, data)
        _validate(partial, out)
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.move(partial, out)
    for note in notes:
        print(f"info: {note}", file=sys.stderr)
    return notes


def _validate(path: Path, name: Path) -> None:
    """The swapped SSP ``path`` (to be ``name``) passes the SSP schema and loads in the master."""
    problems = validate_ssp(path)
    if problems:
        raise MasterError(f"{name}: the swapped SSP fails the SSP 1.0 schema: " + "; ".join(problems))
    Master(path, contracts=role_contracts()).close()


@contextlib.contextmanager
def replaced(ssp: Path, replacements: dict[str, Path]):
    """A temporary copy of ``ssp`` with ``replacements`` (:func:`swap_ssp`), removed afterwards;
    yields its path, ``<ssp stem>+<FMU stem>….ssp`` (results named after it say what ran).
    Without replacements, ``ssp`` itself."""
    if not replacements:
        yield Path(ssp)
        return
    with tempfile.TemporaryDirectory(prefix="emff_replaced_") as tmp:
        out = Path(tmp) / (Path(ssp).stem + "".join(f"+{Path(fmu).stem}" for fmu in replacements.values()) + ".ssp")
        swap_ssp(ssp, replacements, out)
        yield out
