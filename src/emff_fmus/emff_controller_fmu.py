"""EmffController: FMI 2.0 co-simulation adapter of the null-space kinematics law
(:mod:`emff_controller.kinematics`, paper Theorems 1–2).

At each ``doStep(t, h)`` the law is evaluated on the inputs sampled at t, with the orbital
direction ô(t) from the FMU's own communication-point time; the outputs hold for [t, t + h].
The optional inputs ``mu_dc`` and ``B_earth`` give the known magnetorquer torque μdc × B_e (the
chief's unloading), fed forward like τ_g; left unconnected they are zero.
"""
from __future__ import annotations

import numpy as np

from emff_controller.kinematics import ControllerParams, control
from emff_fmus.controller_slave import ControllerSlave
from emff_fmus.formation import add_signals
from orbit_plant.environment import magnetic_torque


class EmffController(ControllerSlave):
    description = ("Null-space kinematics controller of n EMFF satellites: relative positions, absolute "
                   "attitudes and wheel momentum at once (Takahashi, Sakamoto, Sakai, JGCD, Theorems 1-2)")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.law = self.table.parameters(ControllerParams, self.n, only=("L_d", "gains"))
        self.mu_dc, self.B_earth = np.zeros((self.n, 3)), np.zeros(3)
        add_signals(self.table, "input", {"mu_dc": self.mu_dc, "B_earth": self.B_earth})

    def _initialise(self):
        self.params = self._controller_params(**self.law.values())

    def _commands(self, t):
        tau_ext_I = magnetic_torque(self.mu_dc, self.B_earth) if self.mu_dc.any() else None
        return control(t, *self.state.values(), self.params, tau_ext_I=tau_ext_I)
