"""The in-process slave of a project FMU: its pythonfmu slave object called directly, with the
subset of FMPy's ``FMU2Slave`` that :class:`~cosim.fmi.instance.Instance` and the master use."""
from __future__ import annotations

import importlib
import math
import sys
import traceback
from pathlib import Path

import numpy as np
from fmpy.fmi1 import FMICallException

from modelbase.fmi2_states import ERROR_STATE_ALLOWS, allowed_after_error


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
