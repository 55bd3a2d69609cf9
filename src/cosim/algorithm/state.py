"""The FMU state of a whole system: every component's serialised FMU state
(``fmi2GetFMUstate`` + ``fmi2SerializeFMUstate``), as base64 text for JSON."""
from __future__ import annotations

import base64

from ..errors import MasterError
from ..fmi.instance import Instance


def stateful(components: dict[str, Instance]) -> dict[str, Instance]:
    """``components``, which must be instantiated and declare serialisable FMU state."""
    for name, inst in components.items():
        cs = inst.md.coSimulation
        if not (cs.canGetAndSetFMUstate and cs.canSerializeFMUstate):
            raise MasterError(f"component {name} ({inst.md.modelName}) cannot get, set and serialise "
                              f"its FMU state")
        if not inst.instantiated:
            raise MasterError(f"component {name} ({inst.md.modelName}) is not instantiated: "
                              f"initialise the system first")
    return components


def save(components: dict[str, Instance], time: float) -> dict[str, str]:
    """Component → its serialised FMU state (base64); ``time`` (s) for the messages."""
    blobs = {}
    for name, inst in stateful(components).items():
        state = inst.call("getFMUstate", time, inst.slave.getFMUstate)
        try:
            blob = inst.call("serializeFMUstate", time, inst.slave.serializeFMUstate, state)
        finally:
            inst.slave.freeFMUstate(state)
        blobs[name] = base64.b64encode(blob).decode("ascii")
    return blobs


def restore(components: dict[str, Instance], blobs: dict[str, str], time: float) -> None:
    """Set every component to its state in ``blobs`` (a :func:`save` of the same system)."""
    instances = stateful(components)
    if set(blobs) != set(instances):
        raise MasterError(f"FMU state of components {sorted(blobs)}, but the system has {sorted(instances)}")
    for name, blob in blobs.items():
        inst = instances[name]
        fmu_state = inst.call("deSerializeFMUstate", time, inst.slave.deSerializeFMUstate, base64.b64decode(blob))
        try:
            inst.call("setFMUstate", time, inst.slave.setFMUstate, fmu_state)
        finally:
            inst.slave.freeFMUstate(fmu_state)
