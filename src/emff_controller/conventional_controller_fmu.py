"""ConventionalController: FMI 2.0 adapter of the paper's comparison law
(:mod:`emff_controller.conventional`), a swap-in for EmffController.

Pair it with DipoleAllocator ``objective = 1`` (minimum generated torque): it commands forces only
(``tau_cmd`` = 0) and controls attitude with the wheels, using the plant's ``tau_em``.
"""
from __future__ import annotations

import numpy as np

from emff_controller.conventional import ConventionalGains, conventional_control
from fmi_adapter.formation import add_commands, add_formation_parameters, add_state, add_targets, controller_params
from fmi_adapter.slave import EmffSlave
from orbit_plant.dynamics import check_finite

GAINS = {"lambda_p1": ("1/s", "position gain lambda_p1"), "lambda_p2": ("1/s", "position gain lambda_p2"),
         "lambda_a1": ("N.m", "attitude gain lambda_a1 on the MRP error"),
         "lambda_a2": ("N.m.s", "attitude gain lambda_a2 on the body rate")}


class ConventionalController(EmffSlave):
    description = ("Conventional EMFF comparison law: PD position control by EM force with gravity-gradient "
                   "cancellation, attitude by the wheels absorbing the generated EM torque (paper eq. 4-2)")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        n, t = self.n, self.table
        add_formation_parameters(self, t, n, self.config["rw_count"])
        add_targets(self, t, n)
        for name, value in vars(ConventionalGains()).items():
            setattr(self, name, value)
            unit, what = GAINS[name]
            t.real(name, "parameter", unit, f"{what} (paper: {value:g})")
        self.gravity_gradient = True
        t.boolean("gravity_gradient", "parameter", "cancel the gravity-gradient force")
        self.state = {name: np.zeros((n, 3)) for name in ("r", "v", "sigma", "omega", "h")}
        add_state(t, "input", self.state)
        self.tau_em = np.zeros((n, 3))
        t.array("tau_em", self.tau_em, "input", "N.m",
                "EM torque generated on satellite {j}, {axis}, frame I (the plant's cycle average)")
        add_commands(self, t, n)

    def _initialise(self):
        self.params = controller_params(self)
        self.gains = ConventionalGains(**{name: float(getattr(self, name)) for name in GAINS})

    def _step(self, t, h):
        for name, value in list(self.state.items()) + [("tau_em", self.tau_em)]:
            check_finite(name, value)
        out = conventional_control(t, *self.state.values(), self.tau_em, self.params, self.gains)
        self.f_cmd[...], self.tau_cmd[...], self.hdot_cmd[...] = out.f_cmd, out.tau_cmd, out.hdot_cmd

    def _internal_state(self):
        return {"commands": [a.tolist() for a in (self.f_cmd, self.tau_cmd, self.hdot_cmd)]}

    def _restore_internal(self, state):
        for array, value in zip((self.f_cmd, self.tau_cmd, self.hdot_cmd), state["commands"]):
            array[...] = value
        if self.initialised:
            self._initialise()
