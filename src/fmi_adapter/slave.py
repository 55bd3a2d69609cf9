"""Base class of the project's pythonfmu slaves: variable table, lifecycle, time, errors, FMU state.

Subclass contract:

1. ``__init__``: call ``super().__init__(**kwargs)``, then register the parameters from the
   core's declarations (``self.table.parameters(SomeParams, self.n)``) and create and register
   the input and output arrays on ``self.table`` (a :class:`~fmi_adapter.variables.VariableTable`);
   ``self.n`` and ``self.config`` come from the build configuration.
2. ``_initialise()``: build the core's parameter records from the values the host set, validate
   them (their ``validate()`` raises the :class:`~orbit_plant.errors.ModelInputError` naming the
   parameter) and compute the initial outputs (``exitInitializationMode``).
3. ``_step(t, h)``: advance from communication point ``t`` (the FMU's own ``t0 + k·h``) by ``h``;
   every input array is finite by then (checked for all of them at once).
4. Optionally ``_internal_state()`` / ``_restore_internal(state)``: JSON-serialisable internal
   state beyond the FMI variables, for ``fmi2GetFMUstate``/``fmi2SetFMUstate``.

Real array elements are read and written in bulk (``get_real``/``set_real`` with cached plans
instead of one Python getter per value). Errors are raised as exceptions inside 2 and 3; :class:`~fmi_adapter.lifecycle.Guard` turns them
into logged ``fmi2Error`` results and keeps the instance's last good outputs.
"""
from __future__ import annotations

from pythonfmu import Fmi2Slave

from orbit_plant.errors import ModelInputError

from .blas import limit_blas_threads
from .build_config import read_build_config
from .lifecycle import Guard, StepClock
from .variables import VariableTable


class EmffSlave(Fmi2Slave):
    """Shared lifecycle; see the module docstring for what subclasses provide."""

    author = "EMFF-FMI developers"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        limit_blas_threads()
        self.config = read_build_config(self.resources)
        self.n = int(self.config["satellites"])
        self.table = VariableTable(self)
        self.clock = StepClock()
        self.guard = Guard(self)
        self.initialised = False

    def get_real(self, vrs):
        plan = self.table.plan(vrs)
        if plan is None:
            return super().get_real(vrs)
        out = []
        for view, start, stop in plan:
            out += view[start:stop].tolist()
        return out

    def set_real(self, vrs, values):
        plan = self.table.plan(vrs)
        if plan is None:
            return super().set_real(vrs, values)
        position = 0
        for view, start, stop in plan:
            end = position + stop - start
            view[start:stop] = values[position:end]
            position = end

    def to_xml(self, model_options=dict()):
        return self.table.complete_model_description(super().to_xml(model_options))

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.clock = StepClock(start_time)

    def exit_initialization_mode(self):
        if self.guard.run("exitInitializationMode", self._initialise):
            self.initialised = True

    def do_step(self, current_time, step_size):
        return self.guard.run("doStep", lambda: self._advance(current_time, step_size))

    def _advance(self, current_time, step_size):
        if not self.initialised:
            raise ModelInputError("doStep before a successful exitInitializationMode")
        t = self.clock.begin(current_time, step_size)
        self.table.check_inputs()
        self._step(t, step_size)
        self.clock.end()

    def _initialise(self):
        raise NotImplementedError

    def _step(self, t: float, h: float):
        raise NotImplementedError

    def _internal_state(self) -> dict:
        return {}

    def _restore_internal(self, state: dict) -> None:
        pass

    def _get_fmu_state(self):
        state = super()._get_fmu_state()
        state["_lifecycle"] = {"clock": self.clock.state(), "error": self.guard.error,
                               "initialised": self.initialised, "internal": self._internal_state()}
        return state

    def _set_fmu_state(self, state):
        state = dict(state)
        lifecycle = state.pop("_lifecycle")
        super()._set_fmu_state(state)
        self.clock.restore(lifecycle["clock"])
        self.guard.error = lifecycle["error"]
        self.initialised = lifecycle["initialised"]
        self._restore_internal(lifecycle["internal"])
