"""Checks of an FMU state read back from a host (``fmi2SetFMUstate``, deserialized bytes): its
layout, the model identity, every variable's type, and the helpers subclasses use for their
internal part. Every failure is a :class:`~modelbase.errors.ModelInputError` naming what is wrong."""
from __future__ import annotations

import math

import numpy as np
from pythonfmu import Boolean, Integer, Real

from modelbase.errors import ModelInputError

STATE_VERSION = 2   # of the FMU state's layout; states of another version are refused
LIFECYCLE = "_lifecycle"   # the key of the FMU state's non-variable part
UNREADABLE = "_unreadable"  # the key of what _fmu_state_from_bytes returns for bytes it cannot read
INT32 = (-2 ** 31, 2 ** 31 - 1)   # range of an FMI Integer


def check_state(state, variables, here: dict) -> dict:
    """Raise :class:`ModelInputError` unless ``state`` is a complete FMU state of the model with the
    pythonfmu ``variables`` and the identity ``here`` (model, guid, n, version); return its
    lifecycle part."""
    if not isinstance(state, dict) or UNREADABLE in state:
        reason = state[UNREADABLE] if isinstance(state, dict) else type(state).__name__
        raise ModelInputError(f"these bytes are not an FMU state serialized by this FMU ({reason})")
    lifecycle = state.get(LIFECYCLE)
    if not isinstance(lifecycle, dict):
        raise ModelInputError("this FMU state was not saved by this FMU (no lifecycle part)")
    state_fields(lifecycle, ("clock", "error", "initialised", "internal", "identity"), "the lifecycle part")
    identity = lifecycle["identity"]
    if not isinstance(identity, dict) or identity.keys() != here.keys():
        raise ModelInputError("this FMU state was not saved by this FMU (no model identity)")
    if identity["version"] != STATE_VERSION:
        raise ModelInputError(f"this FMU state has layout version {identity['version']!r}; this FMU reads "
                              f"version {STATE_VERSION} (saved by another version of the FMU)")
    for key in ("model", "n"):
        if identity[key] != here[key]:
            raise ModelInputError(f"this FMU state was saved by {identity['model']!r} with n = "
                                  f"{identity['n']!r} satellites, not by this FMU ({here['model']!r}, "
                                  f"n = {here['n']})")
    if None not in (identity["guid"], here["guid"]) and identity["guid"] != here["guid"]:
        raise ModelInputError(f"this FMU state was saved by another build of {here['model']} (guid "
                              f"{identity['guid']!r}, this one {here['guid']!r})")
    variables = list(variables)
    names = {var.name for var in variables}
    extra, missing = sorted(state.keys() - names - {LIFECYCLE}), sorted(names - state.keys())
    if extra or missing:
        raise ModelInputError("this FMU state does not hold this FMU's variables: "
                              + "; ".join(f"{what} {', '.join(found[:3])}" + (" ..." if len(found) > 3 else "")
                                          for what, found in (("unknown", extra), ("missing", missing)) if found))
    for var in variables:
        _check_value(var, state[var.name])
    clock = lifecycle["clock"]
    if not (isinstance(clock, list) and len(clock) == 3 and all(_is_real(v) and math.isfinite(v) for v in clock)
            and _is_int(clock[1]) and clock[1] >= 0 and clock[2] >= 0.0):
        raise ModelInputError(f"this FMU state's clock {clock!r} is not [start s, step count, step s]")
    if not isinstance(lifecycle["initialised"], bool) or not isinstance(lifecycle["error"], (str, type(None))):
        raise ModelInputError("this FMU state's lifecycle part has a wrong type (initialised, error)")
    if not isinstance(lifecycle["internal"], (dict, type(None))):
        raise ModelInputError("this FMU state's internal part is not an object")
    return lifecycle


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_real(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _check_value(var, value) -> None:
    """Raise :class:`ModelInputError` unless ``value`` suits the variable ``var`` of an FMU state
    (a number for a Real, an FMI Integer, a bool for a Boolean)."""
    ok = {Real: _is_real, Integer: lambda v: _is_int(v) and INT32[0] <= v <= INT32[1],
          Boolean: lambda v: isinstance(v, bool)}[type(var)](value)
    if not ok:
        raise ModelInputError(f"this FMU state's {var.name} = {value!r} is not of type {type(var).__name__}")


def state_fields(state, keys, what: str = "the internal state") -> None:
    """Raise :class:`ModelInputError` unless ``state`` is a dict with exactly ``keys``."""
    if not isinstance(state, dict) or state.keys() != set(keys):
        found = sorted(state) if isinstance(state, dict) else type(state).__name__
        raise ModelInputError(f"this FMU state's {what} has {found}, expected {sorted(keys)}")


def state_array(value, name: str, shape: tuple[int, ...]) -> np.ndarray:
    """``value`` of an FMU state as a finite float array of ``shape``; :class:`ModelInputError`
    naming ``name`` otherwise."""
    try:
        array = np.array(value)
    except ValueError:   # ragged nested lists
        array = None
    if array is None or array.dtype.kind not in "iuf" or array.shape != tuple(shape):
        found = "not numbers" if array is None or array.dtype.kind not in "iuf" else f"shape {array.shape}"
        raise ModelInputError(f"this FMU state's {name} has {found}, expected numbers of shape {tuple(shape)}")
    array = array.astype(float)
    if not np.isfinite(array).all():
        raise ModelInputError(f"this FMU state's {name} is not finite")
    return array


def state_number(value, name: str, *, integer: bool = False, low: float = -math.inf, high: float = math.inf):
    """``value`` of an FMU state if it is a number (an int if ``integer``) in [low, high];
    :class:`ModelInputError` naming ``name`` otherwise."""
    if not ((_is_int if integer else _is_real)(value) and low <= value <= high):
        raise ModelInputError(f"this FMU state's {name} = {value!r} is not {'an integer' if integer else 'a number'} "
                              f"in [{low:g}, {high:g}]")
    return value


def state_list(value, name: str, length: int) -> list:
    """``value`` of an FMU state if it is a list of ``length`` items; :class:`ModelInputError` otherwise."""
    if not (isinstance(value, list) and len(value) == length):
        raise ModelInputError(f"this FMU state's {name} is not a list of {length} items")
    return value
