"""Base class of the project's pythonfmu slaves: variable table, lifecycle, time, errors, FMU state.

Subclass contract:

1. ``__init__``: call ``super().__init__(**kwargs)``, then register the parameters from the
   core's declarations (``self.table.parameters(SomeParams, self.n)``) and create and register
   the input and output arrays on ``self.table`` (a :class:`~fmi_adapter.variables.VariableTable`);
   ``self.n`` and ``self.config`` come from the build configuration.
2. ``_initialise()``: build the core's parameter records from the values the host set, validate
   them (their ``validate()`` raises the :class:`~modelbase.errors.ModelInputError` naming the
   parameter) and compute the initial outputs. Repeatable: it runs at ``exitInitializationMode``
   and, in Initialization Mode, at a get of an output (see below).
3. ``_step(t, h)``: advance from communication point ``t`` (the FMU's own ``t0 + k·h``) by ``h``;
   every input array is finite by then (checked for all of them at once).
4. Optionally ``_internal_state()`` / ``_restore_internal(state)``: JSON-serialisable internal
   state beyond the FMI variables, for ``fmi2GetFMUstate``/``fmi2SetFMUstate``.

Outputs are valid in Initialization Mode: a ``getReal``/``getInteger``/``getBoolean`` that asks for
an output runs ``_initialise()`` first if a value was set (or the mode entered) since it last ran,
so the outputs hold what ``exitInitializationMode`` would give with the current parameters and
inputs; ``exitInitializationMode`` then reuses that result unless a value changed since. A model
error found there (a bad parameter) is logged as a warning naming it and the outputs keep their
last values: the call succeeds, since a host may set parameters one at a time through invalid
combinations and FMI 2.0 allows no further calls after an fmi2Error; ``exitInitializationMode``
reports the same message as the error.

Real array elements are read and written in bulk (``get_real``/``set_real`` with cached plans
instead of one Python getter per value). Errors are raised as exceptions inside 2 and 3; :class:`~fmi_adapter.lifecycle.Guard` turns them
into logged ``fmi2Error`` results and keeps the instance's last good outputs.

Outputs are never non-finite with status OK: after every ``_initialise()`` and ``_step`` every
output is checked (:class:`~fmi_adapter.lifecycle.OutputCheck`); a non-finite one is an error
naming it, and the outputs go back to their last good values.

FMU states (``fmi2GetFMUstate`` and its serialized form: a fixed header, then JSON) hold every variable by name, the
parameters in effect (those of the last successful initialisation, whatever a host set since), the
lifecycle and the subclass's internal state, with the model's identity (model name, GUID, n) and
:data:`STATE_VERSION`. ``fmi2SetFMUstate`` checks the identity, the variables (names, types) and the
lifecycle before changing anything, then restores; the subclass checks its internal part with
:mod:`fmi_adapter.fmu_state`'s :func:`state_fields` and :func:`state_array` and validates the restored parameters as
``_initialise()`` does. A refused state is an ``fmi2Error`` that leaves the instance failed until a
good state is set.
"""
from __future__ import annotations

import re
import traceback
from pathlib import Path

import numpy as np
from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Causality, Fmi2Status

from modelbase.errors import ModelError, ModelInputError

from .blas import limit_blas_threads
from .build_config import read_build_config
from .fmu_state import LIFECYCLE, STATE_VERSION, check_state, state_from_bytes, state_to_bytes
from .lifecycle import Guard, OutputCheck, StepClock
from .variables import VariableTable


