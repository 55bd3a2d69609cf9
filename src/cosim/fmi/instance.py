"""One FMU instance of the master: an FMPy ``FMU2Slave`` with its variables, its log and the
checks that turn a failed FMI call into a :class:`~cosim.errors.MasterError` naming the
component, the call, the time and the FMU's own message.

A message printed from the log is printed once: the same message again, but for its numbers (e.g. an
allocator warning at every step), is counted, and :meth:`Instance.report_repeats` prints how many
times it came and when it came last."""
from __future__ import annotations

import ctypes
import itertools
import re
from pathlib import Path

import numpy as np
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException, calloc, free
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy.logging import addLoggerProxy

from modelbase.names import base_name, is_element

from ..errors import MasterError
from ..observer.progress import echo
from .python_slave import PythonSlave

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
        self.do_step = self.function("fmi2DoStep")   # raw: the master checks the status

    def function(self, name: str):
        """The FMU's C function ``name`` (``fmi2DoStep``, …) through ctypes, its argument types as
        FMPy declared them: for the step loop, which checks the returned status itself."""
        return getattr(self.slave.dll, name)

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
        return [name for name in self.variables if is_element(name, base)]

    def names(self, base: str) -> list[str]:
        """:meth:`find`, which must find some."""
        found = self.find(base)
        if not found:
            bases = dict.fromkeys(map(base_name, self.variables))
            raise MasterError(f"component {self.name} ({self.md.modelName}) has no variable {base!r}; it has: "
                              f"{', '.join(bases)}")
        return found

    def parameter_variable(self, name: str, where: str):
        """The parameter ``name``; MasterError naming ``where`` and listing the component's
        parameters otherwise."""
        var = self.variables.get(name)
        if var is None or var.causality != "parameter":
            bases = dict.fromkeys(base_name(n) for n, v in self.variables.items() if v.causality == "parameter")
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
