"""One FMU instance of the master: an FMPy ``FMU2Slave`` with its variables, its log and the
checks that turn a failed FMI call into a :class:`~emff_system.errors.MasterError` naming the
component, the call, the time and the FMU's own message.

A message printed from the log is printed once: the same message again, but for its numbers (e.g. an
allocator warning at every step), is counted, and :meth:`Instance.report_repeats` prints how many
times it came and when it came last."""
from __future__ import annotations

import ctypes
import importlib
import itertools
import math
import re
import sys
import traceback
from pathlib import Path

import numpy as np

from fmpy import read_model_description
from fmpy.fmi1 import FMICallException, calloc, free
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy.logging import addLoggerProxy

from modelbase.fmi2_states import ERROR_STATE_ALLOWS, allowed_after_error

from .errors import MasterError
from .progress import echo

STATUS = ["OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING"]

_INSTANCES: dict[str, "Instance"] = {}  # FMPy's logger proxy is process-global: dispatch by instance name
_COUNTER = itertools.count()
NUMBER = re.compile(r"(?<![\w.])[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")   # not the 2 of "m2"


def _dispatch_log(env, instance_name, status, category, message):
    instance = _INSTANCES.get(instance_name.decode("utf-8", "replace"))
    if instance is not None:
        instance.log(status, message)


_LOGGER = fmi2CallbackLoggerTYPE(_dispatch_log)


def _dispatch_unformatted(env, instance_name, status, category, message):
    """Without FMPy's proxy: the project's FMUs pass their text as the format, '%' doubled."""
    _dispatch_log(env, instance_name, status, category, message.replace(b"%%", b"%"))


_LOGGER_UNFORMATTED = fmi2CallbackLoggerTYPE(_dispatch_unformatted)


def typed(kind: str, value):
    """``value`` (a Python bool, int or float) as a value of the FMI type ``kind``: a Real takes an
    int or a float, an Integer an int or a whole float within 32 bits, a Boolean a bool. ValueError
    saying why otherwise (to follow the value in a message)."""
    if kind == "Real" and isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
        return float(value)
    if kind == "Integer" and isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
        if float(value).is_integer() and -2**31 <= value < 2**31:
            return int(value)
        raise ValueError("is not an Integer value (a whole number within 32 bits)")
    if kind == "Boolean" and isinstance(value, (bool, np.bool_)):
        return bool(value)
    if kind not in ("Real", "Integer", "Boolean"):
        raise ValueError(f"has type {kind}: the master sets Real, Integer and Boolean parameters only")
    raise ValueError(f"({type(value).__name__}) is not a {kind} value")


def unit(variable) -> str | None:
    """A variable's unit, its own or its declared type's."""
    return variable.unit or (variable.declaredType.unit if variable.declaredType is not None else None)


