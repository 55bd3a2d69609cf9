"""Variables every EMFF slave shares: the formation's parameters, its state, and the orbit.

One place for their names, units and descriptions (the interfaces.md contract), so the plant and
the controllers cannot drift apart and an SSP can connect ``plant.r[2,1]`` to ``controller.r[2,1]``.
"""
from __future__ import annotations

import numpy as np

from orbit_plant.environment import Orbit
from orbit_plant.formation import PAPER_INERTIA, PAPER_MASS

from fmi_adapter.slave import EmffSlave
from fmi_adapter.variables import VariableTable

ORBIT_PARAMETERS = (
    ("altitude", 700e3, "m", "altitude of the circular reference orbit above R_E = 6378.137 km"),
    ("inclination", float(np.radians(98.0)), "rad", "orbit inclination (ECI)"),
    ("raan", 0.0, "rad", "right ascension of the ascending node (ECI)"),
    ("arg_latitude0", 0.0, "rad", "argument of latitude of the formation centre at t = 0"),
    ("phase0", 0.0, "rad", "angle of the radial direction from frame I's x axis at t = 0"),
    ("greenwich0", 0.0, "rad", "Greenwich sidereal angle at t = 0"),
)

STATE = (
    ("r", "m", "position of satellite {j}, {axis}, frame I"),
    ("v", "m/s", "velocity of satellite {j}, {axis}, frame I"),
    ("sigma", "1", "MRP of B_{j} relative to I, {axis}"),
    ("omega", "rad/s", "angular velocity of B_{j} relative to I, {axis}, body frame B_{j}"),
    ("h", "N.m.s", "wheel angular momentum of satellite {j}, {axis}, body frame B_{j}"),
)


def add_formation_parameters(slave, table: VariableTable, n: int, rw_count: int) -> None:
    """``mass[j]``, ``inertia[j,k,l]``, ``rw_count`` and the orbit parameters, as slave attributes."""
    slave.mass = np.full(n, PAPER_MASS)
    slave.inertia = np.tile(PAPER_INERTIA, (n, 1, 1))
    slave.rw_count = int(rw_count)
    table.array("mass", slave.mass, "parameter", "kg", "mass of satellite {j}")
    table.array("inertia", slave.inertia, "parameter", "kg.m2",
                "inertia of satellite {j} without the wheels' spin inertia, element ({k},{l}), body frame B_{j}")
    table.integer("rw_count", "parameter", "number of wheel-carrying satellites: 1..rw_count carry 3-axis wheels")
    for name, default, unit, description in ORBIT_PARAMETERS:
        setattr(slave, name, default)
        table.real(name, "parameter", unit, description)


def orbit_of(slave) -> Orbit:
    """The :class:`Orbit` described by the slave's orbit parameters."""
    return Orbit(**{name: float(getattr(slave, name)) for name, *_ in ORBIT_PARAMETERS})


def add_state(table: VariableTable, kind: str, arrays: dict, names=("r", "v", "sigma", "omega", "h")) -> None:
    """Register the formation state arrays (each (n, 3)) as inputs or outputs."""
    for name, unit, description in STATE:
        if name in names:
            table.array(name, arrays[name], kind, unit, description)


def add_targets(slave, table: VariableTable, n: int) -> None:
    """``r_d[j,k]`` (m, frame I) and ``sigma_d[j,k]`` (MRP, D_j relative to I), fixed in I."""
    from orbit_plant.formation import default_positions

    slave.r_d = default_positions(n)
    slave.sigma_d = np.zeros((n, 3))
    table.array("r_d", slave.r_d, "parameter", "m",
                "target position of satellite {j}, {axis}, frame I (targets' centre of mass at the origin)")
    table.array("sigma_d", slave.sigma_d, "parameter", "1", "target MRP of satellite {j} relative to I, {axis}")


def add_commands(slave, table: VariableTable, n: int) -> None:
    """The controller outputs ``f_cmd`` (N, I), ``tau_cmd`` (N·m, I) and ``hdot_cmd`` (N·m, body)."""
    slave.f_cmd, slave.tau_cmd, slave.hdot_cmd = (np.zeros((n, 3)) for _ in range(3))
    table.array("f_cmd", slave.f_cmd, "output", "N", "commanded EM force on satellite {j}, {axis}, frame I")
    table.array("tau_cmd", slave.tau_cmd, "output", "N.m", "commanded EM torque on satellite {j}, {axis}, frame I")
    table.array("hdot_cmd", slave.hdot_cmd, "output", "N.m",
                "commanded wheel torque dh/dt of satellite {j}, {axis}, body frame B_{j} (0 without wheels)")


def controller_params(slave, **extra):
    """:class:`~emff_controller.kinematics.ControllerParams` from the slave's parameters, validated."""
    from emff_controller.kinematics import ControllerParams

    params = ControllerParams(mass=slave.mass.copy(), inertia=slave.inertia.copy(), rw_count=slave.rw_count,
                              r_d=slave.r_d.copy(), sigma_d=slave.sigma_d.copy(), orbit=orbit_of(slave),
                              gravity_gradient=bool(slave.gravity_gradient), **extra)
    params.validate()
    return params


class ControllerSlave(EmffSlave):
    """Base of the controller adapters: the formation's parameters, the targets, the state as
    inputs and the commands as outputs. Subclasses register their gains and implement
    ``_initialise`` (setting ``self.params``) and ``_commands(t)`` returning a ControlOutput."""

    gravity_gradient_description = "model the gravity-gradient force and torque"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        n, t = self.n, self.table
        add_formation_parameters(self, t, n, self.config["rw_count"])
        add_targets(self, t, n)
        self.gravity_gradient = True
        t.boolean("gravity_gradient", "parameter", self.gravity_gradient_description)
        self.state = {name: np.zeros((n, 3)) for name in ("r", "v", "sigma", "omega", "h")}
        add_state(t, "input", self.state)
        add_commands(self, t, n)

    def _step(self, t, h):
        out = self._commands(t)
        self.f_cmd[...], self.tau_cmd[...], self.hdot_cmd[...] = out.f_cmd, out.tau_cmd, out.hdot_cmd

    def _commands(self, t: float):
        raise NotImplementedError

    def _internal_state(self):
        return {"commands": [a.tolist() for a in (self.f_cmd, self.tau_cmd, self.hdot_cmd)]}

    def _restore_internal(self, state):
        for array, value in zip((self.f_cmd, self.tau_cmd, self.hdot_cmd), state["commands"]):
            array[...] = value
        if self.initialised:
            self._initialise()
