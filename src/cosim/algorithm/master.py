"""A fixed-step co-simulation master for SSP 1.0 systems, built on FMPy's ``FMU2Slave``.

* reads the ``.ssp`` (:mod:`cosim.ssp.read`), loads the FMUs (:mod:`cosim.fmi.instance`),
  applies each component's parameter values for the chosen scenario;
* checks what it is given before anything runs, each problem one :class:`MasterError` line naming
  the archive and the element: the archive itself (:mod:`cosim.ssp.read`), then against the
  FMUs the SSD's connectors, connections (output → input, same type, same unit where both ends
  give one, each input fed once) and bound values (parameters only, of their type and unit); the
  inputs left unconnected keep their start values with one info line per component, except
  those the component's role contract requires (:mod:`emff_system.contract`), an error;
* checks before the first step that the components agree on the shared parameters the SSP's
  annotation names (same elements, same values);
* initialises consistently: the components leave initialisation mode in the order last, first,
  second, … of the stepping order (the last, e.g. a plant holding the state, first), each after
  its inputs were set from the outputs of components already initialised, so that the first
  step sees the real initial state and not zeros;
* steps Gauss-Seidel in the SSP's order (each component reads the outputs its sources have just
  produced) or, optionally, Jacobi (every input from the outputs at the start of the step, a
  one-step delay per link); per step one ``fmi2GetReal`` per source of its connected outputs
  (when a later component needs them) and one ``fmi2SetReal`` per target of all its connected
  inputs, the unconnected ones never read nor set;
* records named variables at every output interval (:mod:`cosim.observer.recording`), and reports
  an FMU error with the component's name, the call, the time and the FMU's own log message.

Time is ``start_time + k·h`` from a step count; :meth:`Master.rebase` restarts the count (a caller
stepping by other sizes keeps the time exact that way). :meth:`Master.get_state` and
:meth:`Master.set_state` save and restore the whole system (each component's serialised FMU
state and the master's time).
"""
from __future__ import annotations

import atexit
import base64
import ctypes
import shutil
import sys
import tempfile
import zipfile
from ctypes import memmove
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Callable

import numpy as np
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2Real, fmi2True, fmi2ValueReference

from ..errors import MasterError, one_line
from ..fmi.instance import Instance, PythonSlave, unit
from ..observer.progress import Progress
from ..observer.recording import Probe, Recording
from ..ssp.read import UNREADABLE, Binding, check_order, extract, read_ssp

# Extraction folders still on disk. A component's FMU, once instantiated, has its Python package
# imported into this interpreter (one sys.modules, kept after the master closes): its folder must
# outlive the master, so it is removed when the interpreter exits. A master that never
# instantiated anything removes its folder when it closes (or its constructor fails).
_FOLDERS: set[Path] = set()


def remove_folders() -> None:
    """Remove every master's extraction folder: at interpreter exit, or from a signal path that is
    about to end the process (idempotent; later imports from those FMUs' packages would fail)."""
    for folder in list(_FOLDERS):
        _remove(folder)


def _remove(folder: Path) -> None:
    shutil.rmtree(folder, ignore_errors=True)
    _FOLDERS.discard(folder)


atexit.register(remove_folders)


def _a(word: str) -> str:
    """``word`` with its indefinite article ("an output", "a Real")."""
    return f"{'an' if word[:1].lower() in 'aeiou' else 'a'} {word}"


def _runs(names: list[str], chosen: list[str]) -> list[str]:
    """The ``chosen`` of ``names`` (element names in model-description order) as spans of
    consecutive elements of one array (``mu_dc[1,1]..[5,3]``)."""
    from emff_system.contract import span
    from ..ssp.write import split

    picked, runs, run = set(chosen), [], []
    for name in names + [None]:
        if name in picked and (not run or split(name)[0] == split(run[-1])[0]):
            run.append(name)
            continue
        if run:
            runs.append(span(run))
        run = [name] if name in picked else []
    return runs