# What a get in Initialization Mode finds (``EmffSlave._initial``); None outside that mode.
STALE, FAILED, VALID = "stale", "failed", "valid"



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
        self._initial: str | None = None     # STALE, FAILED or VALID in Initialization Mode
        self._output_vrs: frozenset[int] = frozenset()
        self._output_check: OutputCheck | None = None
        self._applied: dict = {}   # parameter values of the last successful initialisation
        self._guid: str | None = None

    @property
    def outputs(self) -> OutputCheck:
        """The check of every output (built at first use: subclasses register outputs after ``__init__``)."""
        if self._output_check is None:
            self._output_check = OutputCheck(self)
        return self._output_check

    def get_real(self, vrs):
        if self._initial is STALE:
            self._initial_outputs("getReal", vrs)
        plan = self.table.plan(vrs)
        if plan is None:
            return super().get_real(vrs)
        if len(plan) == 1:
            view, start, stop = plan[0]
            return view[start:stop].tolist()
        out = []
        for view, start, stop in plan:
            out += view[start:stop].tolist()
        return out

    def get_real_into(self, vrs, out: np.ndarray) -> None:
        """:meth:`get_real` into the float array ``out`` (one element per value reference), for
        a master calling the slave in-process (no list built)."""
        if self._initial is STALE:
            self._initial_outputs("getReal", vrs)
        plan = self.table.plan(vrs)
        if plan is None:
            out[:] = super().get_real(vrs)
            return
        position = 0
        for view, start, stop in plan:
            end = position + stop - start
            out[position:end] = view[start:stop]
            position = end

    def get_integer(self, vrs):
        if self._initial is STALE:
            self._initial_outputs("getInteger", vrs)
        return super().get_integer(vrs)

    def get_boolean(self, vrs):
        if self._initial is STALE:
            self._initial_outputs("getBoolean", vrs)
        return super().get_boolean(vrs)

    def set_real(self, vrs, values):
        if self._initial is not None:
            self._initial = STALE
        plan = self.table.plan(vrs)
        if plan is None:
            return super().set_real(vrs, values)
        position = 0
        for view, start, stop in plan:
            end = position + stop - start
            view[start:stop] = values[position:end]
            position = end

    def set_integer(self, vrs, values):
        if self._initial is not None:
            self._initial = STALE
        super().set_integer(vrs, values)

    def set_boolean(self, vrs, values):
        if self._initial is not None:
            self._initial = STALE
        super().set_boolean(vrs, values)

    def to_xml(self, model_options=dict()):
        return self.table.complete_model_description(super().to_xml(model_options))

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.clock = StepClock(start_time)
        if self._initial is not None:
            self._initial = STALE

    def enter_initialization_mode(self):
        self._initial = STALE
        self._output_vrs = frozenset(vr for vr, var in self.vars.items() if var.causality == Fmi2Causality.output)

    def exit_initialization_mode(self):
        valid, self._initial = self._initial is VALID and self.guard.error is None, None
        if valid or self.guard.run("exitInitializationMode", lambda: self._checked(self._initialise)):
            self.initialised = True
            self._applied = self._parameter_values()

    def _checked(self, work) -> None:
        """``work()``, then every output checked finite (:meth:`OutputCheck.accept`); if ``work``
        fails leaving a non-finite output, the outputs go back to their last good values too.
        numpy's overflow and invalid-value warnings stay silent: the check reports the result, in
        the FMU's log, naming the variable."""
        outputs = self.outputs   # built before the first work: its values are the last good ones
        with np.errstate(all="ignore"):
            try:
                work()
            except BaseException:
                if not outputs.finite():
                    outputs.restore()
                raise
            outputs.accept()

    def _parameter_values(self) -> dict:
        """Every parameter's current value by name."""
        return {var.name: var.getter() for var in self.vars.values() if var.causality == Fmi2Causality.parameter}

    def _initial_outputs(self, what: str, vrs) -> None:
        """In Initialization Mode, before a get that asks for an output: ``_initialise()`` with the
        current values; a failure is logged as a warning (see the module docstring)."""
        if self._output_vrs.isdisjoint(vrs):
            return
        try:
            self._checked(self._initialise)
            self._initial = VALID
            return
        except ModelError as exc:
            reason = str(exc)
        except Exception as exc:  # a defect: with its traceback, but never out of the FMI call
            reason = f"internal error {type(exc).__name__}: {exc}\n{traceback.format_exc()}"
        self._initial = FAILED
        self.log(f"{what} in Initialization Mode: {reason}; the outputs keep their last values and "
                 f"exitInitializationMode fails with this error unless it is corrected", Fmi2Status.warning)

    def do_step(self, current_time, step_size):
        return self.guard.run("doStep", lambda: self._advance(current_time, step_size))

    def _advance(self, current_time, step_size):
        if not self.initialised:
            raise ModelInputError("doStep before a successful exitInitializationMode")
        t = self.clock.begin(current_time, step_size)

        def step():
            self.table.check_inputs()   # inside the check: numpy silent about a non-finite input
            self._step(t, step_size)
        self._checked(step)
        self.clock.end()

    def _initialise(self):
        raise NotImplementedError

    def _step(self, t: float, h: float):
        raise NotImplementedError

    def _internal_state(self) -> dict:
        return {}

    def _restore_internal(self, state: dict) -> None:
        pass

    # -- FMU state ------------------------------------------------------------------------------
    def _identity(self) -> dict:
        """What a state must match to be restored here: model name, GUID of the built FMU (None
        outside an FMU, e.g. in-process), number of satellites and the state layout's version."""
        if self._guid is None and self.resources:
            description = Path(self.resources).parent / "modelDescription.xml"
            if description.is_file():
                with open(description, encoding="utf-8", errors="replace") as xml:
                    found = re.search(r'\bguid="([^"]*)"', xml.read(4096))
                self._guid = found.group(1) if found else None
        return {"model": self.modelName, "guid": self._guid, "n": self.n, "version": STATE_VERSION}

    def _get_fmu_state(self):
        state = super()._get_fmu_state()
        if self.initialised:   # the parameters in effect, not values a host set since
            state.update(self._applied)
        internal = []   # stays empty if reading it failed (logged as fmi2Error)
        self.guard.run("getFMUstate", lambda: internal.append(self._internal_state()))
        state[LIFECYCLE] = {"clock": self.clock.state(), "error": self.guard.error, "initialised": self.initialised,
                            "internal": internal[0] if internal else None, "identity": self._identity()}
        return state

    @staticmethod
    def _fmu_state_to_bytes(state: dict) -> bytes:
        """The serialized state: a fixed header, then JSON (:func:`~fmi_adapter.fmu_state.state_to_bytes`)."""
        return state_to_bytes(state)

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> dict:
        """The state of serialized bytes, or ``{UNREADABLE: reason}`` that ``fmi2SetFMUstate`` refuses
        (pythonfmu calls this on the class, outside any instance, where an exception is fatal)."""
        return state_from_bytes(state)

    def _set_fmu_state(self, state):
        recorded = []

        def restore():
            lifecycle = self._check_state(state)
            for var in self.vars.values():
                if var.setter is not None:
                    var.setter(state[var.name])
            self.clock.restore(lifecycle["clock"])
            self.initialised = lifecycle["initialised"]
            self._restore_lifecycle(lifecycle["internal"])
            self.outputs.accept()
            self._applied = self._parameter_values() if self.initialised else {}
            recorded.append(lifecycle["error"])

        self.guard.error = None   # a state from before a failure recovers from it (FMI 2.0 rollback)
        if self.guard.run("setFMUstate", restore):
            self.guard.error = recorded[0]

    def _check_state(self, state) -> dict:
        """Raise :class:`ModelInputError` unless ``state`` is a complete FMU state of this model (see
        the module docstring); return its lifecycle part."""
        return check_state(state, self.vars.values(), self._identity())

    def _restore_lifecycle(self, internal: dict | None) -> None:
        if internal is None:
            raise ModelInputError("this FMU state is incomplete: its getFMUstate failed")
        self._restore_internal(internal)
