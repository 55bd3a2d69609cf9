"""A fixed-step co-simulation master for SSP 1.0 systems, built on FMPy's ``FMU2Slave``.

* reads the ``.ssp`` (:mod:`cosim.ssp.read`), loads the FMUs (:mod:`cosim.fmi.instance`),
  applies each component's parameter values for the chosen scenario;
* checks what it is given before anything runs (:mod:`cosim.algorithm.checks`): the archive, the
  SSD's connectors, connections and bound values against the FMUs, the inputs left unconnected,
  against the role contracts the caller hands in (:class:`~cosim.algorithm.contracts.Contract`);
  before the first step, that the components agree on the shared parameters the SSP's
  annotation names (same elements, same finite values);
* initialises consistently: the components leave initialisation mode in the order last, first,
  second, … of the stepping order (the last, e.g. a plant holding the state, first), each after
  its inputs were set from the outputs of components already initialised, so that the first
  step sees the real initial state and not zeros;
* steps Gauss-Seidel in the SSP's order (each component reads the outputs its sources have just
  produced) or, optionally, Jacobi (every input from the outputs at the start of the step, a
  one-step delay per link); per step one ``fmi2GetReal`` per source of its connected outputs
  (when a later component needs them) and one ``fmi2SetReal`` per target of all its connected
  inputs, the unconnected ones never read nor set (:mod:`cosim.algorithm.links`);
* records named variables at every output interval (:mod:`cosim.observer.recording`), and reports
  an FMU error with the component's name, the call, the time and the FMU's own log message.

Time is ``start_time + k·h`` from a step count; :meth:`Master.rebase` restarts the count (a caller
stepping by other sizes keeps the time exact that way). :meth:`Master.get_state` and
:meth:`Master.set_state` save and restore the whole system (each component's serialised FMU
state, :mod:`cosim.algorithm.state`, and the master's time).
"""
from __future__ import annotations

import atexit
import shutil
import sys
import tempfile
import zipfile
from ctypes import memmove
from pathlib import Path
from typing import Callable

import numpy as np
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2True

from modelbase.names import base_name

from ..errors import MasterError, one_line
from ..fmi.instance import Instance
from ..observer.progress import Progress
from ..observer.recording import Probe, Recording
from ..ssp.read import UNREADABLE, Binding, check_order, extract, read_ssp
from . import state
from .checks import SystemCheck, check_shared_parameters
from .contracts import Contract
from .links import link, schedule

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


