"""A small FMPy-based driver for tests: instantiate an FMU, set values by name, step, read arrays."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from ctypes import byref

from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy.fmi1 import calloc, free
from fmpy.logging import addLoggerProxy

from modelbase.names import element_names


class Driver:
    """One co-simulation instance of an FMU with by-name access to structured array variables."""

    def __init__(self, fmu: Path, instance_name: str = "instance", unzip_dir: str | None = None):
        self.md = read_model_description(str(fmu))
        self.unzip_dir = unzip_dir or extract(str(fmu))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.messages: list[tuple[int, str]] = []
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzip_dir,
                               modelIdentifier=self.md.coSimulation.modelIdentifier,
                               instanceName=instance_name)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(self._log)
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(self.callbacks))
        self.slave.instantiate(loggingOn=False, callbacks=self.callbacks)

    def _log(self, env, instance, status, category, message):
        self.messages.append((status, message.decode("utf-8")))

    def errors(self) -> str:
        return "\n".join(text for status, text in self.messages if status >= 3)

    def set(self, values: dict) -> None:
        for name, value in values.items():
            var = self.vars[name]
            if var.type == "Real":
                self.slave.setReal([var.valueReference], [float(value)])
            elif var.type == "Integer":
                self.slave.setInteger([var.valueReference], [int(value)])
            else:
                self.slave.setBoolean([var.valueReference], [bool(value)])

    def set_array(self, base: str, array: np.ndarray) -> None:
        array = np.asarray(array, dtype=float)
        refs = [self.vars[full].valueReference for full in element_names(base, array.shape)]
        self.slave.setReal(refs, list(array.ravel()))

    def get_array(self, base: str, shape: tuple[int, ...]) -> np.ndarray:
        refs = [self.vars[full].valueReference for full in element_names(base, shape)]
        return np.array(self.slave.getReal(refs)).reshape(shape)

    def get(self, name: str):
        var = self.vars[name]
        getter = {"Real": self.slave.getReal, "Integer": self.slave.getInteger,
                  "Boolean": self.slave.getBoolean}[var.type]
        return getter([var.valueReference])[0]

    def initialise(self, start_time: float = 0.0, values: dict | None = None) -> None:
        self.slave.setupExperiment(startTime=start_time)
        self.slave.enterInitializationMode()
        if values:
            self.set(values)
        self.slave.exitInitializationMode()

    def free(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()
