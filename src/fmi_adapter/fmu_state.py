"""FMU states: their serialized form (a fixed header, then the state as JSON) and the checks of a
state read back from a host (``fmi2SetFMUstate``, deserialized bytes): its layout, the model
identity, every variable's type, and the helpers subclasses use for their internal part. Every
failure is a :class:`~modelbase.errors.ModelInputError` naming what is wrong.

The header, 37 ASCII bytes, is ``EMFF-FMU-STATE VV M LLLLLLLLLLLLLLLL`` and a newline: :data:`MAGIC`, the
header's version :data:`HEADER_VERSION` (2 digits), the lifecycle mode the state was taken in
(:data:`MODE_STEP` after a successful ``exitInitializationMode``, else :data:`MODE_BEFORE`) and
the length of the JSON payload after it in bytes (16 digits). The C shim reads the mode from it
(which state ``fmi2SetFMUstate`` restores) and refuses bytes without a valid one; it is compiled
with these constants (:func:`fmi_adapter.shim_table.spec_header`).
"""
from __future__ import annotations

import json
import math

import numpy as np
from pythonfmu import Boolean, Integer, Real

from modelbase.errors import ModelInputError

STATE_VERSION = 2   # of the FMU state's layout; states of another version are refused
LIFECYCLE = "_lifecycle"   # the key of the FMU state's non-variable part
UNREADABLE = "_unreadable"  # the key of what state_from_bytes returns for bytes it cannot read
INT32 = (-2 ** 31, 2 ** 31 - 1)   # range of an FMI Integer
MAGIC = "EMFF-FMU-STATE"   # the first bytes of a serialized FMU state
HEADER_VERSION = 1   # of the serialized state's header
MODE_STEP, MODE_BEFORE = "S", "I"   # taken after a successful exitInitializationMode, or before
HEADER_SIZE = len(f"{MAGIC} 00 {MODE_STEP} {0:016d}\n")


def state_to_bytes(state: dict) -> bytes:
    """The serialized form of the FMU state ``state`` (its header, then its JSON)."""
    return with_header(json.dumps(state).encode("utf-8"), state[LIFECYCLE]["initialised"])


def with_header(payload: bytes, initialised: bool) -> bytes:
    """``payload`` after the header of a state taken after (``initialised``) or before a successful
    ``exitInitializationMode``."""
    mode = MODE_STEP if initialised else MODE_BEFORE
    return f"{MAGIC} {HEADER_VERSION:02d} {mode} {len(payload):016d}\n".encode("ascii") + payload


def state_from_bytes(blob: bytes) -> dict:
    """The FMU state serialized as ``blob``, or ``{UNREADABLE: reason}`` that :func:`check_state`
    refuses (never an exception: pythonfmu calls this outside any instance, where one is fatal)."""
    mode, reason = _read_header(blob)
    if reason is None:
        try:
            state = json.loads(blob[HEADER_SIZE:].decode("utf-8"))
        except (UnicodeDecodeError, ValueError, RecursionError, MemoryError) as exc:
            return {UNREADABLE: f"{type(exc).__name__}: {str(exc)[:200]}"}
        lifecycle = state.get(LIFECYCLE) if isinstance(state, dict) else None
        if not isinstance(lifecycle, dict) or lifecycle.get("initialised") in (None, mode == MODE_STEP):
            return state   # anything else wrong: check_state says what
        reason = f"its header's mode {mode} disagrees with its lifecycle part"
    return {UNREADABLE: reason}


def _read_header(blob: bytes) -> tuple[str | None, str | None]:
    """The mode of ``blob``'s header, and why it is not a valid one for ``blob`` (None if it is),
    in the shim's words."""
    if len(blob) < HEADER_SIZE or not blob.startswith(f"{MAGIC} ".encode("ascii")):
        return None, f"no {MAGIC} header"
    fields = blob[len(MAGIC) + 1:HEADER_SIZE].decode("ascii", "replace").split(" ")
    version, mode, length = fields if len(fields) == 3 else ("", "", "")
    if not (version.isdigit() and mode in (MODE_STEP, MODE_BEFORE) and length.endswith("\n")
            and length[:-1].isdigit()):
        return None, f"its {MAGIC} header is malformed"
    if int(version) != HEADER_VERSION:
        return mode, (f"header version {int(version)}: this FMU reads version {HEADER_VERSION}, another version "
                      f"of the FMU saved it")
    announced, found = int(length[:-1]), len(blob) - HEADER_SIZE
    if announced != found:
        return mode, (f"{'truncated' if announced > found else 'too long'}: its header announces {announced} "
                      f"bytes after it, {found} follow")
    return mode, None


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
    state_fields(lifecycle, ("clock", "error", "initialised", "internal", "identity"), "lifecycle part")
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


def state_fields(state, keys, what: str = "internal part") -> None:
    """Raise :class:`ModelInputError` unless ``state`` is a dict with exactly ``keys``; ``what``
    names it in the message ("this FMU state's internal part has the fields ...")."""
    if not isinstance(state, dict):
        raise ModelInputError(f"this FMU state's {what} is a {type(state).__name__}, not an object with the fields "
                              f"{sorted(keys)}")
    if state.keys() != set(keys):
        raise ModelInputError(f"this FMU state's {what} has the fields {sorted(state)}, expected {sorted(keys)}")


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