class PythonSlave:
    """A component FMU of the project run in-process: its Python slave object (the class the FMU's
    ``resources/slavemodule.txt`` names, the same adapter code, the same cores) called directly,
    with the subset of FMPy's ``FMU2Slave`` the master uses and the statuses pythonfmu and the
    shim (:mod:`fmi_adapter`'s ``shim_fmi2.c``) would return: a call during which the slave logged
    an error returns fmi2Error, an exception fmi2Fatal (after which every call is refused), a
    failed call leaves the instance in the error state in which the calls FMI 2.0 forbids there
    (:mod:`modelbase.fmi2_states`) are refused until an FMU state is set or the instance is reset;
    the shim's ``doStep`` argument checks.
    Messages reach the instance's logger as the shim passes them (OK-status ones dropped:
    the master instantiates with logging off). For a master inside the same Python process as
    the FMU's package (the scenario FMUs), which thus saves pythonfmu's C++/Python bridge and
    the ctypes calls."""

    def __init__(self, unzip_dir: Path, md, instance_name: str, log):
        self.resources = str(unzip_dir / "resources")
        self.model_identifier = md.coSimulation.modelIdentifier
        self.instance_name, self.log = instance_name, log
        self.cls = None   # imported at the first instantiation, as pythonfmu does
        self.slave = None
        self.failed: str | None = None   # the shim's error state: why
        self.fatal = False

    # -- calls as FMPy's wrappers make them: raise FMICallException above fmi2Warning ------------
    def _call(self, what: str, work):
        status, result = self.status(what, work)
        if status > 1:
            raise FMICallException(what, status)
        return result

    def status(self, what: str, work) -> tuple[int, object]:
        """``work()`` as the FMI call ``what``: (status, result)."""
        if self.fatal:
            self.log(3, f"{what}: refused: the instance had a fatal error; only fmi2FreeInstance is allowed".encode())
            return 3, None
        if self.failed is not None and not allowed_after_error(what):
            return self._refuse(what, f"refused: the instance is in the error state since \"{self.failed}\"; only "
                                      f"{ERROR_STATE_ALLOWS} are allowed"), None
        try:
            result = work()
        except Exception as exc:
            return self._fatal(what, exc), None
        return self._settle(what, result), result

    def _fatal(self, what: str, exc: Exception) -> int:
        """pythonfmu's answer to an exception: fmi2Fatal, with the exception's text."""
        self.fatal = True
        self.log(4, f"{what}: {type(exc).__name__}: {exc}\n{traceback.format_exc()}".encode())
        return 4

    def _settle(self, what: str, result) -> int:
        """The status of a call that returned ``result``: fmi2Error if it logged an error or
        returned False (entering the error state), else fmi2OK."""
        errors = self._drain()
        if errors or result is False:
            if self.failed is None:
                self.failed = errors[0] if errors else f"{what} returned status 2"
            return 3
        return 0

    def _refuse(self, what: str, why: str) -> int:
        text = f"{what}: {why}"
        if self.failed is None:
            self.failed = text[:500]
        self.log(3, text.encode())
        return 3

    def _drain(self) -> list[str]:
        """Pass the slave's queued messages on; return the error messages among them."""
        queue = self.slave.log_queue
        errors = []
        if queue:
            for message in list(queue):
                status = int(message.status)
                if status >= 3:
                    errors.append(message.msg[:500])
                if status > 0:
                    self.log(status, message.msg.encode("utf-8", "replace"))
            queue.clear()
        return errors

    def instantiate(self, visible=False, callbacks=None, loggingOn=False):
        if self.cls is None:
            module_name = (Path(self.resources) / "slavemodule.txt").read_text().strip()
            if self.resources not in sys.path:
                sys.path.insert(0, self.resources)
            self.cls = getattr(importlib.import_module(module_name), self.model_identifier)
        self.slave = self.cls(instance_name=self.instance_name, resources=self.resources, visible=visible)
        self.failed, self.fatal = None, False
        self.component = self

    def reset(self):
        self._call("fmi2Reset", lambda: self.instantiate())

    def setupExperiment(self, tolerance=None, startTime=0.0, stopTime=None):
        self._call("fmi2SetupExperiment", lambda: self.slave.setup_experiment(startTime, stopTime, tolerance))

    def enterInitializationMode(self):
        self._call("fmi2EnterInitializationMode", self.slave.enter_initialization_mode)

    def exitInitializationMode(self):
        self._call("fmi2ExitInitializationMode", self.slave.exit_initialization_mode)

    def terminate(self):
        self._call("fmi2Terminate", self.slave.terminate)

    def freeInstance(self):
        self.slave = None

    def getReal(self, vr):
        return self._call("fmi2GetReal", lambda: self.slave.get_real(list(vr)))

    def getInteger(self, vr):
        return self._call("fmi2GetInteger", lambda: self.slave.get_integer(list(vr)))

    def getBoolean(self, vr):
        return self._call("fmi2GetBoolean", lambda: self.slave.get_boolean(list(vr)))

    def setReal(self, vr, value):
        self._call("fmi2SetReal", lambda: self.slave.set_real(list(vr), list(value)))

    def setInteger(self, vr, value):
        self._call("fmi2SetInteger", lambda: self.slave.set_integer(list(vr), list(value)))

    def setBoolean(self, vr, value):
        self._call("fmi2SetBoolean", lambda: self.slave.set_boolean(list(vr), list(value)))

    def getFMUstate(self):
        return self._call("fmi2GetFMUstate", self.slave._get_fmu_state)

    def serializeFMUstate(self, state):
        return self._call("fmi2SerializeFMUstate", lambda: self.cls._fmu_state_to_bytes(state))

    def deSerializeFMUstate(self, serializedState, state=None):
        return self._call("fmi2DeSerializeFMUstate", lambda: self.cls._fmu_state_from_bytes(bytes(serializedState)))

    def setFMUstate(self, state):
        def restore():
            self.failed = None   # the shim leaves the error state with a state set
            self.slave._set_fmu_state(state)
        self._call("fmi2SetFMUstate", restore)

    def freeFMUstate(self, state):
        pass

    # -- the master's step loop: statuses, no exceptions --------------------------------------------
    def do_step(self, component, t: float, h: float, no_set_prior=True) -> int:
        """``fmi2DoStep`` (the shim's argument checks first); the FMI status."""
        if self.failed is not None or self.fatal or not (math.isfinite(t) and math.isfinite(h) and h > 0.0
                                                           and math.isfinite(t + h) and t + h != t):
            return self.status("fmi2DoStep", lambda: self._refused_step(t, h))[0]
        return self._fast("fmi2DoStep", self.slave.do_step, t, h)

    def _fast(self, what: str, method, *args) -> int:
        """:meth:`status` of ``method(*args)`` for the calls of the step loop (no refusal to check:
        their callers did), the FMI status."""
        try:
            result = method(*args)
        except Exception as exc:
            return self._fatal(what, exc)
        return self._settle(what, result) if result is False or self.slave.log_queue else 0

    def _refused_step(self, t: float, h: float):
        why = (f"currentCommunicationPoint = {t:g} s must be finite" if not math.isfinite(t) else
               f"communicationStepSize = {h:g} s must be finite and positive" if not (math.isfinite(h) and h > 0.0)
               else f"currentCommunicationPoint + communicationStepSize = {t:g} + {h:g} s must be finite and after "
                    f"currentCommunicationPoint")
        self._refuse("fmi2DoStep", why)
        return False

    def get_into(self, vrs: list[int], out: np.ndarray) -> int:
        """``fmi2GetReal`` of ``vrs`` into the float array ``out``; the FMI status."""
        if self.fatal:
            return self.status("fmi2GetReal", lambda: None)[0]
        return self._fast("fmi2GetReal", self.slave.get_real_into, vrs, out)

    def set_from(self, vrs: list[int], values: np.ndarray) -> int:
        """``fmi2SetReal`` of ``vrs`` to ``values``; the FMI status."""
        if self.fatal or self.failed is not None:
            return self.status("fmi2SetReal", lambda: None)[0]
        return self._fast("fmi2SetReal", self.slave.set_real, vrs, values)


