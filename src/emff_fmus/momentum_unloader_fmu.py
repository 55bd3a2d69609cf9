"""MomentumUnloader: FMI 2.0 adapter of the chief's magnetorquer unloading law
(:mod:`emff_controller.unloading`, paper eq. 4-2-5). Connect ``mu_dc`` to the plant's ``mu_dc``."""
from __future__ import annotations

import numpy as np

from emff_controller.unloading import unloading_dipole
from emff_fmus.formation import add_state
from fmi_adapter.slave import EmffSlave
from orbit_plant.errors import ModelInputError


class MomentumUnloader(EmffSlave):
    description = ("Momentum unloading by the chief's magnetorquers: DC dipole k_dc/|B_e|^2 (h x B_e) on the "
                   "chief satellite (paper eq. 4-2-5)")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        n, t = self.n, self.table
        self.chief = n
        self.k_dc = 0.02
        t.integer("chief", "parameter", "satellite that unloads (1-based; default n, the paper's satellite 5)")
        t.real("k_dc", "parameter", "1/s", "unloading gain k_DC (paper: 0.02)")
        self.state = {name: np.zeros((n, 3)) for name in ("sigma", "h")}
        add_state(t, "input", self.state, names=("sigma", "h"))
        self.B_earth = np.zeros(3)
        t.array("B_earth", self.B_earth, "input", "T", "geomagnetic field at the formation centre, {axis}, frame I")
        self.mu_dc = np.zeros((n, 3))
        t.array("mu_dc", self.mu_dc, "output", "A.m2",
                "DC dipole of satellite {j}, {axis}, frame I (non-zero only for the chief)")

    def _initialise(self):
        if not 1 <= self.chief <= self.n:
            raise ModelInputError(f"chief = {self.chief} must lie in 1..{self.n}")
        if not (np.isfinite(self.k_dc) and self.k_dc >= 0.0):
            raise ModelInputError(f"k_dc = {self.k_dc!r} 1/s must be finite and non-negative")

    def _step(self, t, h):
        self.mu_dc[...] = unloading_dipole(self.state["h"], self.state["sigma"], self.B_earth,
                                           self.chief - 1, self.k_dc)

    def _internal_state(self):
        return {"mu_dc": self.mu_dc.tolist()}

    def _restore_internal(self, state):
        self.mu_dc[...] = state["mu_dc"]
