"""What every EMFF slave shares: the signals between the FMUs and the build's parameter defaults.

:data:`SIGNALS` is the one home of the name, unit and description of every input and output that
connects two FMUs (an SSP connects ``plant.r[2,1]`` to ``controller.r[2,1]``), so the two ends
cannot drift apart. Parameters come from the core's declarations
(:meth:`~fmi_adapter.variables.VariableTable.parameters`). Imports no controller or allocator:
every EMFF FMU ships this module.
"""
from __future__ import annotations

import numpy as np

from fmi_adapter.slave import EmffSlave
from fmi_adapter.variables import VariableTable
from orbit_plant.multiplexing import COSINE, ONE, SINE, Multiplexing, amplitude_name

SIGNALS = {   # name: (unit, description); arrays (n, 3) per satellite or (3,) for the formation
    "r": ("m", "position of satellite {j}, {axis}, frame I"),
    "v": ("m/s", "velocity of satellite {j}, {axis}, frame I"),
    "sigma": ("1", "MRP of B_{j} relative to I, {axis}"),
    "omega": ("rad/s", "angular velocity of B_{j} relative to I, {axis}, body frame B_{j}"),
    "h": ("N.m.s", "wheel angular momentum of satellite {j}, {axis}, body frame B_{j}"),
    "L": ("N.m.s", "system angular momentum, {axis}, frame I (paper eq. 3-3)"),
    "P": ("kg.m/s", "system linear momentum, {axis}, frame I"),
    "f_cmd": ("N", "commanded EM force on satellite {j}, {axis}, frame I"),
    "tau_cmd": ("N.m", "commanded EM torque on satellite {j}, {axis}, frame I"),
    "hdot_cmd": ("N.m", "commanded wheel torque dh/dt of satellite {j}, {axis}, body frame B_{j} "
                        "(zero, and ignored, without wheels)"),
    "mu_sin": ("A.m2", "sine amplitude of the dipole of satellite {j}, {axis}, frame I"),
    "mu_cos": ("A.m2", "cosine amplitude of the dipole of satellite {j}, {axis}, frame I"),
    "mu_dc": ("A.m2", "DC (magnetorquer) dipole of satellite {j}, {axis}, frame I (non-zero only for the "
                      "unloading chief)"),
    "f_em": ("N", "cycle-averaged EM force on satellite {j}, {axis}, frame I"),
    "tau_em": ("N.m", "cycle-averaged EM torque on satellite {j}, {axis}, frame I"),
    "B_earth": ("T", "geomagnetic field at the formation centre, {axis}, frame I"),
}
STATE = ("r", "v", "sigma", "omega", "h")
EARTH_FIELD = ("earth_field_model", "dipole_longitude", "earth_dipole_moment", "earth_dipole_tilt", "igrf_epoch")
"""The orbit's geomagnetic-field parameters: the plant's alone (the controllers take ``B_earth`` as an input)."""
COMMANDS = ("f_cmd", "tau_cmd", "hdot_cmd")


def add_signals(table: VariableTable, kind: str, arrays: dict[str, np.ndarray]) -> None:
    """Register each array of ``arrays`` (name → array) as the input or output :data:`SIGNALS` describes."""
    for name, array in arrays.items():
        unit, description = SIGNALS[name]
        table.array(name, array, kind, unit, description)


def add_frequency_signals(table: VariableTable, kind: str, mu_sin_q: np.ndarray, mu_cos_q: np.ndarray) -> None:
    """Register the amplitudes of AC frequencies 2..K, ``mu_sin_q[q − 2]`` as ``mu_sin_<q>`` (n, 3) and
    likewise the cosines (:func:`~orbit_plant.multiplexing.amplitude_name`), as inputs or outputs."""
    for e in range(mu_sin_q.shape[0]):
        q = e + 2
        for base, array in ((SINE, mu_sin_q[e]), (COSINE, mu_cos_q[e])):
            what = "sine" if base == SINE else "cosine"
            table.array(amplitude_name(base, q), array, kind, "A.m2",
                        f"{what} amplitude at AC frequency {q} ({q} x ac_frequency) of the dipole of satellite "
                        f"{{j}}, {{axis}}, frame I (zero if satellite {{j}} does not use it)")


def configured_multiplexing(slave: EmffSlave) -> Multiplexing:
    """The AC frequency assignment of the build (``frequencies`` in its configuration; default one)."""
    return Multiplexing.parse(slave.config.get("frequencies", ONE), slave.n)


def configured_defaults(slave: EmffSlave) -> dict:
    """Parameter defaults the build configuration sets (the wheel count ``rw_count``)."""
    return {name: slave.config[name] for name in ("rw_count",) if name in slave.config}