class Instance:
    """One component: an FMU2Slave with its variables and log. Messages at ``log_level`` or above
    are also printed to stderr, each once (see the module docstring); ``clock``, when set, gives the
    system's time (s) for the repeat counts. ``logger_proxy=False`` leaves FMPy's process-global
    logger proxy alone (the FMU must then pass formatted messages, as the project's FMUs do)."""

    def __init__(self, name: str, unzip_dir: Path, log_level: int, logger_proxy: bool = True,
                 in_process: bool = False):
        """``unzip_dir``: the extracted FMU. Raises MasterError for an FMU the master cannot run
        (not FMI 2.0, no co-simulation) and FMPy's exceptions for one it cannot read.
        ``in_process``: run the project FMU's Python slave directly (:class:`PythonSlave`)."""
        self.name = name
        self.md = read_model_description(str(unzip_dir))
        if self.md.fmiVersion != "2.0" or self.md.coSimulation is None:
            what = f"an FMI {self.md.fmiVersion} FMU" if self.md.fmiVersion != "2.0" else "not a co-simulation FMU"
            raise MasterError(f"{self.md.modelName} is {what}: the master runs FMI 2.0 co-simulation FMUs")
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.messages: list[tuple[int, str]] = []
        self.log_level = log_level
        self.repeats: dict[tuple[int, str], list] = {}   # (status, text with numbers masked) → [count, last t]
        self.clock = None
        self.instance_name = f"{name}#{next(_COUNTER)}"
        self.instantiated = False
        self.initialised = False   # left Initialization Mode since it was instantiated or reset
        if in_process:
            self.callbacks = None
            self.slave = PythonSlave(unzip_dir, self.md, self.instance_name, self.log)
            self.do_step = self.slave.do_step
            return
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = _LOGGER if logger_proxy else _LOGGER_UNFORMATTED
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        if logger_proxy:  # formats variadic messages; one target per process (the last one set)
            addLoggerProxy(ctypes.byref(self.callbacks))
        _INSTANCES[self.instance_name] = self
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=str(unzip_dir),
                               modelIdentifier=self.md.coSimulation.modelIdentifier,
                               instanceName=self.instance_name)
        self.do_step = self.slave._functions["fmi2DoStep"]  # raw: the master checks the status

    def log(self, status, message):
        text = message.decode("utf-8", "replace")
        self.messages.append((status, text))
        if status < self.log_level:
            return
        key = (status, NUMBER.sub("#", text))
        if key in self.repeats:
            self.repeats[key][0] += 1
            self.repeats[key][1] = self.clock() if self.clock else None
        else:
            self.repeats[key] = [0, None]
            echo(f"[{STATUS[status]}] {self.name}: {text}")

    def report_repeats(self) -> None:
        """Print how often each printed message came again since it was printed, and forget."""
        for (status, masked), (count, last) in self.repeats.items():
            if count:
                when = "" if last is None else f" (last at t = {last:g} s)"
                echo(f"[{STATUS[status]}] {self.name}: ... repeated {count} more time{'s' * (count > 1)}{when}: "
                     f"{masked}")
        self.repeats.clear()

    def last_error(self) -> str:
        errors = [text for status, text in self.messages if status >= 3]  # error and fatal
        return errors[-1] if errors else "(the FMU logged no message)"

    def check(self, what: str, status: int, time: float) -> None:
        """Raise for a status above fmi2Warning returned by ``what`` at ``time`` (s)."""
        if status > 1:
            raise MasterError(f"component {self.name} ({self.md.modelName}) failed in {what} at t = {time:g} s "
                              f"with status {STATUS[status]}: {self.last_error()}")

    def call(self, what: str, time: float, function, *args):
        """``function(*args)`` (an FMPy wrapper, which raises on a failed status), checked."""
        try:
            return function(*args)
        except FMICallException as exc:
            self.check(what, exc.status, time)

    def find(self, base: str) -> list[str]:
        """Structured names ``base[...]`` (or ``base`` itself) in model-description order, or []."""
        if base in self.variables:
            return [base]
        pattern = re.compile(rf"{re.escape(base)}\[[\d,]+\]$")
        return [name for name in self.variables if pattern.match(name)]

    def names(self, base: str) -> list[str]:
        """:meth:`find`, which must find some."""
        found = self.find(base)
        if not found:
            bases = dict.fromkeys(name.partition("[")[0] for name in self.variables)
            raise MasterError(f"component {self.name} ({self.md.modelName}) has no variable {base!r}; it has: "
                              f"{', '.join(bases)}")
        return found

    def parameter_variable(self, name: str, where: str):
        """The parameter ``name``; MasterError naming ``where`` and listing the component's
        parameters otherwise."""
        var = self.variables.get(name)
        if var is None or var.causality != "parameter":
            bases = dict.fromkeys(n.partition("[")[0] for n, v in self.variables.items() if v.causality == "parameter")
            raise MasterError(f"{where}: {self.name} ({self.md.modelName}) has no parameter {name!r}; its parameters: "
                              f"{', '.join(bases)}")
        return var

    def parameter(self, name: str, value, where: str):
        """``value`` (bool, int or float) for the parameter ``name``, converted to its type;
        MasterError naming ``where`` the value comes from otherwise."""
        var = self.variables.get(name)
        who = f"{self.name} ({self.md.modelName})"
        if var is None:
            raise MasterError(f"{where}: {who} has no variable {name!r}")
        if var.causality != "parameter":
            raise MasterError(f"{where}: {self.name}.{name} is an {var.causality} of {self.md.modelName}, not a "
                              f"parameter: only parameters take values"
                              + (" (inputs come from connections)" if var.causality == "input" else ""))
        try:
            return typed(var.type, value)
        except ValueError as exc:
            raise MasterError(f"{where}: {self.name}.{name} = {value!r} {exc}") from None

    def set_values(self, values: dict) -> None:
        """Set parameters to values of their types (see :meth:`parameter`)."""
        setters = {"Real": self.slave.setReal, "Integer": self.slave.setInteger, "Boolean": self.slave.setBoolean}
        for name, value in values.items():
            setters[self.variables[name].type]([self.variables[name].valueReference], [value])

    def get_values(self, names: list[str], time: float) -> list:
        """The values of variables ``names`` in that order, one get call per type (``time``, s,
        for the error message)."""
        variables = [self.variables[name] for name in names]
        by_type: dict[str, list] = {}
        for v in variables:
            by_type.setdefault(v.type, []).append(v.valueReference)
        values = {}
        for kind, vrs in by_type.items():
            getter = {"Real": self.slave.getReal, "Integer": self.slave.getInteger,
                      "Boolean": self.slave.getBoolean}[kind]
            values.update(zip(((kind, vr) for vr in vrs), self.call(f"get{kind}", time, getter, vrs)))
        return [values[(v.type, v.valueReference)] for v in variables]

    def detach(self) -> None:
        """Stop taking the FMU's log messages (after ``fmi2FreeInstance``); report the repeats."""
        _INSTANCES.pop(self.instance_name, None)
        self.report_repeats()
