"""The master's checks of a loaded system before anything runs, each problem one
:class:`~cosim.errors.MasterError` line naming the archive and the element.

Against the FMUs: the SSD's connectors, the connections (output → input, same type, same unit where
both ends give one, each input fed once) and the bound values (parameters only, of their type and
unit). A variable a component lacks is an error unless its role's contract
(:class:`~cosim.algorithm.contracts.Contract`) marks it optional: then it is skipped with an info
line. An unconnected input keeps its start value: silently if the SSP declares it open (its
annotation's ``openInputs``: the array or the element), with a warning line otherwise, and an
error if the contract requires it. Before the first step the components must agree on the shared
parameters, each value finite.
"""
from __future__ import annotations

import math
from pathlib import Path

from modelbase.names import base_name, runs, span

from ..errors import MasterError
from ..fmi.instance import Instance, unit
from ..ssp.read import Binding, Component, Connection
from .contracts import Contract


def _a(word: str) -> str:
    """``word`` with its indefinite article ("an output", "a Real")."""
    return f"{'an' if word[:1].lower() in 'aeiou' else 'a'} {word}"


def _first(ssp: Path, problems: list[str]) -> None:
    """Raise the first of ``problems`` (counting the others), if any."""
    if problems:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise MasterError(f"{ssp}: {problems[0]}{more}")


class SystemCheck:
    """The checks of the system in ``ssp`` whose FMUs are ``components``; ``contracts`` by
    component name, ``open_inputs`` the ``component.base`` inputs declared open. Info lines go to
    :attr:`notes`, warning lines to :attr:`warnings`."""

    def __init__(self, ssp: Path, components: dict[str, Instance], contracts: dict[str, Contract],
                 open_inputs: tuple[str, ...]):
        self.ssp, self.components, self.contracts = ssp, components, contracts
        self.open_inputs = set(open_inputs)
        self.notes: list[str] = []
        self.warnings: list[str] = []

    def connectors(self, components: tuple[Component, ...]) -> None:
        """The connectors the SSD declares agree with the FMUs' variables of those names in kind
        (causality), type and unit (where both give one)."""
        problems = []
        for component in components:
            inst = self.components[component.name]
            for c in component.connectors:
                v = inst.variables.get(c.name)
                if v is None:
                    continue   # matters only where it is connected or bound (see present)
                problem = (f"kind {c.kind!r}, but it is {_a(v.causality)}" if c.kind != v.causality
                           else f"type {c.type}, but it is {_a(v.type)}" if c.type and c.type != v.type
                           else f"unit {c.unit!r}, but it is in {unit(v)!r}" if c.unit and unit(v) and c.unit != unit(v)
                           else None)
                if problem:
                    problems.append(f"component {component.name}: connector {c.name} declares {problem} of "
                                    f"{inst.md.modelName}")
        _first(self.ssp, problems)

    def present(self, connections: tuple[Connection, ...], bindings: dict[str, dict[str, Binding]]) -> list:
        """The connections, and (in ``bindings``) the bound values, whose variables the
        components have. A variable a component lacks is skipped, with an info line, if its
        contract marks it optional; every other one is missing, and all of them are reported in
        one :class:`MasterError`."""
        lacking: dict[tuple[str, str], list[str]] = {}    # (component, what) -> variable names
        ends: dict[tuple[str, str], set[str]] = {}        # -> the components at the other end
        kept = []
        for c in connections:
            ok = True
            for name, variable, what, other in ((c.source, c.output, "output", c.target),
                                                (c.target, c.input, "input", c.source)):
                if variable not in self.components[name].variables:
                    lacking.setdefault((name, what), []).append(variable)
                    ends.setdefault((name, what), set()).add(other)
                    ok = False
            if ok:
                kept.append(c)
        for name, values in bindings.items():
            for variable in [v for v in values if v not in self.components[name].variables]:
                del values[variable]
                lacking.setdefault((name, "parameter"), []).append(variable)
        if lacking:
            self._report(lacking, ends)
        return kept

    def _report(self, lacking: dict[tuple[str, str], list[str]], ends: dict[tuple[str, str], set[str]]) -> None:
        """Info lines for the optional variables of ``lacking``; a MasterError for the others."""
        missing, notes = [], []
        for (name, what), variables in lacking.items():
            inst = self.components[name]
            groups: dict[str, list[str]] = {}
            for variable in variables:
                groups.setdefault(base_name(variable), []).append(variable)
            for base, names in groups.items():
                has = inst.find(base)
                detail = f" (it has {span(has)})" if has else ""
                if name in self.contracts and self.contracts[name].optional(base) and not has:
                    notes.append(f"{name} ({inst.md.modelName}) has no {what} {span(names)}: "
                                 + ("not set" if what == "parameter" else "not connected"))
                    continue
                where = {"output": " connected to ", "input": " connected from ",
                         "parameter": " bound in the SSP"}[what] + " and ".join(sorted(ends.get((name, what), ())))
                missing.append((name, f"{name} ({inst.md.modelName}) has no {what} {span(names)}{detail},{where}"))
        if missing:
            cited = [self.contracts[name].reference for name, _ in missing
                     if name in self.contracts and self.contracts[name].reference]
            raise MasterError(f"{self.ssp}: " + "; ".join(text for _, text in missing)
                              + (f" (required by {cited[0]})" if cited else ""))
        self.notes += notes

    def bindings(self, bindings: dict[str, dict[str, Binding]]) -> dict[str, dict]:
        """Every bound value sets a parameter and fits its type and unit: component → variable →
        value, typed."""
        parameters = {}
        for name, values in bindings.items():
            inst = self.components[name]
            for variable, b in values.items():
                declared = unit(inst.variables[variable])
                if b.unit and declared and b.unit != declared:
                    raise MasterError(f"{self.ssp}: {b.file}: {name}.{variable} = {b.value!r} {b.unit}, but "
                                      f"{inst.md.modelName} takes it in {declared}")
            parameters[name] = {variable: inst.parameter(variable, b.value, f"{self.ssp}: {b.file}")
                                for variable, b in values.items()}
        return parameters

    def connections(self, connections: list[Connection]) -> None:
        """Each connection goes from an output to an input of the same type (Real) and unit (or
        no unit at one end), each input has at most one; then the inputs left unconnected
        (:meth:`unconnected`)."""
        problems, fed = [], {}
        for c in connections:
            problem = self._connection_problem(c)
            if problem:
                problems.append(f"connection {c}: {problem}")
            fed.setdefault((c.target, c.input), []).append(c)
        problems += [f"input {target}.{variable} is fed more than once: from "
                     + " and from ".join(f"{c.source}.{c.output}" for c in sources)
                     for (target, variable), sources in fed.items() if len(sources) > 1]
        _first(self.ssp, problems)
        self.unconnected(set(fed))

    def _connection_problem(self, c: Connection) -> str | None:
        src, dst = self.components[c.source], self.components[c.target]
        a, b = src.variables[c.output], dst.variables[c.input]
        if a.causality != "output":
            return f"{c.source}.{c.output} is {_a(a.causality)} of {src.md.modelName}; a connection starts at an output"
        if b.causality != "input":
            return f"{c.target}.{c.input} is {_a(b.causality)} of {dst.md.modelName}; a connection ends at an input"
        if a.type != b.type:
            return f"{c.source}.{c.output} is {_a(a.type)}, {c.target}.{c.input} {_a(b.type)}"
        if a.type != "Real":
            return f"only Real connections are supported, not {a.type}"
        if unit(a) and unit(b) and unit(a) != unit(b):
            return (f"units differ, {c.source}.{c.output} is in {unit(a)!r}, {c.target}.{c.input} in "
                    f"{unit(b)!r}")
        return None

    def unconnected(self, fed: set[tuple[str, str]]) -> None:
        """An error for the unconnected inputs a contract requires, a warning line per component
        for those the SSP does not declare open."""
        for name, inst in self.components.items():
            inputs = [v.name for v in inst.md.modelVariables if v.causality == "input"]
            loose = [variable for variable in inputs if (name, variable) not in fed]
            contract = self.contracts.get(name, Contract())
            required = [variable for variable in loose if base_name(variable) in contract.required_inputs]
            if required:
                many = len(required) > 1
                raise MasterError(f"{self.ssp}: {name} ({inst.md.modelName}) input{'s' * many} "
                                  f"{', '.join(runs(inputs, required))} {'are' if many else 'is'} not connected "
                                  f"(required by {contract.reference})")
            forgotten = [variable for variable in loose
                         if not {f"{name}.{variable}", f"{name}.{base_name(variable)}"} & self.open_inputs]
            if forgotten:
                many = len(forgotten) > 1
                self.warnings.append(
                    f"{name} ({inst.md.modelName}) input{'s' * many} {', '.join(runs(inputs, forgotten))} "
                    f"{'are' if many else 'is'} not connected: {'they keep their' if many else 'it keeps its'} "
                    f"start value{'s' * many}")


