"""Reading an SSP 1.0 archive for the master: the SSD and the SSVs it binds (well-formed and valid
against the SSP 1.0 schema), the ``org.emff-fmi.master`` annotation, and each component's parameter
values for a scenario (``resources/<scenario>/<component>.ssv`` in place of the default
scenario's).

What the master cannot run is refused with one :class:`~cosim.errors.MasterError` line
naming the archive and the element: a file that is no zip, no ``SystemStructure.ssd``, bad XML,
schema errors, elements other than FMU components (sub-systems, signal dictionaries), duplicate
component names, a component ``source`` outside the archive (absolute, ``../``, a URI with a
scheme, a symbolic link), connections to unknown elements or connectors or with transformations,
parameter mappings and prefixes, a default experiment or annotation with unusable numbers.
Archive members are only ever written inside the extraction folder (an FMU's members:
:func:`extract`).
"""
from __future__ import annotations

import math
import posixpath
import re
import shutil
import stat
import zipfile
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import unquote
from xml.etree import ElementTree as ET

from ..errors import MasterError, one_line
from .names import MASTER_ANNOTATION, NS, SSD, q

FMU_TYPE = "application/x-fmu-sharedlibrary"   # SSP 1.0's default component type
SSV_TYPE = "application/x-ssp-parameter-set"   # the default type of a parameter binding
SCHEME = re.compile(r"[A-Za-z][A-Za-z0-9+.-]*:")
# what zipfile raises for a damaged, encrypted or oddly compressed member
UNREADABLE = (zipfile.BadZipFile, OSError, EOFError, RuntimeError, NotImplementedError)


@dataclass(frozen=True)
class Binding:
    """One parameter value an SSP binds."""

    name: str                 # variable name
    kind: str                 # the SSV's type: Real, Integer, Boolean, String, …
    value: object             # float, int, bool (str for the types the master does not set)
    file: str                 # the archive member it comes from (an SSV, or the SSD for inline values)
    unit: str | None = None   # a Real's, when the SSV gives one


@dataclass(frozen=True)
class Connector:
    """A connector the SSD declares for a component."""

    name: str                 # variable name
    kind: str                 # input, output, parameter, …
    type: str | None          # Real, Integer, Boolean, … (None if not given)
    unit: str | None


@dataclass(frozen=True)
class Component:
    name: str
    source: str               # the FMU's member name in the archive
    fmu: Path                 # the FMU file, extracted from the archive
    bindings: tuple[Binding, ...]
    connectors: tuple[Connector, ...]


@dataclass(frozen=True)
class Connection:
    source: str               # component name
    output: str               # variable name
    target: str
    input: str

    def __str__(self):
        return f"{self.source}.{self.output} -> {self.target}.{self.input}"


@dataclass(frozen=True)
class SspSystem:
    """What the master needs of an SSP; without the annotation: a 0.1 s step, the components'
    order, no shared parameters, no inputs declared open."""

    components: tuple[Component, ...]
    connections: tuple[Connection, ...]
    step_size: float                    # s
    order: tuple[str, ...]              # stepping order
    shared_parameters: tuple[str, ...]  # base names of the parameters the components must agree on
    open_inputs: tuple[str, ...]        # "component.base": inputs meant to stay unconnected
    scenario: str | None                # the one bound
    stop_time: float | None             # s, the default experiment's


# -- the archive -----------------------------------------------------------------------------

def open_archive(path: Path) -> zipfile.ZipFile:
    """The SSP ``path`` as an open zip archive."""
    if not path.is_file():
        raise MasterError(f"{path}: no such SSP file")
    try:
        return zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError) as exc:
        raise MasterError(f"{path}: not a readable SSP archive ({exc})") from None


def member_name(path: Path, reference: str, what: str) -> str:
    """The archive member a relative URI ``reference`` names (``what`` for the message): no
    scheme, not absolute, not leaving the archive."""
    if not reference:
        raise MasterError(f"{path}: {what} names no file")
    if SCHEME.match(reference) or reference.startswith(("/", "\\")):
        raise MasterError(f"{path}: {what} {reference!r} is not a path relative to the archive: the master "
                          f"loads files from inside the SSP only")
    name = posixpath.normpath(unquote(reference))
    if name == ".." or name.startswith("../") or "\\" in name:
        raise MasterError(f"{path}: {what} {reference!r} lies outside the archive: the master loads files "
                          f"from inside the SSP only")
    return name


