"""The controller contract: what an FMU in the role ``controller`` of the project's SSPs must have
and what it may have, generated from the variable tables of the project's FMUs so that it cannot
drift from them (docs/ControllerContract.md shows it).

* required inputs: the plant state :data:`~emff_fmus.formation.STATE` (r, v, sigma, omega, h);
* required outputs: the commands :data:`~emff_fmus.formation.COMMANDS` (f_cmd, tau_cmd, hdot_cmd);
* optional inputs: every other input of the project's controllers and every output of the
  components that feed a controller in :data:`~emff_system.systems.SYSTEMS` (plant, unloader);
* optional parameters: the union of the project's controllers' parameters.

Names, units, types and descriptions come from the model descriptions the project's FMU adapters
write (their :class:`~fmi_adapter.variables.VariableTable`, built in-process for the default
formation); array elements collapse as in the docs (``r[j,k]``, shape ``(n, 3)``, n satellites).
Components in other roles have no contract: everything the SSP connects or binds is required.
"""
from __future__ import annotations

import importlib
import io
import re
import zipfile
from dataclasses import dataclass, replace
from functools import cache, partial
from xml.etree import ElementTree as ET

from fmpy import read_model_description

from cosim.algorithm.contracts import Contract
from modelbase.names import base_name, element_names

from .systems import SYSTEMS
from .variable_rows import variable_rows

ROLE = "controller"
N = "n"   # the number of satellites in a shape


@dataclass(frozen=True)
class Term:
    """One variable (array) of the contract."""

    name: str                  # base name, e.g. "r"
    label: str                 # with its index names, e.g. "r[j,k]", "B_earth[k]", "rw_count"
    kind: str                  # "input", "output" or "parameter"
    required: bool
    type: str                  # Real, Integer, Boolean
    unit: str                  # "" for Integer and Boolean
    shape: tuple               # e.g. ("n", 3), (3,), () for a scalar
    description: str           # of element [j,k] ("position of satellite j, component k, frame I")
    models: tuple[str, ...]    # the project's controller FMUs that have it
    sources: tuple[str, ...] = ()   # inputs: the components that output it in the project's SSPs

    def elements(self, n: int) -> list[str]:
        """The structured names of every element for ``n`` satellites, in FMI order."""
        return element_names(self.name, [n if size == N else size for size in self.shape])


def _adapter(model: str) -> type:
    """The FMU adapter class of the project's model ``model``: class ``model`` of
    ``emff_fmus/<model in snake_case>_fmu.py`` (the convention of build.py)."""
    from emff_fmus import formation

    package = formation.__name__.rpartition(".")[0]   # emff_fmus, or its vendored name inside an FMU
    module = re.sub(r"(?<!^)(?=[A-Z])", "_", model).lower() + "_fmu"
    return getattr(importlib.import_module(f"{package}.{module}"), model)


@cache
def model_description(model: str):
    """The FMPy model description of the project's FMU ``model`` for the default formation, from
    its adapter's variable table (without building the FMU), and that formation's n."""
    slave = _adapter(model)(instance_name=model, resources=None)
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        archive.writestr("modelDescription.xml", ET.tostring(slave.to_xml(), xml_declaration=True, encoding="UTF-8"))
    return read_model_description(buffer), slave.n


def _terms(model: str, kinds: tuple[str, ...]) -> dict[str, Term]:
    md, n = model_description(model)
    terms = {}
    for row in variable_rows(md):
        if row.causality not in kinds:
            continue
        sizes = [int(size) for size in row.shape.split("×")] if row.shape else []
        shape = tuple(N if letter == "j" and size == n else size for letter, size in zip(row.letters, sizes))
        terms[row.base] = Term(row.base, row.name, row.causality, False, row.type, row.unit, shape, row.description,
                               (model,))
    return terms


def _merge(into: dict[str, Term], terms: dict[str, Term]) -> None:
    for name, term in terms.items():
        into[name] = replace(into[name], models=into[name].models + term.models) if name in into else term


@cache
def controller_contract() -> tuple[Term, ...]:
    """Every term of the controller contract: required inputs, required outputs, optional inputs,
    optional parameters (in the order of the project's model descriptions)."""
    from emff_fmus.formation import COMMANDS, STATE

    controllers = tuple(dict.fromkeys(s.instances[ROLE] for s in SYSTEMS.values() if ROLE in s.instances))
    feeders = tuple(dict.fromkeys((source.split(".")[0], s.instances[source.split(".")[0]]) for s in SYSTEMS.values()
                                  for source, target in s.connections
                                  if target.split(".")[0] == ROLE and source.split(".")[0] != ROLE))
    inputs, outputs, parameters = {}, {}, {}
    for model in controllers:
        _merge(inputs, _terms(model, ("input",)))
        _merge(outputs, _terms(model, ("output",)))
        _merge(parameters, _terms(model, ("parameter",)))
    for instance, model in feeders:
        for name, term in _terms(model, ("output",)).items():
            known = inputs.get(name, replace(term, kind="input", models=()))
            inputs[name] = replace(known, sources=tuple(dict.fromkeys(known.sources + (instance,))))
    missing = [name for name in STATE if name not in inputs] + [name for name in COMMANDS if name not in outputs]
    if missing:
        raise RuntimeError(f"the project's controllers lack the contract's {missing}")
    required = [replace(inputs[name], required=True) for name in required_inputs(ROLE)]
    required += [replace(outputs[name], required=True) for name in COMMANDS]
    optional = [term for name, term in inputs.items() if name not in STATE]
    return tuple(required + optional + list(parameters.values()))


def contract(role: str) -> dict[str, Term]:
    """The terms of ``role``'s contract by base name; {} for a role without one (all required)."""
    return {term.name: term for term in controller_contract()} if role == ROLE else {}


def required_inputs(role: str) -> tuple[str, ...]:
    """Base names of the inputs ``role``'s contract requires (the plant state for the controller),
    without building the contract's tables."""
    if role != ROLE:
        return ()
    from emff_fmus.formation import STATE
    return STATE


def is_optional(role: str, name: str) -> bool:
    """Whether the variable ``name`` (element or base name) is optional for a component in ``role``."""
    term = contract(role).get(base_name(name))
    return term is not None and not term.required


def role_contracts() -> dict[str, Contract]:
    """The contracts the master checks, by component name (a role is a component's name in the
    project's SSPs): the controller's. Its optional variables are looked up (and the contract's
    tables built) only when a controller lacks one."""
    return {ROLE: Contract(required_inputs=required_inputs(ROLE), optional=partial(is_optional, ROLE),
                           reference="the controller contract, docs/ControllerContract.md")}
