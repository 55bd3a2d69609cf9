"""Error handling, output checks and communication-point time shared by the project's slaves.

pythonfmu turns a Python exception into ``fmi2Fatal`` and discards the instance, so adapters never
raise: a failing call logs a message with status ``fmi2Error`` naming the variable and satellite,
returns False from ``do_step`` (the host sees a non-OK status), and the instance stays in an error
state that every later step reports, keeping its last good outputs (never NaN: :class:`OutputCheck`).
"""
from __future__ import annotations

import math
import traceback
from typing import Callable

import numpy as np
from pythonfmu import Real
from pythonfmu.enums import Fmi2Causality, Fmi2Status

from modelbase.errors import ModelError, ModelInputError
from modelbase.fmi2_states import allowed_after_error


class Guard:
    """Runs adapter work, turning exceptions into logged FMI errors."""

    def __init__(self, slave):
        self.slave = slave
        self.error: str | None = None

    def run(self, what: str, work: Callable[[], None]) -> bool:
        """Run ``work`` for the FMI call ``what`` (pythonfmu's name: ``doStep`` for ``fmi2DoStep``);
        on failure log ``what: reason`` as fmi2Error and return False. After an earlier failure the
        work is refused unless the FMI 2.0 state machine allows the call in the error state
        (:func:`modelbase.fmi2_states.allowed_after_error`: reading the FMU state, terminating)."""
        if self.error is not None and not allowed_after_error(f"fmi2{what[:1].upper()}{what[1:]}"):
            self.slave.log(f"{what}: refused, the instance failed earlier: {self.error}", Fmi2Status.error)
            return False
        try:
            work()
            return True
        except ModelError as exc:  # bad parameters, inputs or states: the user-facing message
            reason = str(exc)
        except Exception as exc:  # a defect: report it with its traceback, never crash the host
            reason = f"internal error {type(exc).__name__}: {exc}\n{traceback.format_exc()}"
        if self.error is None:   # the first failure stays the instance's reason
            self.error = reason
        self.slave.log(f"{what}: {reason}", Fmi2Status.error)
        return False


class OutputCheck:
    """Every output of a slave checked finite after the work that computes them (:meth:`accept`),
    the last accepted values kept to put back (:meth:`restore`).

    Array outputs are the arrays of the slave's :class:`~fmi_adapter.variables.VariableTable`,
    concatenated into one of two buffers per check (the other holds the last accepted values); the
    other outputs are attributes of the slave of the variable's name (Integer and Boolean ones are
    finite by type, kept only to put back). A check costs about 2 µs.
    """

    def __init__(self, slave):
        self.slave = slave
        outputs = [(vr, var) for vr, var in slave.vars.items() if var.causality == Fmi2Causality.output]
        arrays = {}
        for vr, _ in outputs:
            if vr in slave.table.elements:
                array = slave.table.elements[vr][0]
                arrays[id(array)] = array
        self.views = [array.reshape(-1) for array in arrays.values()] or [np.zeros(0)]   # C-contiguous: views
        self.variables = [var for _, var in outputs]
        self.names = [var.name for vr, var in outputs if vr not in slave.table.elements]
        self.reals = [var.name for vr, var in outputs if vr not in slave.table.elements and isinstance(var, Real)]
        size = sum(view.size for view in self.views)
        self.buffers = [np.concatenate(self.views), np.empty(size)]
        self.zeros = np.zeros(size)
        self.kept = [getattr(slave, name) for name in self.names]

    def finite(self) -> bool:
        """Whether every output is finite now (the arrays' values into the spare buffer)."""
        # x·0 is 0 for every finite x and NaN for ±inf and NaN: one dot product checks them all
        if not math.isfinite(np.concatenate(self.views, out=self.buffers[1]) @ self.zeros):
            return False
        for name in self.reals:
            if not math.isfinite(getattr(self.slave, name)):
                return False
        return True

    def accept(self) -> None:
        """Keep the current outputs if all are finite; else put the last accepted ones back and
        raise :class:`~modelbase.errors.ModelInputError` naming the first non-finite output."""
        if self.finite():
            self.buffers.reverse()
            if self.names:
                self.kept = [getattr(self.slave, name) for name in self.names]
            return
        bad = next(var for var in self.variables if not math.isfinite(var.getter()))
        value = bad.getter()
        self.restore()
        raise ModelInputError(f"output {bad.name} = {value!r} is not finite ({bad.description}): a parameter, "
                              f"input or state beyond floating-point range; the outputs keep their last good values")

    def restore(self) -> None:
        """Put the last accepted outputs back."""
        position = 0
        for view in self.views:
            view[:] = self.buffers[0][position:position + view.size]
            position += view.size
        for name, value in zip(self.names, self.kept):
            setattr(self.slave, name, value)


class StepClock:
    """Communication-point time ``t = t_base + k·h`` from a step count, never accumulated.

    ``begin`` checks the host's ``currentCommunicationPoint`` against the FMU's own time. A change of
    step size rebases the count at the host's ``currentCommunicationPoint``, so that a host keeping
    exact time (its own step counts, e.g. a shorter last step then full steps again) keeps the FMU's
    time exact too, with no rounding carried from one step size to the next.
    """

    def __init__(self, start_time: float = 0.0):
        self.base, self.k, self.h = float(start_time), 0, 0.0

    @property
    def time(self) -> float:
        return self.base + self.k * self.h

    def begin(self, current_time: float, step_size: float) -> float:
        """Validate a doStep call and return the step's start time."""
        if not (math.isfinite(step_size) and step_size > 0.0):
            raise ModelInputError(f"communicationStepSize = {step_size!r} s must be finite and positive")
        t = self.time
        if not abs(current_time - t) <= 1e-9 * max(1.0, abs(t)) + 1e-12:
            raise ModelInputError(f"doStep at currentCommunicationPoint = {current_time!r} s, "
                             f"but the FMU is at t = {t!r} s (steps must be contiguous)")
        if step_size != self.h:
            self.base, self.k, self.h = float(current_time), 0, float(step_size)
            return self.base
        return t

    def end(self) -> None:
        self.k += 1

    def state(self) -> list:
        return [self.base, self.k, self.h]

    def restore(self, state: list) -> None:
        self.base, self.k, self.h = float(state[0]), int(state[1]), float(state[2])