def check_shared_parameters(shared: tuple[str, ...], components: dict[str, Instance], time: float) -> None:
    """Components that declare a shared parameter (base names ``shared``) must have the same
    elements of it (FMUs built for the same sizes) and the same finite values (before step 1;
    ``time``, s, for the messages)."""
    for base in shared:
        held = []   # (component, element names, values)
        for name, inst in components.items():
            full = [v for v in inst.find(base) if inst.variables[v].causality == "parameter"]
            if not full:
                continue
            if held and full != held[0][1]:
                raise MasterError(f"parameter {base} differs in size between components: {held[0][0]} has "
                                  f"{len(held[0][1])} elements, {name} has {len(full)} (FMUs built for "
                                  f"different numbers of satellites)")
            held.append((name, full, inst.get_values(full, time)))
        if not held:
            continue
        for i, element in enumerate(held[0][1]):
            bad = [(name, values[i]) for name, _, values in held
                   if isinstance(values[i], float) and not math.isfinite(values[i])]
            if bad:
                raise MasterError(f"parameter {element} is not finite: "
                                  + ", ".join(f"{name} = {value!r}" for name, value in bad))
        first, elements, reference = held[0]
        for name, _, values in held[1:]:
            for element, expected, value in zip(elements, reference, values):
                if value != expected:
                    raise MasterError(f"parameter {element} differs between components: {first} = {expected!r}, "
                                      f"{name} = {value!r}")
