"""EmffController: FMI 2.0 co-simulation adapter of the null-space kinematics law
(:mod:`emff_controller.kinematics`, paper Theorems 1–2).

At each ``doStep(t, h)`` the law is evaluated on the inputs sampled at t, with the orbital
direction ô(t) from the FMU's own communication-point time; the outputs hold for [t, t + h].
"""
from __future__ import annotations

import numpy as np

from emff_controller.kinematics import Gains, control
from fmi_adapter.formation import add_commands, add_formation_parameters, add_state, add_targets, controller_params
from fmi_adapter.slave import EmffSlave
from orbit_plant.dynamics import check_finite

GAIN_UNITS = {"k1_position": "N/m", "k1_attitude": "N.m", "k2_velocity": "N.s/m", "k2_rate": "N.m.s",
              "k2_wheel": "1/s"}
GAIN_DESCRIPTIONS = {
    "k1_position": "K1 gain on the position errors r_j - r_jd, j >= 2 (paper: {:g})",
    "k1_attitude": "K1 gain on the attitude errors (MRP of B_j relative to its target) (paper: {:g})",
    "k2_velocity": "K2 gain on the velocities, j >= 2 (paper: {:g})",
    "k2_rate": "K2 gain on the body rates (paper: {:g})",
    "k2_wheel": "K2 gain on the wheel-momentum errors xi_j - xi_jd, j < rw_count (paper: {:g})",
}


class EmffController(EmffSlave):
    description = ("Null-space kinematics controller of n EMFF satellites: relative positions, absolute "
                   "attitudes and wheel momentum at once (Takahashi, Sakamoto, Sakai, JGCD, Theorems 1-2)")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        n, t = self.n, self.table
        add_formation_parameters(self, t, n, self.config["rw_count"])
        add_targets(self, t, n)
        self.L_d = np.zeros(3)
        t.array("L_d", self.L_d, "parameter", "N.m.s", "target system angular momentum, {axis}, frame I")
        for name, value in vars(Gains()).items():
            setattr(self, name, value)
            t.real(name, "parameter", GAIN_UNITS[name], GAIN_DESCRIPTIONS[name].format(value))
        self.gravity_gradient = True
        t.boolean("gravity_gradient", "parameter", "feed forward the gravity-gradient force and torque")
        self.state = {name: np.zeros((n, 3)) for name in ("r", "v", "sigma", "omega", "h")}
        add_state(t, "input", self.state)
        add_commands(self, t, n)

    def _initialise(self):
        gains = Gains(**{name: float(getattr(self, name)) for name in GAIN_UNITS})
        self.params = controller_params(self, L_d=self.L_d.copy(), gains=gains)

    def _step(self, t, h):
        for name, value in self.state.items():
            check_finite(name, value)
        out = control(t, *self.state.values(), self.params)
        self.f_cmd[...], self.tau_cmd[...], self.hdot_cmd[...] = out.f_cmd, out.tau_cmd, out.hdot_cmd

    def _internal_state(self):
        return {"commands": [a.tolist() for a in (self.f_cmd, self.tau_cmd, self.hdot_cmd)]}

    def _restore_internal(self, state):
        for array, value in zip((self.f_cmd, self.tau_cmd, self.hdot_cmd), state["commands"]):
            array[...] = value
        if self.initialised:
            self._initialise()
