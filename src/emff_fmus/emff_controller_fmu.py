"""EmffController: FMI 2.0 co-simulation adapter of the null-space kinematics law
(:mod:`emff_controller.kinematics`, paper Theorems 1–2).

At each ``doStep(t, h)`` the law is evaluated on the inputs sampled at t, with the orbital
direction ô(t) from the FMU's own communication-point time; the outputs hold for [t, t + h].
The optional inputs ``mu_dc`` and ``B_earth`` give the known magnetorquer torque μdc × B_e (the
chief's unloading), fed forward like τ_g; left unconnected they are zero.
"""
from __future__ import annotations

import numpy as np

from emff_controller.kinematics import Gains, control
from emff_fmus.formation import ControllerSlave, controller_params
from orbit_plant.environment import magnetic_torque

GAIN_UNITS = {"k1_position": "N/m", "k1_attitude": "N.m", "k2_velocity": "N.s/m", "k2_rate": "N.m.s",
              "k2_wheel": "1/s"}
GAIN_DESCRIPTIONS = {
    "k1_position": "K1 gain on the position errors r_j - r_jd, j >= 2 (paper: {:g})",
    "k1_attitude": "K1 gain on the attitude errors (MRP of B_j relative to its target) (paper: {:g})",
    "k2_velocity": "K2 gain on the velocities, j >= 2 (paper: {:g})",
    "k2_rate": "K2 gain on the body rates (paper: {:g})",
    "k2_wheel": "K2 gain on the wheel-momentum errors xi_j - xi_jd, j < rw_count (paper: {:g})",
}


class EmffController(ControllerSlave):
    description = ("Null-space kinematics controller of n EMFF satellites: relative positions, absolute "
                   "attitudes and wheel momentum at once (Takahashi, Sakamoto, Sakai, JGCD, Theorems 1-2)")
    gravity_gradient_description = "feed forward the gravity-gradient force and torque"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        t = self.table
        self.L_d = np.zeros(3)
        t.array("L_d", self.L_d, "parameter", "N.m.s", "target system angular momentum, {axis}, frame I")
        for name, value in vars(Gains()).items():
            setattr(self, name, value)
            t.real(name, "parameter", GAIN_UNITS[name], GAIN_DESCRIPTIONS[name].format(value))
        self.mu_dc = np.zeros((self.n, 3))
        t.array("mu_dc", self.mu_dc, "input", "A.m2",
                "DC (magnetorquer) dipole of satellite {j}, {axis}, frame I; its torque with B_earth is fed forward")
        self.B_earth = np.zeros(3)
        t.array("B_earth", self.B_earth, "input", "T", "geomagnetic field at the formation centre, {axis}, frame I")

    def _initialise(self):
        gains = Gains(**{name: float(getattr(self, name)) for name in GAIN_UNITS})
        self.params = controller_params(self, L_d=self.L_d.copy(), gains=gains)

    def _commands(self, t):
        tau_ext_N = magnetic_torque(self.mu_dc, self.B_earth) if self.mu_dc.any() else None
        return control(t, *self.state.values(), self.params, tau_ext_N=tau_ext_N)
