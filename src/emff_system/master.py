"""A fixed-step co-simulation master for SSP 1.0 systems, built on FMPy's ``FMU2Slave``.

* reads the ``.ssp`` (FMPy's ``read_ssd``, schema-validated), extracts the FMUs, applies each
  component's parameter binding (``resources/<scenario>/<component>.ssv``);
* checks that the components agree on the formation (satellite count, masses, inertias, wheel
  count, orbit) before the first step;
* initialises consistently: the components leave initialisation mode in the order last, first,
  second, … of the stepping order (the plant, holding the state, first), each after its inputs were
  set from the outputs of components already initialised, so the controller's first step sees the
  real initial state and not zeros;
* steps Gauss-Seidel in the SSP's order ((unloader →) controller → allocator → plant: each
  component reads the outputs its sources have just produced) or, optionally, Jacobi (every input
  from the outputs at the start of the step, a one-step delay per link);
* records chosen variables at every output interval, and reports an FMU error with the
  component's name, the call, the time and the FMU's own log message.

Time is ``start_time + k·h`` from a step count.
"""
from __future__ import annotations

import atexit
import ctypes
import itertools
import re
import shutil
import sys
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2Real, fmi2True,
                       fmi2ValueReference)
from fmpy.fmi1 import calloc, free
from fmpy.logging import addLoggerProxy
from fmpy.ssp.ssd import read_ssd, read_ssv

from .ssp import MASTER_ANNOTATION, NS

STATUS = ["OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING"]
# the formation's physical parameters: every component that has one must use the same value
SHARED_PARAMETERS = ("mass", "inertia", "rw_count", "altitude", "inclination", "raan", "arg_latitude0",
                     "phase0", "greenwich0")


class MasterError(RuntimeError):
    """A component failed, or the SSP or its parameters are unusable."""


_INSTANCES: dict[str, "Instance"] = {}  # FMPy's logger proxy is process-global: dispatch by instance name
_COUNTER = itertools.count()


def _dispatch_log(env, instance_name, status, category, message):
    instance = _INSTANCES.get(instance_name.decode("utf-8", "replace"))
    if instance is not None:
        instance.log(status, message)


_LOGGER = fmi2CallbackLoggerTYPE(_dispatch_log)


def _dispatch_unformatted(env, instance_name, status, category, message):
    """Without FMPy's proxy: the project's FMUs pass their text as the format, '%' doubled."""
    _dispatch_log(env, instance_name, status, category, message.replace(b"%%", b"%"))


_LOGGER_UNFORMATTED = fmi2CallbackLoggerTYPE(_dispatch_unformatted)


class Instance:
    """One component: an FMU2Slave with its variables, log and fast Real access."""

    def __init__(self, name: str, fmu_path: Path, unzip_dir: Path, log_level: int, logger_proxy: bool = True):
        self.name = name
        self.md = read_model_description(str(fmu_path))
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.messages: list[tuple[int, str]] = []
        self.log_level = log_level
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = _LOGGER if logger_proxy else _LOGGER_UNFORMATTED
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        if logger_proxy:  # formats variadic messages; one target per process (the last one set)
            addLoggerProxy(ctypes.byref(self.callbacks))
        self.instance_name = f"{name}#{next(_COUNTER)}"
        _INSTANCES[self.instance_name] = self
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=str(unzip_dir),
                               modelIdentifier=self.md.coSimulation.modelIdentifier,
                               instanceName=self.instance_name)
        self.do_step = self.slave._functions["fmi2DoStep"]  # raw: the master checks the status
        self.instantiated = False

    def log(self, status, message):
        text = message.decode("utf-8", "replace")
        self.messages.append((status, text))
        if status >= self.log_level:
            print(f"[{STATUS[status]}] {self.name}: {text}", file=sys.stderr)

    def last_error(self) -> str:
        errors = [text for status, text in self.messages if status >= 3]  # error and fatal
        return errors[-1] if errors else "(the FMU logged no message)"

    def names(self, base: str) -> list[str]:
        """Structured names ``base[...]`` (or ``base`` itself) in model-description order."""
        if base in self.variables:
            return [base]
        pattern = re.compile(rf"{re.escape(base)}\[[\d,]+\]$")
        found = [name for name in self.variables if pattern.match(name)]
        if not found:
            raise MasterError(f"component {self.name} ({self.md.modelName}) has no variable {base!r}")
        return found

    def set_values(self, values: dict) -> None:
        for name, value in values.items():
            var = self.variables.get(name)
            if var is None:
                raise MasterError(f"component {self.name} ({self.md.modelName}) has no variable {name!r}")
            vr = [var.valueReference]
            if var.type == "Real":
                self.slave.setReal(vr, [float(value)])
            elif var.type == "Integer":
                self.slave.setInteger(vr, [int(value)])
            elif var.type == "Boolean":
                self.slave.setBoolean(vr, [bool(value) if not isinstance(value, str) else value == "true"])
            else:
                raise MasterError(f"{self.name}.{name}: type {var.type} is not supported")


