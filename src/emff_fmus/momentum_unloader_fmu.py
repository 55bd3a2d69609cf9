"""MomentumUnloader: FMI 2.0 adapter of the chief's magnetorquer unloading law
(:mod:`emff_controller.unloading`, paper eq. 4-2-5). Connect ``mu_dc`` to the plant's ``mu_dc``.

``mu_dc`` is computed in ``doStep`` from the inputs at its start: zero in Initialization Mode and
until the first step."""
from __future__ import annotations

import numpy as np

from emff_controller.unloading import UnloadingParams, unloading_dipole
from emff_fmus.formation import add_signals
from fmi_adapter.fmu_state import state_array, state_fields
from fmi_adapter.slave import EmffSlave


class MomentumUnloader(EmffSlave):
    description = ("Momentum unloading by the chief's magnetorquers: DC dipole k_dc/|B_e|^2 (h x B_e) on the "
                   "chief satellite (paper eq. 4-2-5)")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        n, t = self.n, self.table
        self.unloading_parameters = t.parameters(UnloadingParams, n)
        self.state = {name: np.zeros((n, 3)) for name in ("sigma", "h")}
        self.B_earth, self.mu_dc = np.zeros(3), np.zeros((n, 3))
        add_signals(t, "input", {**self.state, "B_earth": self.B_earth})
        add_signals(t, "output", {"mu_dc": self.mu_dc})
        self.unloading: UnloadingParams | None = None

    def _initialise(self):
        unloading = self.unloading_parameters.build()
        unloading.validate(self.n)
        self.unloading = unloading

    def _step(self, t, h):
        u = self.unloading
        self.mu_dc[...] = unloading_dipole(self.state["h"], self.state["sigma"], self.B_earth, u.chief - 1, u.k_dc)

    def _internal_state(self):
        return {"mu_dc": self.mu_dc.tolist()}

    def _restore_internal(self, state):
        state_fields(state, ("mu_dc",))
        mu_dc = state_array(state["mu_dc"], "mu_dc", self.mu_dc.shape)
        if self.initialised:
            self._initialise()
        self.mu_dc[...] = mu_dc
