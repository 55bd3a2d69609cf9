"""SSP 1.0 archives of the systems of :mod:`emff_system.systems`, written from the built FMUs (so
names cannot drift) with the generic writer (:mod:`cosim.ssp.write`).

Each archive holds the system's components and connections expanded per element, the master's
step size, stepping order, shared parameters and the inputs meant to stay unconnected as its
annotation, and one parameter set per scenario of :func:`~emff_system.scenarios.scenarios` and
component. The SSD binds the default scenario. An SSP of a generated formation
(:class:`~emff_system.scenarios.FormationSpec`) carries it as the annotation
:data:`FORMATION_ANNOTATION`, from which :func:`scenarios_of` makes its scenarios again (the run's
titles, names and checks); the paper's SSPs carry none.
"""
from __future__ import annotations

from pathlib import Path

from fmpy import read_model_description

from cosim.errors import MasterError
from cosim.ssp.names import NS
from cosim.ssp.read import open_archive, read_structure
from cosim.ssp.write import MasterSettings, parameter_set, system_structure, write_archive
from modelbase.names import base_name, split_index

from .scenarios import DEFAULT_SCENARIO, FormationSpec, Scenario, formation_scenarios, scenarios
from .systems import SYSTEMS, System, with_frequencies

TOOL = "EMFF-FMI build.py"   # the SSDs' generationTool
# <ssc:Annotation type=FORMATION_ANNOTATION><Formation generator satellites [spacing] [seed] rwCount/>:
# the generated formation of the SSP's scenarios (spacing in m)
FORMATION_ANNOTATION = "org.emff-fmi.formation"
PAPER_ONLY = ("EmffUnloading",)   # systems whose scenarios are the paper's alone (the unloading case)


def connections(system: System, descriptions: dict) -> list[tuple[str, str, str, str]]:
    """(start element, start connector, end element, end connector) of every element of every
    connection, in the order of the targets' inputs; the system's open inputs must be inputs that
    no connection feeds."""
    sources = {tuple(target.split(".")): tuple(source.split(".")) for source, target in system.connections}
    outputs = {element: {v.name for v in md.modelVariables if v.causality == "output"}
               for element, md in descriptions.items()}
    used, result = set(), []
    for element, md in descriptions.items():
        for v in md.modelVariables:
            base, index = split_index(v.name)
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
    inputs = {(element, base_name(v.name)) for element, md in descriptions.items() for v in md.modelVariables
              if v.causality == "input"}
    wrong = [entry for entry in system.open_inputs if tuple(entry.split(".")) not in inputs - used]
    if wrong:
        raise ValueError(f"system {system.name}: open inputs that are no unconnected input: {wrong}")
    return result


def parameter_values(system: System, case: Scenario, element: str, md) -> dict:
    """The values of one component in one scenario: the scenario's formation parameters that the
    FMU declares, the system's values for the instance, the scenario's."""
    unshared = set(case.formation) - set(system.shared_parameters)
    if unshared:
        raise ValueError(f"scenario {case.name}: formation parameters {sorted(unshared)} are not shared "
                         f"parameters of system {system.name}")
    declared = {base_name(v.name) for v in md.modelVariables if v.causality == "parameter"}
    return {**{k: v for k, v in case.formation.items() if k in declared}, **system.parameters.get(element, {}),
            **case.values(element)}


def write_ssp(system: System, fmu_dir: Path, dest: Path, cases: dict[str, Scenario] | None = None,
              formation: FormationSpec | None = None) -> Path:
    """Write ``dest/<system.name>.ssp`` from the FMUs in ``fmu_dir`` with a parameter set per case of
    ``cases`` (default the scenarios of ``formation``, :func:`scenarios_for`; it must hold
    DEFAULT_SCENARIO), annotated with ``formation`` when given."""
    descriptions = {element: read_model_description(str(fmu_dir / f"{model}.fmu"))
                    for element, model in system.instances.items()}
    cases = scenarios_for(formation) if cases is None else cases
    default = cases[DEFAULT_SCENARIO]
    master = MasterSettings(step_size=default.step_size, order=system.order, default_scenario=DEFAULT_SCENARIO,
                            shared_parameters=system.shared_parameters, open_inputs=system.open_inputs)
    notes = () if formation is None else ((FORMATION_ANNOTATION, "Formation", formation_attributes(formation)),)
    ssd = system_structure(system.name, system.title, TOOL, descriptions, connections(system, descriptions),
                           default.stop_time, master, notes)
    fmus = {f"resources/{model}.fmu": fmu_dir / f"{model}.fmu" for model in sorted(set(system.instances.values()))}
    sets = {f"resources/{case.name}/{element}.ssv": parameter_set(case.name, md,
                                                                  parameter_values(system, case, element, md))
            for case in cases.values() for element, md in descriptions.items()}
    return write_archive(dest / f"{system.name}.ssp", ssd, fmus, sets)


def write_all(fmu_dir: Path, dest: Path, formation: FormationSpec | None = None, frequencies: int = 1) -> list[Path]:
    """Every system's SSP from the FMUs in ``fmu_dir``, built for ``frequencies`` AC frequencies
    (:func:`~emff_system.systems.with_frequencies`): for the paper's formation, or for ``formation``
    every system but :data:`PAPER_ONLY`'s."""
    return [write_ssp(with_frequencies(system, frequencies), fmu_dir, dest, formation=formation)
            for system in SYSTEMS.values() if formation is None or system.name not in PAPER_ONLY]


def scenarios_for(formation: FormationSpec | None) -> dict[str, Scenario]:
    """The paper's scenarios, or those of a generated formation."""
    return scenarios() if formation is None else formation_scenarios(formation)


def formation_attributes(formation: FormationSpec) -> dict[str, str]:
    """The :data:`FORMATION_ANNOTATION` element's attributes."""
    values = {"generator": formation.generator, "satellites": str(formation.satellites), "rwCount": str(formation.m)}
    if formation.spacing is not None:
        values["spacing"] = repr(float(formation.spacing))
    if formation.seed is not None:
        values["seed"] = str(formation.seed)
    return values


def formation_of(ssp: Path) -> FormationSpec | None:
    """The generated formation an SSP was written for (its :data:`FORMATION_ANNOTATION`), or None."""
    with open_archive(ssp) as archive:
        root = read_structure(ssp, archive)
    for note in root.findall("ssd:Annotations/ssc:Annotation", NS):
        if note.get("type") == FORMATION_ANNOTATION:
            if len(note) != 1 or note[0].tag != "Formation":
                raise MasterError(f"{ssp}: annotation {FORMATION_ANNOTATION} must hold one <Formation> element")
            a = note[0].attrib
            try:
                return FormationSpec(a["generator"], int(a["satellites"]),
                                     float(a["spacing"]) if "spacing" in a else None,
                                     int(a["seed"]) if "seed" in a else None, int(a["rwCount"]))
            except (KeyError, ValueError) as exc:
                raise MasterError(f"{ssp}: annotation {FORMATION_ANNOTATION}: unusable {exc}") from None
    return None


def scenarios_of(ssp: Path) -> dict[str, Scenario]:
    """The scenarios an SSP holds: those of its formation (:func:`formation_of`), else the paper's."""
    return scenarios_for(formation_of(ssp))
