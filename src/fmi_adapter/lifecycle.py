"""Error handling and communication-point time shared by the project's slaves.

pythonfmu turns a Python exception into ``fmi2Fatal`` and discards the instance, so adapters never
raise: a failing call logs a message with status ``fmi2Error`` naming the variable and satellite,
returns False from ``do_step`` (the host sees a non-OK status), and the instance stays in an error
state that every later step reports, keeping its last good outputs (never NaN).
"""
from __future__ import annotations

import traceback
from typing import Callable

from pythonfmu.enums import Fmi2Status

from orbit_plant.errors import ModelError, ModelInputError


class Guard:
    """Runs adapter work, turning exceptions into logged FMI errors."""

    def __init__(self, slave):
        self.slave = slave
        self.error: str | None = None

    def run(self, what: str, work: Callable[[], None], *, after_failure: bool = False) -> bool:
        """Run ``work``; on failure log ``what: reason`` as fmi2Error and return False. After an
        earlier failure the work is refused, unless ``after_failure`` (reading the FMU state)."""
        if self.error is not None and not after_failure:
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
        if not step_size > 0.0:
            raise ModelInputError(f"communicationStepSize = {step_size!r} s must be positive")
        t = self.time
        if abs(current_time - t) > 1e-9 * max(1.0, abs(t)) + 1e-12:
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