class Outputs:
    """The connected Real outputs of one source component, read with one ``fmi2GetReal``.

    Every link from this source owns a contiguous slice of the buffer (a variable feeding two
    targets is read twice). Calls go to the FMU's functions directly (FMPy's wrappers cost more
    than the transfer) and return the FMI status.
    """

    def __init__(self, source: Instance, groups: list[list[int]]):
        self.source = source
        vrs = [vr for group in groups for vr in group]
        self.vrs = (fmi2ValueReference * len(vrs))(*vrs)
        self.buffer = (fmi2Real * len(vrs))()
        self._get = source.slave._functions["fmi2GetReal"]
        offsets = np.cumsum([0] + [len(group) for group in groups])
        self.views = [(fmi2Real * len(group)).from_buffer(self.buffer, int(start) * ctypes.sizeof(fmi2Real))
                      for group, start in zip(groups, offsets)]

    def pull(self) -> int:
        return self._get(self.source.slave.component, self.vrs, len(self.vrs), self.buffer)


@dataclass
class Link:
    """All Real connections from one source component to one target component; ``values`` is the
    link's slice of the source's :class:`Outputs` buffer."""

    source: Instance
    target: Instance
    outputs: Outputs
    target_vrs: ctypes.Array
    values: ctypes.Array

    def __post_init__(self):
        self._set = self.target.slave._functions["fmi2SetReal"]

    def push(self) -> int:
        return self._set(self.target.slave.component, self.target_vrs, len(self.target_vrs), self.values)


@dataclass
class Recording:
    names: list[str]
    rows: list[np.ndarray] = field(default_factory=list)

    def array(self) -> np.ndarray:
        """(samples, variables) array in the order of ``names``."""
        return np.array(self.rows) if self.rows else np.zeros((0, len(self.names)))

    def column(self, name: str) -> np.ndarray:
        return self.array()[:, self.names.index(name)]

    def write_csv(self, path: Path) -> None:
        data = np.array(self.rows)
        header = ",".join(f'"{name}"' for name in self.names)
        np.savetxt(path, data, delimiter=",", header=header, comments="", fmt="%.17g")