def read_member(path: Path, archive: zipfile.ZipFile, name: str, what: str) -> bytes:
    """The bytes of member ``name`` (a regular file, not a symbolic link)."""
    try:
        info = archive.getinfo(name)
    except KeyError:
        raise MasterError(f"{path}: {what} {name} is not in the archive") from None
    if stat.S_ISLNK(info.external_attr >> 16):
        raise MasterError(f"{path}: {what} {name} is a symbolic link: the master loads files from inside "
                          f"the SSP only")
    try:
        return archive.read(info)
    except UNREADABLE as exc:
        raise MasterError(f"{path}: {what} {name} cannot be read ({one_line(exc)})") from None


def extract(label: str, archive: zipfile.ZipFile, dest: Path) -> None:
    """Write the members of ``archive`` (an FMU) into the folder ``dest``, refusing any member that
    would land outside it or is a symbolic link (``label`` starts the message)."""
    root = dest.resolve()
    infos = archive.infolist()
    for info in infos:
        parts = info.filename.replace("\\", "/").split("/")
        target = (root / info.filename).resolve()
        if (info.filename.startswith(("/", "\\")) or ".." in parts or ":" in parts[0]
                or not target.is_relative_to(root)):
            raise MasterError(f"{label}: member {info.filename!r} would be written outside the extraction folder")
        if stat.S_ISLNK(info.external_attr >> 16):
            raise MasterError(f"{label}: member {info.filename!r} is a symbolic link")
    for info in infos:
        target = root / info.filename
        if info.is_dir():
            target.mkdir(parents=True, exist_ok=True)
            continue
        target.parent.mkdir(parents=True, exist_ok=True)
        with archive.open(info) as source, open(target, "wb") as file:
            shutil.copyfileobj(source, file)


def parse(path: Path, name: str, data: bytes, schema: str) -> ET.Element:
    """Member ``name`` (bytes ``data``) of the SSP ``path``, well-formed and valid against the SSP 1.0
    ``schema`` (FMPy's copy)."""
    from lxml import etree
    from fmpy.ssp.ssd import validate_tree

    try:
        tree = etree.fromstring(data, etree.XMLParser(resolve_entities=False, no_network=True))
    except etree.XMLSyntaxError as exc:
        raise MasterError(f"{path}: {name} is not well-formed XML ({one_line(exc)})") from None
    if tree.getroottree().docinfo.doctype:
        raise MasterError(f"{path}: {name} has a document type declaration, which SSP files do not use")
    try:
        validate_tree(tree, schema)
    except Exception as exc:  # FMPy raises a plain Exception: a title line, then one line per problem
        problems = str(exc).splitlines()[1:] or [str(exc)]
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        first = one_line(problems[0])
        for prefix, uri in NS.items():
            first = first.replace(f"{{{uri}}}", f"{prefix}:")
        raise MasterError(f"{path}: {name} fails the SSP 1.0 schema: {first}{more}") from None
    return ET.fromstring(data)


def read_structure(path: Path, archive: zipfile.ZipFile) -> ET.Element:
    """The SSD of ``archive`` (the file ``path``), schema-valid, with FMU components of unique
    names and connections between their declared connectors."""
    root = parse(path, SSD, read_member(path, archive, SSD, "the system structure"), "SystemStructureDescription.xsd")
    system = root.find("ssd:System", NS)
    names: dict[str, set[str]] = {}
    for element in system.iterfind("ssd:Elements/*", NS):
        label = f"element {element.get('name')!r}"
        if element.tag != q("ssd:Component"):
            raise MasterError(f"{path}: {label} is a {element.tag.rpartition('}')[2]}: the master runs flat systems "
                              f"of FMU components only")
        if element.get("name") in names:
            raise MasterError(f"{path}: two components are named {element.get('name')!r}")
        if element.get("type", FMU_TYPE) != FMU_TYPE:
            raise MasterError(f"{path}: component {element.get('name')!r} has type {element.get('type')!r}: the "
                              f"master runs FMUs ({FMU_TYPE}) only")
        if element.get("implementation", "CoSimulation") not in ("CoSimulation", "any"):
            raise MasterError(f"{path}: component {element.get('name')!r} asks for implementation "
                              f"{element.get('implementation')}: the master runs co-simulation FMUs")
        names[element.get("name")] = {c.get("name") for c in element.iterfind("ssd:Connectors/ssd:Connector", NS)}
    for connection in system.iterfind("ssd:Connections/ssd:Connection", NS):
        ends = [(connection.get(f"{end}Element"), connection.get(f"{end}Connector")) for end in ("start", "end")]
        label = "connection " + " -> ".join(f"{element}.{connector}" if element else str(connector)
                                            for element, connector in ends)
        for element, connector in ends:
            if element is None:
                raise MasterError(f"{path}: {label} uses a connector of the system itself: the master connects "
                                  f"components only")
            if element not in names:
                raise MasterError(f"{path}: {label}: no component {element!r} (components: {', '.join(names)})")
            if connector not in names[element]:
                raise MasterError(f"{path}: {label}: component {element} declares no connector {connector!r}")
        for child in connection:
            if child.tag != q("ssc:Annotations"):
                raise MasterError(f"{path}: {label} has a {child.tag.rpartition('}')[2]}: the master passes "
                                  f"values unchanged only")
    return root