class Outputs:
    """The connected Real outputs of one source component (each variable once, however many
    inputs it feeds), read with one ``fmi2GetReal`` into :attr:`buffer`. Calls go to the FMU's
    functions directly, their arguments bound once (FMPy's wrappers cost more than the
    transfer), and return the FMI status."""

    def __init__(self, source: Instance, vrs: list[int]):
        self.source = source
        self.position = {vr: i for i, vr in enumerate(vrs)}   # value reference -> index in the buffer
        self.vrs = (fmi2ValueReference * len(vrs))(*vrs)
        self.buffer = (fmi2Real * len(vrs))()
        self.pull: Callable[[], int] = _unbound

    def bind(self) -> None:
        """Bind the call to the instantiated component (after ``fmi2Instantiate``)."""
        slave = self.source.slave
        if isinstance(slave, PythonSlave):
            self.pull = partial(slave.get_into, list(self.vrs), np.frombuffer(self.buffer, dtype=float))
        else:
            self.pull = partial(slave._functions["fmi2GetReal"], slave.component, self.vrs, len(self.vrs), self.buffer)


@dataclass
class Feed:
    """All Real connections from one source component to one target component: ``positions``
    index the source's :class:`Outputs` buffer, ``values`` is the feed's part of the target's
    :class:`Inputs` buffer (``target_vrs`` the inputs it sets)."""

    outputs: Outputs
    positions: list[int]
    target_vrs: ctypes.Array
    values: ctypes.Array | None = None
    copies: list[tuple[int, int, int]] | None = None   # memmove (to, from, bytes) of source runs into values

    @property
    def source(self) -> Instance:
        return self.outputs.source

    def fetch(self) -> None:
        """Copy the source's current outputs into :attr:`values` (none to copy if it is a view)."""
        for to, from_, size in self.copies:
            ctypes.memmove(to, from_, size)


class Inputs:
    """The connected Real inputs of one target component, set with one ``fmi2SetReal`` after
    each feed's values were copied from its source's :class:`Outputs` buffer. A target fed by
    one source whose values are one run of that buffer is set straight from it (no copy)."""

    def __init__(self, target: Instance, feeds: list[Feed]):
        self.target, self.feeds = target, feeds
        vrs = [vr for feed in feeds for vr in feed.target_vrs]
        self.vrs = (fmi2ValueReference * len(vrs))(*vrs)
        size = ctypes.sizeof(fmi2Real)
        first = feeds[0].positions[0]
        if len(feeds) == 1 and feeds[0].positions == list(range(first, first + len(vrs))):
            self.buffer = (fmi2Real * len(vrs)).from_buffer(feeds[0].outputs.buffer, first * size)
            feeds[0].values, feeds[0].copies = self.buffer, []
        else:
            self.buffer = (fmi2Real * len(vrs))()
            offset = 0
            for feed in feeds:
                feed.values = (fmi2Real * len(feed.positions)).from_buffer(self.buffer, offset * size)
                feed.copies = _runs_of(feed.positions, ctypes.addressof(feed.values),
                                       ctypes.addressof(feed.outputs.buffer), size)
                offset += len(feed.positions)
        self.copies = [copy for feed in self.feeds for copy in feed.copies]
        self.push: Callable[[], int] = _unbound

    def bind(self) -> None:
        """Bind the call to the instantiated component (after ``fmi2Instantiate``)."""
        self.push = _setter(self.target.slave, self.vrs, self.buffer)

    def push_feed(self, feed: Feed) -> int:
        """Set one feed's inputs alone (at initialisation, where sources are set one by one)."""
        feed.fetch()
        return _setter(self.target.slave, feed.target_vrs, feed.values)()


def _setter(slave, vrs: ctypes.Array, values: ctypes.Array) -> Callable[[], int]:
    """The call setting ``vrs`` to ``values`` (``fmi2SetReal``), returning the FMI status."""
    if isinstance(slave, PythonSlave):
        return partial(slave.set_from, list(vrs), np.frombuffer(values, dtype=float))
    return partial(slave._functions["fmi2SetReal"], slave.component, vrs, len(vrs), values)