class Master:
    """Runs one SSP system; see the module docstring."""

    def __init__(self, ssp: str | Path, scenario: str | None = None, jacobi: bool = False,
                 log_level: int = 1, order: list[str] | None = None, logger_proxy: bool = True):
        """``logger_proxy=False`` leaves FMPy's process-global logger proxy alone (for a master
        inside an FMU whose host uses it); the components must then pass formatted messages, as
        the project's FMUs do."""
        self.ssp = Path(ssp)
        if not self.ssp.is_file():
            raise MasterError(f"{self.ssp}: no such SSP file")
        try:
            self.ssd = read_ssd(str(self.ssp))
            with zipfile.ZipFile(self.ssp) as archive:
                root = ET.fromstring(archive.read("SystemStructure.ssd"))
        except (zipfile.BadZipFile, KeyError, ET.ParseError) as exc:
            raise MasterError(f"{self.ssp}: not a readable SSP archive ({exc})") from None
        except Exception as exc:  # fmpy's schema validation raises a plain Exception
            raise MasterError(f"{self.ssp}: {exc}") from None
        settings = self._annotation(root)
        self.step_size = float(settings.get("stepSize", 0.1))
        self.default_scenario = settings.get("defaultScenario")
        self.scenario = scenario or self.default_scenario
        experiment = root.find("ssd:DefaultExperiment", NS)
        self.stop_time = float(experiment.get("stopTime")) if experiment is not None else None
        self.jacobi = jacobi
        self.tmp = Path(tempfile.mkdtemp(prefix="emff_master_"))
        with zipfile.ZipFile(self.ssp) as archive:
            archive.extractall(self.tmp)
        self.components: dict[str, Instance] = {}
        self.parameters: dict[str, dict] = {}
        for element in self.ssd.system.elements:
            fmu = self.tmp / element.source
            if not fmu.is_file():
                raise MasterError(f"{self.ssp}: component {element.name} refers to missing {element.source}")
            try:
                unzip = extract(str(fmu), unzipdir=str(self.tmp / "fmus" / element.name))
                self.components[element.name] = Instance(element.name, fmu, Path(unzip), log_level,
                                                         logger_proxy)
            except Exception as exc:
                raise MasterError(f"{self.ssp}: component {element.name}: cannot load {element.source}: {exc}") from None
            self.parameters[element.name] = self._bound_parameters(element)
        self.order = order or settings.get("order", "").split() or list(self.components)
        unknown = set(self.order) ^ set(self.components)
        if unknown:
            raise MasterError(f"stepping order {self.order} does not match the components {list(self.components)}")
        self.outputs: dict[str, Outputs] = {}   # by source component
        self.links = self._links()
        self.time = 0.0

    # -- set-up ------------------------------------------------------------------------------
    @staticmethod
    def _annotation(root) -> dict:
        for note in root.findall("ssd:Annotations/ssc:Annotation", NS):
            if note.get("type") == MASTER_ANNOTATION and len(note):
                return dict(note[0].attrib)
        return {}

    def _bound_parameters(self, element) -> dict:
        values = {}
        for binding in element.parameterBindings:
            source = binding.source
            if source and self.scenario and self.default_scenario:
                source = source.replace(f"resources/{self.default_scenario}/", f"resources/{self.scenario}/")
            if source:
                if not (self.tmp / source).is_file():
                    raise MasterError(f"{self.ssp}: scenario {self.scenario!r} has no parameter set {source}")
                sets = [read_ssv(str(self.tmp / source))]
            else:
                sets = binding.parameterValues
            for parameter_set in sets:
                for p in parameter_set.parameters:
                    values[p.name] = p.value
        return values

    def _links(self) -> dict[str, list[Link]]:
        grouped: dict[tuple[str, str], list[tuple[int, int]]] = {}
        for c in self.ssd.system.connections:
            src, dst = self.components[c.startElement], self.components[c.endElement]
            for inst, connector in ((src, c.startConnector), (dst, c.endConnector)):
                if connector not in inst.variables:
                    raise MasterError(f"connection {c.startElement}.{c.startConnector} -> {c.endElement}."
                                      f"{c.endConnector}: {inst.name} ({inst.md.modelName}) has no variable "
                                      f"{connector!r} (FMUs built for different formations?)")
            a, b = src.variables[c.startConnector], dst.variables[c.endConnector]
            if a.type != "Real" or b.type != "Real":
                raise MasterError(f"connection {c.startElement}.{c.startConnector} -> {c.endElement}."
                                  f"{c.endConnector}: only Real connections are supported")
            grouped.setdefault((c.startElement, c.endElement), []).append((a.valueReference, b.valueReference))
        links: dict[str, list[Link]] = {name: [] for name in self.components}
        for src in self.components:
            pairs = [(dst, grouped[(source, dst)]) for source, dst in grouped if source == src]
            if not pairs:
                continue
            outputs = Outputs(self.components[src], [[p[0] for p in group] for _, group in pairs])
            self.outputs[src] = outputs
            for (dst, group), values in zip(pairs, outputs.views):
                tvr = (fmi2ValueReference * len(group))(*[p[1] for p in group])
                links[dst].append(Link(self.components[src], self.components[dst], outputs, tvr, values))
        return links

    def _call(self, instance: Instance, what: str, function, *args):
        try:
            return function(*args)
        except FMICallException as exc:
            self._check(instance, what, exc.status)

    # -- run ---------------------------------------------------------------------------------
    def initialise(self, start_time: float = 0.0, overrides: dict[str, dict] | None = None) -> None:
        self.start_time, self.time, self.k = float(start_time), float(start_time), 0
        overrides = overrides or {}
        for name in overrides:
            if name not in self.components:
                raise MasterError(f"parameter override for unknown component {name!r}")
        for name, inst in self.components.items():
            if inst.instantiated:  # a second run: back to the instantiated state
                self._call(inst, "reset", inst.slave.reset)
                continue
            try:
                inst.slave.instantiate(False, inst.callbacks, False)
            except Exception:  # FMPy raises a plain Exception when fmi2Instantiate returns NULL
                raise MasterError(f"component {name} ({inst.md.modelName}) could not be instantiated: "
                                  f"{inst.last_error()}") from None
            inst.instantiated = True
        for name, inst in self.components.items():
            self._call(inst, "setupExperiment", inst.slave.setupExperiment, None, start_time)
            self._call(inst, "enterInitializationMode", inst.slave.enterInitializationMode)
            values = {**self.parameters[name], **overrides.get(name, {})}
            self._call(inst, "set parameters", inst.set_values, values)
        self._check_consistency()
        done = set()
        for name in [self.order[-1]] + self.order[:-1]:
            for link in self.links[name]:
                if link.source.name in done:
                    self._check(link.source, "getReal", link.outputs.pull())
                    self._check(link.target, "setReal", link.push())
            inst = self.components[name]
            self._call(inst, "exitInitializationMode", inst.slave.exitInitializationMode)
            done.add(name)

    def _check_consistency(self) -> None:
        """Components that share a formation parameter must agree on it, and on n (before step 1)."""
        seen: dict[str, tuple[str, float]] = {}
        counts: dict[str, tuple[str, int]] = {}
        for name, inst in self.components.items():
            masses = [v for v in inst.variables if re.fullmatch(r"mass\[\d+\]", v)]
            if masses:
                if counts and len(masses) != next(iter(counts.values()))[1]:
                    other, count = next(iter(counts.values()))
                    raise MasterError(f"satellite count differs: {other} has {count} satellites, {name} "
                                      f"has {len(masses)} (build all FMUs with the same --satellites)")
                counts[name] = (name, len(masses))
            for vname, var in inst.variables.items():
                if var.causality != "parameter" or vname.split("[")[0] not in SHARED_PARAMETERS:
                    continue
                getter = inst.slave.getInteger if var.type == "Integer" else inst.slave.getReal
                value = self._call(inst, f"get {vname}", getter, [var.valueReference])[0]
                if vname in seen and seen[vname][1] != value:
                    raise MasterError(f"parameter {vname} differs between components: {seen[vname][0]} = "
                                      f"{seen[vname][1]!r}, {name} = {value!r}")
                seen.setdefault(vname, (name, value))

    def step(self, h: float) -> None:
        """One communication step: Gauss-Seidel (each source's outputs read once after it stepped,
        when a later component needs them) or Jacobi (all read at the start)."""
        t = self.time
        stale = set() if self.jacobi else set(self.outputs)
        if self.jacobi:
            for outputs in self.outputs.values():
                self._check(outputs.source, "getReal", outputs.pull())
        for name in self.order:
            inst = self.components[name]
            for link in self.links[name]:
                if link.source.name in stale:
                    self._check(link.source, "getReal", link.outputs.pull())
                    stale.discard(link.source.name)
                status = link.push()
                if status > 1:
                    self._check(inst, "setReal", status)
            status = inst.do_step(inst.slave.component, t, h, fmi2True)
            if status > 1:
                self._check(inst, "doStep", status)
            if not self.jacobi:
                stale.add(name)
        self.k += 1
        self.time = self.start_time + self.k * h

    def _check(self, instance: Instance, what: str, status: int) -> None:
        if status > 1:  # above fmi2Warning
            raise MasterError(f"component {instance.name} ({instance.md.modelName}) failed in {what} at "
                              f"t = {self.time:g} s with status {STATUS[status]}: {instance.last_error()}")

    def recorder(self, variables: list[str]) -> tuple[Recording, list]:
        """Recording of ``"component.base"`` names (arrays expand to their elements)."""
        names, readers = ["time"], []
        for spec in variables:
            element, _, base = spec.partition(".")
            if element not in self.components:
                raise MasterError(f"cannot record {spec!r}: no component {element!r}")
            inst = self.components[element]
            full = inst.names(base)
            reals = [inst.variables[n] for n in full]
            names += [f"{element}.{n}" for n in full]
            readers.append((inst, reals))
        return Recording(names), readers

    def sample(self, recording: Recording, readers) -> None:
        row = [self.time]
        for inst, variables in readers:
            by_type: dict[str, list] = {}
            for v in variables:
                by_type.setdefault(v.type, []).append(v.valueReference)
            values = {}
            for kind, vrs in by_type.items():
                getter = {"Real": inst.slave.getReal, "Integer": inst.slave.getInteger,
                          "Boolean": inst.slave.getBoolean}[kind]
                values.update(zip(vrs, self._call(inst, f"get{kind}", getter, vrs)))
            row += [float(values[v.valueReference]) for v in variables]
        recording.rows.append(np.array(row))

    def run(self, stop_time: float | None = None, step_size: float | None = None,
            record: list[str] | None = None, output_interval: float | None = None,
            start_time: float = 0.0, overrides: dict | None = None, progress: bool = False) -> Recording:
        """Initialise, step to ``stop_time`` and return the recording."""
        h = float(step_size or self.step_size)
        stop = float(stop_time if stop_time is not None else self.stop_time)
        if not (h > 0.0 and np.isfinite(stop) and stop > start_time):
            raise MasterError(f"need a positive step size and stop time > start time, got h = {h}, stop = {stop}")
        steps = int(round((stop - start_time) / h))
        every = max(1, int(round((output_interval or h) / h)))
        self.initialise(start_time, overrides)
        recording, readers = self.recorder(record or [])
        self.sample(recording, readers)
        for k in range(steps):
            self.step(h)
            if (k + 1) % every == 0 or k + 1 == steps:
                self.sample(recording, readers)
            if progress and (k + 1) % max(1, steps // 200) == 0:
                done = (k + 1) / steps
                bar = "#" * int(40 * done)
                print(f"\r[{bar:<40}] {100 * done:5.1f}%  t = {self.time:9.1f} s", end="", file=sys.stderr)
        if progress:
            print(file=sys.stderr)
        return recording

    def close(self) -> None:
        for inst in self.components.values():
            if inst.instantiated:
                try:
                    inst.slave.terminate()
                except FMICallException:
                    pass
                inst.slave.freeInstance()
                inst.instantiated = False
            _INSTANCES.pop(inst.instance_name, None)
        # The FMUs' Python packages stay imported (one interpreter, one sys.modules): their folders
        # must outlive this master, so they are removed when the interpreter exits.
        atexit.register(shutil.rmtree, self.tmp, True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
