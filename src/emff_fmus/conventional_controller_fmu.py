"""ConventionalController: FMI 2.0 adapter of the paper's comparison law
(:mod:`emff_controller.conventional`), a swap-in for EmffController.

Pair it with DipoleAllocator ``objective = 1`` (minimum generated torque): it commands forces only
(``tau_cmd`` = 0) and controls attitude with the wheels, using the plant's ``tau_em``.
"""
from __future__ import annotations

import numpy as np

from emff_controller.conventional import ConventionalGains, conventional_control
from emff_fmus.formation import ControllerSlave, controller_params

GAINS = {"lambda_p1": ("1/s", "position gain lambda_p1"), "lambda_p2": ("1/s", "position gain lambda_p2"),
         "lambda_a1": ("N.m", "attitude gain lambda_a1 on the MRP error"),
         "lambda_a2": ("N.m.s", "attitude gain lambda_a2 on the body rate")}


class ConventionalController(ControllerSlave):
    description = ("Conventional EMFF comparison law: PD position control by EM force with gravity-gradient "
                   "cancellation, attitude by the wheels absorbing the generated EM torque (paper eq. 4-2)")
    gravity_gradient_description = "cancel the gravity-gradient force"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        t = self.table
        for name, value in vars(ConventionalGains()).items():
            setattr(self, name, value)
            unit, what = GAINS[name]
            t.real(name, "parameter", unit, f"{what} (paper: {value:g})")
        self.tau_em = np.zeros((self.n, 3))
        t.array("tau_em", self.tau_em, "input", "N.m",
                "EM torque generated on satellite {j}, {axis}, frame I (the plant's cycle average)")

    def _initialise(self):
        self.params = controller_params(self)
        self.gains = ConventionalGains(**{name: float(getattr(self, name)) for name in GAINS})

    def _commands(self, t):
        return conventional_control(t, *self.state.values(), self.tau_em, self.params, self.gains)
