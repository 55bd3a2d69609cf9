"""ConventionalController: FMI 2.0 adapter of the paper's comparison law
(:mod:`emff_controller.conventional`), a swap-in for EmffController.

Pair it with DipoleAllocator ``objective = 1`` (minimum generated torque): it commands forces only
(``tau_cmd`` = 0) and controls attitude with the wheels, using the plant's ``tau_em``.
"""
from __future__ import annotations

import numpy as np

from emff_controller.conventional import ConventionalGains, conventional_control
from emff_fmus.controller_slave import ControllerSlave
from emff_fmus.formation import add_signals


class ConventionalController(ControllerSlave):
    description = ("Conventional EMFF comparison law: PD position control by EM force with gravity-gradient "
                   "cancellation, attitude by the wheels absorbing the generated EM torque (paper eq. 4-2)")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.gain_parameters = self.table.parameters(ConventionalGains, self.n)
        self.tau_em = np.zeros((self.n, 3))
        add_signals(self.table, "input", {"tau_em": self.tau_em})

    def _initialise(self):
        self.params = self._controller_params()
        self.gains = self.gain_parameters.build()
        self.gains.validate()

    def _commands(self, t):
        return conventional_control(t, *self.state.values(), self.tau_em, self.params, self.gains)
