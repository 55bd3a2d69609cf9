"""SSP 1.0 archives of the systems of :mod:`emff_system.systems`, written from the built FMUs (so
names cannot drift) with the generic writer (:mod:`cosim.ssp.write`).

Each archive holds the system's components and connections expanded per element, the master's
step size, stepping order, shared parameters and the inputs meant to stay unconnected as its
annotation, and one parameter set per scenario of :func:`~emff_system.scenarios.scenarios` and
component. The SSD binds the default scenario.
"""
from __future__ import annotations

from pathlib import Path

from fmpy import read_model_description

from cosim.ssp.write import MasterSettings, parameter_set, system_structure, write_archive
from modelbase.names import base_name, split_index

from .scenarios import DEFAULT_SCENARIO, Scenario, scenarios
from .systems import SYSTEMS, System, with_frequencies

TOOL = "EMFF-FMI build.py"   # the SSDs' generationTool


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


def write_ssp(system: System, fmu_dir: Path, dest: Path, cases: dict[str, Scenario] | None = None) -> Path:
    """Write ``dest/<system.name>.ssp`` from the FMUs in ``fmu_dir`` with a parameter set per case of
    ``cases`` (default the paper's :func:`~emff_system.scenarios.scenarios`; it must hold
    DEFAULT_SCENARIO)."""
    descriptions = {element: read_model_description(str(fmu_dir / f"{model}.fmu"))
                    for element, model in system.instances.items()}
    cases = scenarios() if cases is None else cases
    default = cases[DEFAULT_SCENARIO]
    master = MasterSettings(step_size=default.step_size, order=system.order, default_scenario=DEFAULT_SCENARIO,
                            shared_parameters=system.shared_parameters, open_inputs=system.open_inputs)
    ssd = system_structure(system.name, system.title, TOOL, descriptions, connections(system, descriptions),
                           default.stop_time, master)
    fmus = {f"resources/{model}.fmu": fmu_dir / f"{model}.fmu" for model in sorted(set(system.instances.values()))}
    sets = {f"resources/{case.name}/{element}.ssv": parameter_set(case.name, md,
                                                                  parameter_values(system, case, element, md))
            for case in cases.values() for element, md in descriptions.items()}
    return write_archive(dest / f"{system.name}.ssp", ssd, fmus, sets)


def write_all(fmu_dir: Path, dest: Path, frequencies: int = 1) -> list[Path]:
    """Every system's SSP from the FMUs in ``fmu_dir``, built for ``frequencies`` AC frequencies
    (:func:`~emff_system.systems.with_frequencies`)."""
    return [write_ssp(with_frequencies(system, frequencies), fmu_dir, dest) for system in SYSTEMS.values()]