class Master:
    """Runs one SSP system; see the module docstring."""

    def __init__(self, ssp: str | Path, scenario: str | None = None, jacobi: bool = False,
                 log_level: int = 1, order: list[str] | None = None, logger_proxy: bool = True,
                 in_process: bool = False, unshared: tuple[str, ...] = (),
                 contracts: dict[str, Contract] | None = None):
        """``logger_proxy=False`` leaves FMPy's process-global logger proxy alone (for a master
        inside an FMU whose host uses it); the components must then pass formatted messages, as
        the project's FMUs do. ``in_process=True`` runs the components' Python slaves directly
        (:class:`~cosim.fmi.python_slave.PythonSlave`: the project's FMUs, whose packages this
        Python can import) instead of through their binaries, with the same results. ``unshared``
        names shared parameters the components may hold different values of (a campaign's plant
        truth against the controller's model). ``contracts``: the role contract of each component
        that has one, by component name. The master's own info and warning lines (:attr:`notes`,
        :attr:`warnings`) also go to stderr when ``log_level`` ≤ 1. A constructor that fails
        removes what it extracted."""
        self.ssp = Path(ssp)
        self.log_level = log_level
        self.components: dict[str, Instance] = {}
        self.imported = False   # whether a component was instantiated (see :meth:`close`)
        self.recording: Recording | None = None   # the last run's (:meth:`run`)
        self.tmp = Path(tempfile.mkdtemp(prefix="emff_master_"))
        _FOLDERS.add(self.tmp)
        try:
            self._load(scenario, jacobi, order, logger_proxy, in_process, contracts or {})
            self.shared_parameters = tuple(p for p in self.shared_parameters if p not in unshared)
        except BaseException:
            self.close()
            raise

    def _load(self, scenario, jacobi, order, logger_proxy, in_process, contracts) -> None:
        system = read_ssp(self.ssp, scenario, self.tmp)
        self.scenario, self.stop_time, self.step_size = system.scenario, system.stop_time, system.step_size
        self.shared_parameters = system.shared_parameters
        self.jacobi = jacobi
        bindings: dict[str, dict[str, Binding]] = {}
        for number, component in enumerate(system.components):
            self.components[component.name] = self._instance(component, self.tmp / "fmus" / str(number),
                                                             logger_proxy, in_process)
            bindings[component.name] = {b.name: b for b in component.bindings}   # the last binding counts
        self.order = list(order or system.order)
        if order:
            check_order(self.order, list(self.components), "stepping order")
        checks = SystemCheck(self.ssp, self.components, contracts, system.open_inputs)
        self.notes = checks.notes   # info lines: optional variables a component lacks
        self.warnings = checks.warnings   # warning lines: inputs left unconnected that the SSP does not declare open
        checks.connectors(system.components)
        connections = checks.present(system.connections, bindings)
        self._say("info", self.notes)
        self.parameters: dict[str, dict] = checks.bindings(bindings)   # component -> variable -> value, typed
        checks.connections(connections)
        self._say("warning", self.warnings)
        self.outputs, self.inputs = link(connections, self.components)   # by source, by target component
        self.plan = schedule(self.order, self.components, self.outputs, self.inputs, jacobi)
        self.time = 0.0

    def _instance(self, component, unzip: Path, logger_proxy: bool, in_process: bool) -> Instance:
        """The component's FMU, extracted into ``unzip`` and loaded (not instantiated)."""
        where = f"{self.ssp}: component {component.name}: {component.source}"
        try:
            with zipfile.ZipFile(component.fmu) as fmu:
                extract(where, fmu, unzip)
        except MasterError:   # a member refused by extract (a RuntimeError, as some of UNREADABLE): its own line
            raise
        except UNREADABLE as exc:
            raise MasterError(f"{where} is not an FMU ({one_line(exc)})") from None
        if not (unzip / "modelDescription.xml").is_file():
            raise MasterError(f"{where} is not an FMU (no modelDescription.xml)")
        try:
            return Instance(component.name, unzip, self.log_level, logger_proxy, in_process)
        except MasterError as exc:
            raise MasterError(f"{where}: {exc}") from None
        except Exception as exc:   # FMPy raises plain Exceptions (schema, binaries, platform)
            raise MasterError(f"{where} cannot be loaded: {one_line(exc).replace(f'{unzip}/', '')}") from None

    def _say(self, kind: str, lines: list[str]) -> None:
        """Print the master's own ``kind`` ("info", "warning") lines (log level ≤ 1)."""
        if self.log_level <= 1:
            for line in lines:
                print(f"{kind}: {line}", file=sys.stderr)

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
        self._instantiate()
        for name, inst in self.components.items():
            inst.call("setupExperiment", self.time, inst.slave.setupExperiment, None, start_time)
            inst.call("enterInitializationMode", self.time, inst.slave.enterInitializationMode)
            inst.call("set parameters", self.time, inst.set_values,
                      {**self.parameters[name], **overrides.get(name, {})})
        check_shared_parameters(self.shared_parameters, self.components, self.time)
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

    def _instantiate(self) -> None:
        """Instantiate every component, or reset those instantiated (a second run)."""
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

    def _shared(self, overrides: dict[str, dict]) -> dict[str, dict]:
        """``overrides`` with each value of a shared parameter (e.g. ``plant.ac_frequency``) also set
        on every other component that declares it and is not given its own: one value feeds all."""
        shared = {name: dict(values) for name, values in overrides.items()}
        for name, values in overrides.items():
            for variable, value in values.items():
                if base_name(variable) not in self.shared_parameters:
                    continue
                for other, inst in self.components.items():
                    var = inst.variables.get(variable)
                    if (other != name and var is not None and var.causality == "parameter"
                            and variable not in overrides.get(other, {})):
                        shared.setdefault(other, {})[variable] = value
        return shared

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
        (:func:`~cosim.algorithm.state.save`) and the master's time."""
        return {"time": [self.start_time, self.k, self.time], "components": state.save(self.components, self.time)}

    def set_state(self, saved: dict) -> None:
        """Restore a :meth:`get_state` of this system (instantiated components, e.g. after
        :meth:`initialise`)."""
        state.restore(self.components, saved["components"], self.time)
        start_time, k, time = saved["time"]
        self.start_time, self.k, self.time = float(start_time), int(k), float(time)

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
        """Terminate (those out of Initialization Mode) and free the components (idempotent); remove
        the extraction folder now if no component was instantiated, else at interpreter exit (see
        :data:`_FOLDERS`). Not while a step is running (the components are gone after it)."""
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