def _runs_of(positions: list[int], to: int, from_: int, size: int) -> list[tuple[int, int, int]]:
    """memmove arguments copying buffer elements ``positions`` (from address ``from_``) to
    consecutive elements at address ``to``, one per run of consecutive positions; ``size`` bytes
    per element."""
    runs: list[list[int]] = []
    for i, position in enumerate(positions):
        if runs and position == runs[-1][1] + runs[-1][2]:
            runs[-1][2] += 1
        else:
            runs.append([i, position, 1])
    return [(to + i * size, from_ + position * size, count * size) for i, position, count in runs]


def _unbound() -> int:
    raise MasterError("the system is not instantiated: initialise it first")


class Master:
    """Runs one SSP system; see the module docstring."""

    def __init__(self, ssp: str | Path, scenario: str | None = None, jacobi: bool = False,
                 log_level: int = 1, order: list[str] | None = None, logger_proxy: bool = True,
                 in_process: bool = False, unshared: tuple[str, ...] = ()):
        """``logger_proxy=False`` leaves FMPy's process-global logger proxy alone (for a master
        inside an FMU whose host uses it); the components must then pass formatted messages, as
        the project's FMUs do. ``in_process=True`` runs the components' Python slaves directly
        (:class:`~cosim.fmi.instance.PythonSlave`: the project's FMUs, whose packages this
        Python can import) instead of through their binaries, with the same results. ``unshared``
        names shared parameters the components may hold different values of (a campaign's plant
        truth against the controller's model). The master's own info lines (:attr:`notes`) also go
        to stderr when ``log_level`` ≤ 1. A constructor that fails
        removes what it extracted."""
        self.ssp = Path(ssp)
        self.log_level = log_level
        self.components: dict[str, Instance] = {}
        self.imported = False   # whether a component was instantiated (see :meth:`close`)
        self.recording: Recording | None = None   # the last run's (:meth:`run`)
        self.tmp = Path(tempfile.mkdtemp(prefix="emff_master_"))
        _FOLDERS.add(self.tmp)
        try:
            self._load(scenario, jacobi, log_level, order, logger_proxy, in_process)
            self.shared_parameters = tuple(p for p in self.shared_parameters if p not in unshared)
        except BaseException:
            self.close()
            raise

    def _load(self, scenario, jacobi, log_level, order, logger_proxy, in_process) -> None:
        system = read_ssp(self.ssp, scenario, self.tmp)
        self.scenario, self.stop_time, self.step_size = system.scenario, system.stop_time, system.step_size
        self.shared_parameters = system.shared_parameters
        self.jacobi = jacobi
        self.parameters: dict[str, dict] = {}   # component -> variable -> value, checked and typed
        bindings: dict[str, dict[str, Binding]] = {}
        for number, component in enumerate(system.components):
            self.components[component.name] = self._instance(component, self.tmp / "fmus" / str(number),
                                                             log_level, logger_proxy, in_process)
            bindings[component.name] = {b.name: b for b in component.bindings}   # the last binding counts
        self.order = list(order or system.order)
        if order:
            check_order(self.order, list(self.components), "stepping order")
        self.notes: list[str] = []   # info lines: optional variables a component lacks, inputs left unconnected
        self.outputs: dict[str, Outputs] = {}   # by source component
        self._check_connectors(system.components)
        connections = self._present(system.connections, bindings)
        self._check_bindings(bindings)
        self._check_connections(connections)
        self.inputs = self._links(connections)   # by target component
        self.plan = self._schedule()
        self.time = 0.0

    def _instance(self, component, unzip: Path, log_level: int, logger_proxy: bool, in_process: bool) -> Instance:
        """The component's FMU, extracted into ``unzip`` and loaded (not instantiated)."""
        where = f"{self.ssp}: component {component.name}: {component.source}"
        try:
            with zipfile.ZipFile(component.fmu) as fmu:
                extract(where, fmu, unzip)
        except UNREADABLE as exc:
            raise MasterError(f"{where} is not an FMU ({one_line(exc)})") from None
        if not (unzip / "modelDescription.xml").is_file():
            raise MasterError(f"{where} is not an FMU (no modelDescription.xml)")
        try:
            return Instance(component.name, unzip, log_level, logger_proxy, in_process)
        except MasterError as exc:
            raise MasterError(f"{where}: {exc}") from None
        except Exception as exc:   # FMPy raises plain Exceptions (schema, binaries, platform)
            raise MasterError(f"{where} cannot be loaded: {one_line(exc).replace(f'{unzip}/', '')}") from None

    # -- set-up ------------------------------------------------------------------------------
    def _check_connectors(self, components) -> None:
        """The connectors the SSD declares agree with the FMUs' variables of those names in kind
        (causality), type and unit (where both give one)."""
        problems = []
        for component in components:
            inst = self.components[component.name]
            for c in component.connectors:
                v = inst.variables.get(c.name)
                if v is None:
                    continue   # matters only where it is connected or bound (see _present)
                problem = (f"kind {c.kind!r}, but it is {_a(v.causality)}" if c.kind != v.causality
                           else f"type {c.type}, but it is {_a(v.type)}" if c.type and c.type != v.type
                           else f"unit {c.unit!r}, but it is in {unit(v)!r}" if c.unit and unit(v) and c.unit != unit(v)
                           else None)
                if problem:
                    problems.append(f"component {component.name}: connector {c.name} declares {problem} of "
                                    f"{inst.md.modelName}")
        if problems:
            more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
            raise MasterError(f"{self.ssp}: {problems[0]}{more}")

    def _present(self, connections, bindings: dict[str, dict[str, Binding]]) -> list:
        """The connections, and (in ``bindings``) the bound values, whose variables the
        components have. A variable a component lacks is skipped, with an info line, if its role's
        contract marks it optional (:mod:`emff_system.contract`: the ``controller``'s); every
        other one is missing, and all of them are reported in one :class:`MasterError`."""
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
        from emff_system.contract import ROLE, is_optional, span   # the contract builds the project's variable tables
        from ..ssp.write import split

        missing, notes = [], []
        for (name, what), variables in lacking.items():
            inst = self.components[name]
            groups: dict[str, list[str]] = {}
            for variable in variables:
                groups.setdefault(split(variable)[0], []).append(variable)
            for base, names in groups.items():
                has = inst.find(base)
                detail = f" (it has {span(has)})" if has else ""
                if is_optional(name, base) and not has:
                    notes.append(f"{name} ({inst.md.modelName}) has no {what} {span(names)}: "
                                 + ("not set" if what == "parameter" else "not connected"))
                    continue
                where = {"output": " connected to ", "input": " connected from ",
                         "parameter": " bound in the SSP"}[what] + " and ".join(sorted(ends.get((name, what), ())))
                missing.append((name, f"{name} ({inst.md.modelName}) has no {what} {span(names)}{detail},{where}"))
        if missing:
            raise MasterError(f"{self.ssp}: " + "; ".join(text for _, text in missing) + (
                " (required by the controller contract, docs/ControllerContract.md)"
                if any(name == ROLE for name, _ in missing) else ""))
        self._say(notes)

    def _say(self, lines: list[str]) -> None:
        """Keep the master's own info lines; print them (log level ≤ 1)."""
        self.notes.extend(lines)
        if self.log_level <= 1:
            for line in lines:
                print(f"info: {line}", file=sys.stderr)

    def _check_bindings(self, bindings: dict[str, dict[str, Binding]]) -> None:
        """Every bound value sets a parameter and fits its type and unit (into :attr:`parameters`)."""
        for name, values in bindings.items():
            inst = self.components[name]
            for variable, b in values.items():
                declared = unit(inst.variables[variable])
                if b.unit and declared and b.unit != declared:
                    raise MasterError(f"{self.ssp}: {b.file}: {name}.{variable} = {b.value!r} {b.unit}, but "
                                      f"{inst.md.modelName} takes it in {declared}")
            self.parameters[name] = {variable: inst.parameter(variable, b.value, f"{self.ssp}: {b.file}")
                                     for variable, b in values.items()}

    def _check_connections(self, connections) -> None:
        """Each connection goes from an output to an input of the same type (Real) and unit (or
        no unit at one end), each input has at most one; inputs left unconnected keep their start
        values, with an info line, except those the component's role contract requires."""
        problems, fed = [], {}
        for c in connections:
            src, dst = self.components[c.source], self.components[c.target]
            a, b = src.variables[c.output], dst.variables[c.input]
            if a.causality != "output":
                problems.append(f"connection {c}: {c.source}.{c.output} is {_a(a.causality)} of {src.md.modelName}; "
                                f"a connection starts at an output")
            elif b.causality != "input":
                problems.append(f"connection {c}: {c.target}.{c.input} is {_a(b.causality)} of {dst.md.modelName}; "
                                f"a connection ends at an input")
            elif a.type != b.type:
                problems.append(f"connection {c}: {c.source}.{c.output} is {_a(a.type)}, {c.target}.{c.input} "
                                f"{_a(b.type)}")
            elif a.type != "Real":
                problems.append(f"connection {c}: only Real connections are supported, not {a.type}")
            elif unit(a) and unit(b) and unit(a) != unit(b):
                problems.append(f"connection {c}: units differ, {c.source}.{c.output} is in {unit(a)!r}, "
                                f"{c.target}.{c.input} in {unit(b)!r}")
            fed.setdefault((c.target, c.input), []).append(c)
        problems += [f"input {target}.{variable} is fed more than once: from "
                     + " and from ".join(f"{c.source}.{c.output}" for c in sources)
                     for (target, variable), sources in fed.items() if len(sources) > 1]
        if problems:
            more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
            raise MasterError(f"{self.ssp}: {problems[0]}{more}")
        self._unconnected(set(fed))

    def _unconnected(self, fed: set[tuple[str, str]]) -> None:
        """An error for the unconnected inputs a contract requires, an info line per component
        for the others."""
        from emff_system.contract import required_inputs
        from ..ssp.write import split

        lines = []
        for name, inst in self.components.items():
            inputs = [v.name for v in inst.md.modelVariables if v.causality == "input"]
            loose = [variable for variable in inputs if (name, variable) not in fed]
            if not loose:
                continue
            required = [variable for variable in loose if split(variable)[0] in required_inputs(name)]
            if required:
                many = len(required) > 1
                raise MasterError(f"{self.ssp}: {name} ({inst.md.modelName}) input{'s' * many} "
                                  f"{', '.join(_runs(inputs, required))} {'are' if many else 'is'} not connected "
                                  f"(required by the controller contract, docs/ControllerContract.md)")
            many = len(loose) > 1
            lines.append(f"{name} ({inst.md.modelName}) input{'s' * many} {', '.join(_runs(inputs, loose))} "
                         f"{'are' if many else 'is'} not connected: {'they keep their' if many else 'it keeps its'} "
                         f"start value{'s' * many}")
        self._say(lines)

    def _links(self, connections) -> dict[str, Inputs]:
        """The :class:`Outputs` of every source (into :attr:`outputs`) and the :class:`Inputs` of
        every target, by component name."""
        grouped: dict[tuple[str, str], list[tuple[int, int]]] = {}
        for c in connections:
            src, dst = self.components[c.source], self.components[c.target]
            a, b = src.variables[c.output], dst.variables[c.input]
            grouped.setdefault((c.source, c.target), []).append((a.valueReference, b.valueReference))
        for src in self.components:
            vrs = [pair[0] for (source, _), pairs in grouped.items() if source == src for pair in pairs]
            if vrs:
                self.outputs[src] = Outputs(self.components[src], list(dict.fromkeys(vrs)))
        inputs = {}
        for dst in self.components:
            feeds = [Feed(self.outputs[src], [self.outputs[src].position[p[0]] for p in pairs],
                          (fmi2ValueReference * len(pairs))(*[p[1] for p in pairs]))
                     for (src, target), pairs in grouped.items() if target == dst]
            if feeds:
                inputs[dst] = Inputs(self.components[dst], feeds)
        return inputs

    def _schedule(self) -> list[tuple[Instance, list[Outputs], Inputs | None]]:
        """Per component in stepping order: the sources to read before it steps (Gauss-Seidel: each
        source once after it stepped, when a later component needs it; Jacobi: none, all are read
        at the start of the step) and its inputs. The same at every step."""
        stale, plan = set(self.outputs), []
        for name in self.order:
            inputs = self.inputs.get(name)
            pulls = []
            for feed in inputs.feeds if inputs is not None and not self.jacobi else ():
                if feed.source.name in stale:
                    pulls.append(feed.outputs)
                    stale.discard(feed.source.name)
            plan.append((self.components[name], pulls, inputs))
            stale.add(name)
        return plan

    # -- run ---------------------------------------------------------------------------------
    def initialise(self, start_time: float = 0.0, overrides: dict[str, dict] | None = None) -> None:
        """Instantiate (or reset), set the parameters and ``overrides`` (component → values),
        check the shared parameters, leave initialisation mode (see the module docstring)."""
        self.start_time, self.time, self.k = float(start_time), float(start_time), 0
        for name in overrides or {}:
            if name not in self.components:
                raise MasterError(f"parameter override for unknown component {name!r}")
        overrides = self._shared({name: {variable: self.components[name].parameter(variable, value,
                                                                                   "parameter override")
                                         for variable, value in values.items()}
                                  for name, values in (overrides or {}).items()})
        for name, inst in self.components.items():
            inst.messages.clear()   # the log of this run only (last_error)
            if inst.instantiated:  # a second run: back to the instantiated state
                inst.call("reset", self.time, inst.slave.reset)
                inst.initialised = False
                continue
            self.imported = True   # its Python package may be imported from here on (see _FOLDERS)
            try:
                inst.slave.instantiate(False, inst.callbacks, False)
            except Exception:  # FMPy raises a plain Exception when fmi2Instantiate returns NULL
                raise MasterError(f"component {name} ({inst.md.modelName}) could not be instantiated: "
                                  f"{inst.last_error()}") from None
            inst.instantiated = True
        for name, inst in self.components.items():
            inst.call("setupExperiment", self.time, inst.slave.setupExperiment, None, start_time)
            inst.call("enterInitializationMode", self.time, inst.slave.enterInitializationMode)
            inst.call("set parameters", self.time, inst.set_values,
                      {**self.parameters[name], **overrides.get(name, {})})
        self._check_shared_parameters()
        for part in [*self.outputs.values(), *self.inputs.values()]:
            part.bind()
        done = set()
        for name in [self.order[-1]] + self.order[:-1]:
            inputs = self.inputs.get(name)
            for feed in inputs.feeds if inputs is not None else ():
                if feed.source.name in done:
                    feed.source.check("getReal", feed.outputs.pull(), self.time)
                    inputs.target.check("setReal", inputs.push_feed(feed), self.time)
            inst = self.components[name]
            inst.call("exitInitializationMode", self.time, inst.slave.exitInitializationMode)
            inst.initialised = True
            done.add(name)

    def _shared(self, overrides: dict[str, dict]) -> dict[str, dict]:
        """``overrides`` with each value of a shared parameter (e.g. ``plant.ac_frequency``) also set
        on every other component that declares it and is not given its own: one value feeds all."""
        shared = {name: dict(values) for name, values in overrides.items()}
        for name, values in overrides.items():
            for variable, value in values.items():
                if variable.partition("[")[0] not in self.shared_parameters:
                    continue
                for other, inst in self.components.items():
                    var = inst.variables.get(variable)
                    if (other != name and var is not None and var.causality == "parameter"
                            and variable not in overrides.get(other, {})):
                        shared.setdefault(other, {})[variable] = value
        return shared

    def _check_shared_parameters(self) -> None:
        """Components that declare a shared parameter must have the same elements of it (FMUs
        built for the same sizes) and the same values (before step 1)."""
        for base in self.shared_parameters:
            first, values = None, {}
            for name, inst in self.components.items():
                full = [v for v in inst.find(base) if inst.variables[v].causality == "parameter"]
                if not full:
                    continue
                if first is None:
                    first = (name, full)
                elif full != first[1]:
                    raise MasterError(f"parameter {base} differs in size between components: {first[0]} has "
                                      f"{len(first[1])} elements, {name} has {len(full)} (FMUs built for "
                                      f"different numbers of satellites)")
                for vname, value in zip(full, inst.get_values(full, self.time)):
                    if vname in values and values[vname][1] != value:
                        raise MasterError(f"parameter {vname} differs between components: {values[vname][0]} = "
                                          f"{values[vname][1]!r}, {name} = {value!r}")
                    values.setdefault(vname, (name, value))

    def step(self, h: float) -> None:
        """One communication step: Gauss-Seidel (each source's outputs read once after it stepped,
        when a later component needs them) or Jacobi (all read at the start); one ``fmi2SetReal``
        per component for all its connected inputs (:meth:`_schedule`)."""
        t = self.time
        if self.jacobi:
            for outputs in self.outputs.values():
                status = outputs.pull()
                if status > 1:
                    outputs.source.check("getReal", status, t)
        for inst, pulls, inputs in self.plan:
            for outputs in pulls:
                status = outputs.pull()
                if status > 1:
                    outputs.source.check("getReal", status, t)
            if inputs is not None:
                for to, from_, size in inputs.copies:
                    memmove(to, from_, size)
                status = inputs.push()
                if status > 1:
                    inst.check("setReal", status, t)
            status = inst.do_step(inst.slave.component, t, h, fmi2True)
            if status > 1:
                inst.check("doStep", status, t)
        self.k += 1
        self.time = self.start_time + self.k * h

    def rebase(self, t: float) -> None:
        """Continue from time ``t`` (s), counting steps from there. :meth:`step` counts time as
        ``start_time + k·h``, so every step since the last (re)base must have the same h: a caller
        that changes it (the scenario FMU at each host step and before a shorter last inner step)
        rebases at the exact time it keeps itself."""
        self.start_time, self.k, self.time = float(t), 0, float(t)

    # -- FMU state ---------------------------------------------------------------------------
    def get_state(self) -> dict:
        """The system's state as JSON-serialisable data: every component's FMU state
        (``fmi2GetFMUstate`` + ``fmi2SerializeFMUstate``, base64) and the master's time."""
        components = {}
        for name, inst in self._stateful().items():
            state = inst.call("getFMUstate", self.time, inst.slave.getFMUstate)
            try:
                blob = inst.call("serializeFMUstate", self.time, inst.slave.serializeFMUstate, state)
            finally:
                inst.slave.freeFMUstate(state)
            components[name] = base64.b64encode(blob).decode("ascii")
        return {"time": [self.start_time, self.k, self.time], "components": components}

    def set_state(self, state: dict) -> None:
        """Restore a :meth:`get_state` of this system (instantiated components, e.g. after
        :meth:`initialise`)."""
        instances = self._stateful()
        if set(state["components"]) != set(instances):
            raise MasterError(f"FMU state of components {sorted(state['components'])}, but the system has "
                              f"{sorted(instances)}")
        for name, blob in state["components"].items():
            inst = instances[name]
            fmu_state = inst.call("deSerializeFMUstate", self.time, inst.slave.deSerializeFMUstate,
                                  base64.b64decode(blob))
            try:
                inst.call("setFMUstate", self.time, inst.slave.setFMUstate, fmu_state)
            finally:
                inst.slave.freeFMUstate(fmu_state)
        start_time, k, time = state["time"]
        self.start_time, self.k, self.time = float(start_time), int(k), float(time)

    def _stateful(self) -> dict[str, Instance]:
        """The components, which must be instantiated and declare serialisable FMU state."""
        for name, inst in self.components.items():
            cs = inst.md.coSimulation
            if not (cs.canGetAndSetFMUstate and cs.canSerializeFMUstate):
                raise MasterError(f"component {name} ({inst.md.modelName}) cannot get, set and serialise "
                                  f"its FMU state")
            if not inst.instantiated:
                raise MasterError(f"component {name} ({inst.md.modelName}) is not instantiated: "
                                  f"initialise the system first")
        return self.components

    def probe(self, variables: list[str]) -> Probe:
        """A reader of ``"component.base"`` variables (arrays expand to their elements)."""
        return Probe(self.components, variables, lambda: self.time)

    def run(self, stop_time: float | None = None, step_size: float | None = None,
            record: list[str] | None = None, output_interval: float | None = None,
            start_time: float = 0.0, overrides: dict | None = None, progress: Progress | None = None,
            csv: Path | None = None, stop: Callable[[], str | None] | None = None) -> Recording:
        """Initialise, step to ``stop_time`` and return the recording of ``record``
        (:class:`~cosim.observer.recording.Recording`, streamed to ``csv`` as it goes when given),
        drawing ``progress`` (:mod:`cosim.observer.progress`) as it goes; then print how often each
        component's printed log messages repeated.

        ``stop``, asked before every step, returns why the run must stop there (e.g. a signal
        arrived), or None: the run then returns early, its recording incomplete. A failure ends the
        recording incomplete (every row so far kept in ``csv``) and raises; :attr:`recording` is the
        last run's recording either way."""
        self.recording = None
        h = float(step_size or self.step_size)
        if stop_time is None and self.stop_time is None:
            raise MasterError("no stop time: the SSP's DefaultExperiment gives none, so pass one")
        stop_at = float(stop_time if stop_time is not None else self.stop_time)
        if not (h > 0.0 and np.isfinite(stop_at) and stop_at > start_time):
            raise MasterError(f"need a positive step size and stop time > start time, got h = {h}, stop = {stop_at}")
        steps = int(round((stop_at - start_time) / h))
        every = max(1, int(round((output_interval or h) / h)))
        for inst in self.components.values():
            inst.clock = lambda: self.time
        recording = self.recording = Recording(self.probe(record or []), csv)
        if progress is not None:
            progress.begin(start_time, start_time + steps * h)
        reason = None
        try:
            self.initialise(start_time, overrides)
            recording.sample()
            for k in range(steps):
                reason = stop() if stop is not None else None
                if reason:
                    break
                self.step(h)
                if (k + 1) % every == 0 or k + 1 == steps:
                    recording.sample()
                if progress is not None:
                    progress.update(self.time)
        except BaseException as exc:
            recording.close(str(exc) or type(exc).__name__)
            raise
        finally:
            if progress is not None:
                progress.end(self.time)
            for inst in self.components.values():
                inst.report_repeats()
        recording.close(reason)
        return recording

    def close(self) -> None:
        """Terminate (those out of Initialization Mode) and free the components (idempotent); remove the extraction folder now if no
        component was instantiated, else at interpreter exit (see :data:`_FOLDERS`). Not while a
        step is running (the components are gone after it)."""
        for inst in self.components.values():
            if inst.instantiated:
                if inst.initialised:   # fmi2Terminate is not allowed in Initialization Mode
                    try:
                        inst.slave.terminate()
                    except FMICallException:
                        pass
                    inst.initialised = False
                inst.slave.freeInstance()
                inst.instantiated = False
            inst.detach()
        if not self.imported:
            _remove(self.tmp)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