def scenario_names(files) -> list[str]:
    """The scenarios of an archive with the file names ``files``: the folders ``resources/<name>/``
    holding parameter sets (``.ssv``)."""
    return sorted({name.split("/")[1] for name in files
                   if name.startswith("resources/") and name.endswith(".ssv") and name.count("/") == 2})


# -- the system ------------------------------------------------------------------------------

def read_ssp(path: Path, scenario: str | None, folder: Path) -> SspSystem:
    """Read the archive ``path``, binding ``scenario`` (default: the SSD's), and extract the
    components' FMUs into ``folder``."""
    with open_archive(path) as archive:
        root = read_structure(path, archive)
        settings = _annotation(path, root)
        default = settings.get("defaultScenario")
        scenario = scenario or default
        valid = scenario_names(archive.namelist())
        if scenario is not None and default is not None and scenario not in valid:
            raise MasterError(f"{path}: scenario {scenario!r} has no parameter set in this SSP; valid scenarios: "
                              f"{', '.join(valid)}")
        components = []
        for element in root.iterfind("ssd:System/ssd:Elements/ssd:Component", NS):
            name = element.get("name")
            what = f"component {name}: FMU"
            source = member_name(path, element.get("source"), what)
            fmu = folder / source   # inside: member_name leaves no leading / or ..
            data = read_member(path, archive, source, what)
            try:
                fmu.parent.mkdir(parents=True, exist_ok=True)
                fmu.write_bytes(data)
            except OSError as exc:
                raise MasterError(f"{path}: {what} {source} cannot be extracted ({one_line(exc)})") from None
            components.append(Component(name, source, fmu,
                                        _bindings(path, archive, element, scenario, default),
                                        tuple(map(_connector, element.iterfind("ssd:Connectors/ssd:Connector", NS)))))
    names = [c.name for c in components]
    if not names:
        raise MasterError(f"{path}: the system has no components")
    order = tuple(settings.get("order", "").split()) or tuple(names)
    check_order(order, names, f"{path}: annotation {MASTER_ANNOTATION}: order")
    return SspSystem(
        components=tuple(components),
        connections=tuple(Connection(c.get("startElement"), c.get("startConnector"), c.get("endElement"),
                                     c.get("endConnector"))
                          for c in root.iterfind("ssd:System/ssd:Connections/ssd:Connection", NS)),
        step_size=_number(path, settings, "stepSize", f"annotation {MASTER_ANNOTATION}", 0.1, positive=True),
        order=order,
        shared_parameters=tuple(settings.get("sharedParameters", "").split()),
        open_inputs=_open_inputs(path, settings, names),
        scenario=scenario,
        stop_time=_stop_time(path, root))


def check_order(order, names, what: str) -> None:
    """A stepping ``order`` names each component of ``names`` once (``what`` starts the message)."""
    unknown = [name for name in order if name not in names]
    twice = sorted({name for name in order if list(order).count(name) > 1})
    missing = [name for name in names if name not in order]
    if unknown or twice or missing:
        problems = ([f"names no component {', '.join(map(repr, unknown))}"] * bool(unknown)
                    + [f"names {', '.join(twice)} more than once"] * bool(twice)
                    + [f"leaves out {', '.join(missing)}"] * bool(missing))
        raise MasterError(f"{what} {' '.join(order)!r} " + " and ".join(problems)
                          + f" (the components: {', '.join(names)})")


