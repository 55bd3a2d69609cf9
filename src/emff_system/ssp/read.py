"""Reading an SSP 1.0 archive for the master: FMPy's ``read_ssd`` (schema-validated), the
``org.emff-fmi.master`` annotation, and each component's parameter values for a scenario
(``resources/<scenario>/<component>.ssv`` in place of the default scenario's)."""
from __future__ import annotations

import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

from fmpy.ssp.ssd import read_ssd, read_ssv

from ..errors import MasterError
from .names import MASTER_ANNOTATION, NS, SSD


@dataclass(frozen=True)
class Component:
    name: str
    fmu: Path                 # the FMU file, extracted from the archive
    parameters: dict          # bound parameter values by variable name


@dataclass(frozen=True)
class Connection:
    source: str               # component name
    output: str               # variable name
    target: str
    input: str


@dataclass(frozen=True)
class SspSystem:
    """What the master needs of an SSP; without the annotation: a 0.1 s step, the components'
    order, no shared parameters."""

    components: tuple[Component, ...]
    connections: tuple[Connection, ...]
    step_size: float                    # s
    order: tuple[str, ...]              # stepping order
    shared_parameters: tuple[str, ...]  # base names of the parameters the components must agree on
    scenario: str | None                # the one bound
    stop_time: float | None             # s, the default experiment's


def _annotation(root) -> dict:
    for note in root.findall("ssd:Annotations/ssc:Annotation", NS):
        if note.get("type") == MASTER_ANNOTATION and len(note):
            return dict(note[0].attrib)
    return {}


def read_ssp(path: Path, scenario: str | None, folder: Path) -> SspSystem:
    """Extract the archive ``path`` into ``folder`` and read it, binding ``scenario`` (default:
    the SSD's)."""
    if not path.is_file():
        raise MasterError(f"{path}: no such SSP file")
    try:
        ssd = read_ssd(str(path))
        with zipfile.ZipFile(path) as archive:
            root = ET.fromstring(archive.read(SSD))
            names = archive.namelist()
            archive.extractall(folder)
    except (zipfile.BadZipFile, KeyError, ET.ParseError) as exc:
        raise MasterError(f"{path}: not a readable SSP archive ({exc})") from None
    except Exception as exc:  # fmpy's schema validation raises a plain Exception
        raise MasterError(f"{path}: {exc}") from None
    settings = _annotation(root)
    default = settings.get("defaultScenario")
    scenario = scenario or default
    valid = scenario_names(names)
    if scenario is not None and default is not None and scenario not in valid:
        raise MasterError(f"{path}: scenario {scenario!r} has no parameter set in this SSP; valid scenarios: "
                          f"{', '.join(valid)}")
    components = []
    for element in ssd.system.elements:
        fmu = folder / element.source
        if not fmu.is_file():
            raise MasterError(f"{path}: component {element.name} refers to missing {element.source}")
        components.append(Component(element.name, fmu, _bound_parameters(element, path, folder, scenario, default)))
    experiment = root.find("ssd:DefaultExperiment", NS)
    return SspSystem(
        components=tuple(components),
        connections=tuple(Connection(c.startElement, c.startConnector, c.endElement, c.endConnector)
                          for c in ssd.system.connections),
        step_size=float(settings.get("stepSize", 0.1)),
        order=tuple(settings.get("order", "").split()) or tuple(c.name for c in components),
        shared_parameters=tuple(settings.get("sharedParameters", "").split()),
        scenario=scenario,
        stop_time=float(experiment.get("stopTime")) if experiment is not None and experiment.get("stopTime") else None)


def scenario_names(files) -> list[str]:
    """The scenarios of an archive with the file names ``files``: the folders ``resources/<name>/``
    holding parameter sets (``.ssv``)."""
    return sorted({name.split("/")[1] for name in files
                   if name.startswith("resources/") and name.endswith(".ssv") and name.count("/") == 2})


def _bound_parameters(element, path: Path, folder: Path, scenario: str | None, default: str | None) -> dict:
    values = {}
    for binding in element.parameterBindings:
        source = binding.source
        if source and scenario and default:
            source = source.replace(f"resources/{default}/", f"resources/{scenario}/")
        if source:
            if not (folder / source).is_file():
                raise MasterError(f"{path}: scenario {scenario!r} has no parameter set {source}")
            sets = [read_ssv(str(folder / source))]
        else:
            sets = binding.parameterValues
        for parameter_set in sets:
            for p in parameter_set.parameters:
                values[p.name] = p.value
    return values
