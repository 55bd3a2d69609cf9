"""The FMI 2.0 co-simulation state machine, in one place: the states of an instance, the states
each FMI function may be called in, the states in which a variable may be set, and what an
instance may do after an error.

The FMUs' C shim is compiled with a table generated from this module
(:func:`fmi_adapter.shim_table.spec_header`); :class:`fmi_adapter.lifecycle.Guard` and the
in-process slave of the co-simulation master apply it directly. Beyond FMI 2.0's table, get calls
are also allowed right after ``fmi2Instantiate`` and after ``fmi2Terminate``, and ``fmi2Terminate``
in the error state, to release what a model holds (docs/runtime.md, "What the shim refuses").
"""
from __future__ import annotations

from enum import IntEnum


class State(IntEnum):
    """A state of an FMI 2.0 co-simulation instance (its value: its bit in the shim's masks)."""

    INSTANTIATED = 0     # after fmi2Instantiate or fmi2Reset
    INITIALIZATION = 1   # after fmi2EnterInitializationMode
    STEP = 2             # after fmi2ExitInitializationMode: fmi2DoStep allowed
    TERMINATED = 3       # after fmi2Terminate
    ERROR = 4            # after a call returned fmi2Error (or fmi2Discard)
    FATAL = 5            # after a call returned fmi2Fatal


# How messages name an instance in each state ("not allowed while the instance is ...").
DESCRIPTIONS = {
    State.INSTANTIATED: "instantiated (before fmi2EnterInitializationMode)",
    State.INITIALIZATION: "in Initialization Mode",
    State.STEP: "in Step Mode",
    State.TERMINATED: "terminated",
    State.ERROR: "in the error state",
    State.FATAL: "in the fatal state",
}

EVERY = frozenset(State)
ALIVE = EVERY - {State.FATAL}   # after fmi2Fatal only fmi2FreeInstance is allowed
UNTIL_TERMINATE = frozenset({State.INSTANTIATED, State.INITIALIZATION, State.STEP})
_TYPES = ("Real", "Integer", "Boolean", "String")

# The states each FMI function of an instance may be called in.
ALLOWED: dict[str, frozenset[State]] = {
    "fmi2FreeInstance": EVERY,
    "fmi2SetDebugLogging": ALIVE,
    "fmi2SetupExperiment": frozenset({State.INSTANTIATED}),
    "fmi2EnterInitializationMode": frozenset({State.INSTANTIATED}),
    "fmi2ExitInitializationMode": frozenset({State.INITIALIZATION}),
    "fmi2Terminate": frozenset({State.STEP, State.ERROR}),
    "fmi2Reset": ALIVE,
    **{f"fmi2Get{kind}": ALIVE for kind in _TYPES},
    **{f"fmi2Set{kind}": UNTIL_TERMINATE for kind in _TYPES},
    **{name: ALIVE for name in ("fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate",
                                "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate",
                                "fmi2GetDirectionalDerivative")},
    "fmi2SetRealInputDerivatives": ALIVE,
    "fmi2GetRealOutputDerivatives": ALIVE,
    "fmi2DoStep": frozenset({State.STEP}),
    "fmi2CancelStep": ALIVE,
    **{f"fmi2Get{kind}Status": ALIVE for kind in ("", *_TYPES)},
}

# The states in which fmi2SetXxx may set a variable of each kind (a constant, an output, a
# calculated parameter or a local never).
SETTABLE: dict[str, frozenset[State]] = {
    "input": UNTIL_TERMINATE,
    "tunable parameter": UNTIL_TERMINATE,
    "fixed parameter": frozenset({State.INSTANTIATED, State.INITIALIZATION}),
}

# What an instance in the error state may still do: the calls ALLOWED there, as messages say it.
ERROR_STATE_ALLOWS = "get calls, FMU states, fmi2Terminate, fmi2Reset and fmi2FreeInstance"

# The calls that take an instance out of the error state when they succeed, and the state they
# leave it in (None: the state the FMU state was taken in, FMI 2.0's rollback).
LEAVES_ERROR: dict[str, State | None] = {
    "fmi2SetFMUstate": None,
    "fmi2Reset": State.INSTANTIATED,
    "fmi2Terminate": State.TERMINATED,
}


def allowed_after_error(function: str) -> bool:
    """Whether the FMI function ``function`` (e.g. ``"fmi2DoStep"``) may run in the error state."""
    return State.ERROR in ALLOWED[function]