def _open_inputs(path: Path, settings: dict, names: list[str]) -> tuple[str, ...]:
    """The annotation's ``openInputs``: ``component.input`` (an array's base name or one element)
    of the components ``names``."""
    found = tuple(settings.get("openInputs", "").split())
    wrong = [entry for entry in found if entry.partition(".")[0] not in names or not entry.partition(".")[2]]
    if wrong:
        raise MasterError(f"{path}: annotation {MASTER_ANNOTATION}: openInputs names {', '.join(map(repr, wrong))}, "
                          f"not component.input of a component ({', '.join(names)})")
    return found


def _annotation(path: Path, root: ET.Element) -> dict:
    for note in root.findall("ssd:Annotations/ssc:Annotation", NS):
        if note.get("type") == MASTER_ANNOTATION:
            if len(note) != 1 or note[0].tag != "Master":
                raise MasterError(f"{path}: annotation {MASTER_ANNOTATION} must hold one <Master> element")
            return dict(note[0].attrib)
    return {}


def _number(path: Path, attributes, name: str, where: str, default: float | None, positive=False) -> float | None:
    """Attribute ``name`` as a finite number (> 0 if ``positive``), ``default`` when absent."""
    text = attributes.get(name)
    if text is None:
        return default
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value) or (positive and value <= 0.0):
        raise MasterError(f"{path}: {where}: {name} = {text!r} is not a finite{' positive' * positive} number")
    return value


def _stop_time(path: Path, root: ET.Element) -> float | None:
    """The default experiment's stop time (s), after its start time."""
    experiment = root.find("ssd:DefaultExperiment", NS)
    if experiment is None:
        return None
    start = _number(path, experiment.attrib, "startTime", "DefaultExperiment", 0.0)
    stop = _number(path, experiment.attrib, "stopTime", "DefaultExperiment", None)
    if stop is not None and stop <= start:
        raise MasterError(f"{path}: DefaultExperiment: stopTime = {stop:g} s is not after startTime = {start:g} s")
    return stop


def _bindings(path: Path, archive: zipfile.ZipFile, element: ET.Element, scenario: str | None,
              default: str | None) -> tuple[Binding, ...]:
    """The parameter values bound to component ``element`` (SSV files and inline values), with the
    scenario's parameter sets in place of the default scenario's."""
    name = element.get("name")
    found = []
    for binding in element.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NS):
        what = f"component {name}: parameter binding"
        if binding.get("prefix"):
            raise MasterError(f"{path}: {what} has prefix {binding.get('prefix')!r}: the master binds names as "
                              f"they are only")
        if binding.get("type", SSV_TYPE) != SSV_TYPE:
            raise MasterError(f"{path}: {what} has type {binding.get('type')!r}: the master reads {SSV_TYPE} only")
        if binding.find("ssd:ParameterMapping", NS) is not None:
            raise MasterError(f"{path}: {what} has a ParameterMapping: the master binds names as they are only")
        sets = [(SSD, values) for values in binding.iterfind("ssd:ParameterValues/ssv:ParameterSet", NS)]
        if binding.get("source"):
            source = member_name(path, binding.get("source"), what)
            bound = source
            if scenario and default:
                source = source.replace(f"resources/{default}/", f"resources/{scenario}/")
            if source != bound and source not in archive.namelist():
                raise MasterError(f"{path}: scenario {scenario!r} has no parameter set {source}")
            data = read_member(path, archive, source, what)
            sets.append((source, parse(path, source, data, "SystemStructureParameterValues.xsd")))
        for file, parameter_set in sets:
            for p in parameter_set.iterfind("ssv:Parameters/ssv:Parameter", NS):
                found.append(_binding(p, file))
    return tuple(found)


def _connector(element: ET.Element) -> Connector:
    kind = next((child for child in element if child.tag.startswith(f"{{{NS['ssc']}}}")), None)
    return Connector(element.get("name"), element.get("kind"), None if kind is None else kind.tag.rpartition("}")[2],
                     None if kind is None else kind.get("unit"))


def _binding(parameter: ET.Element, file: str) -> Binding:
    """One schema-valid ``<ssv:Parameter>``; its value as a Python value of its SSV type."""
    value = parameter[0]
    kind = value.tag.rpartition("}")[2]
    text = value.get("value")
    converted = {"Real": float, "Integer": int, "Boolean": lambda t: t in ("true", "1")}.get(kind, str)(text)
    return Binding(parameter.get("name"), kind, converted, file, value.get("unit"))
