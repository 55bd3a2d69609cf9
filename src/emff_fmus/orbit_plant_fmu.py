"""OrbitPlant: FMI 2.0 co-simulation adapter of the EMFF plant (physics in :mod:`orbit_plant`).

Integrates n satellites' relative translation (frame I), attitude (MRP, B_j/I) and wheel momentum
between communication points with classical RK4 in equal substeps of at most ``max_step``; in the
instantaneous EM model the substep also resolves the AC period (``steps_per_ac_period`` per
2π/ω_f). Inputs are held over a communication step. ``f_em``/``tau_em`` are the cycle-averaged
electromagnetic force and torque of the current dipole inputs at the current configuration.
With ``step_mean_outputs`` the state outputs are the means over the last step (for a controller
that samples the instantaneous model once per AC period); L, P, f_em, tau_em stay end values.
"""
from __future__ import annotations

import numpy as np

from emff_fmus.formation import add_formation_parameters, add_state, orbit_of
from fmi_adapter.slave import EmffSlave
from orbit_plant.attitude import mrp_shadow
from orbit_plant.dynamics import R, SIGMA, PlantInputs, propagate, published_outputs
from orbit_plant.errors import ModelInputError, check_finite
from orbit_plant.parameters import PlantParams
from orbit_plant.electromagnetics import check_separation
from orbit_plant.formation import default_positions

STATE_NAMES = ("r0", "v0", "sigma0", "omega0", "h0")


class OrbitPlant(EmffSlave):
    description = ("Relative orbit, attitude and reaction-wheel dynamics of n EMFF satellites "
                   "under far-field dipole forces and torques (Takahashi, Sakamoto, Sakai, JGCD)")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        n = self.n
        add_formation_parameters(self, self.table, n, self.config["rw_count"])
        self.ac_frequency = 8.0 * np.pi
        self.em_model = 0
        self.gravity_gradient = True
        self.geomagnetic_field = False
        self.min_distance = 1.0
        self.max_step = 0.1
        self.steps_per_ac_period = 16
        self.step_mean_outputs = False
        self.r0 = default_positions(n)
        self.v0, self.sigma0, self.omega0, self.h0 = (np.zeros((n, 3)) for _ in range(4))
        # inputs and state
        self.inputs = PlantInputs.zeros(n)
        self.X = np.zeros((5, n, 3))
        self.state_out = np.zeros((5, n, 3))     # published r, v, sigma, omega, h
        self._mean = np.zeros((5, n, 3))
        self.L, self.P, self.B_earth = np.zeros(3), np.zeros(3), np.zeros(3)
        self.f_em, self.tau_em = np.zeros((n, 3)), np.zeros((n, 3))
        self.params: PlantParams | None = None
        self._register()

    def _register(self):
        t = self.table
        t.real("ac_frequency", "parameter", "rad/s", "AC angular frequency omega_f of the coil dipoles")
        t.integer("em_model", "parameter", "electromagnetic model: 0 averaged over the AC period, 1 instantaneous")
        t.boolean("gravity_gradient", "parameter", "include the gravity-gradient (tidal) force and torque")
        t.boolean("geomagnetic_field", "parameter", "include the torque mu_j x B_e of the Earth's field")
        t.real("min_distance", "parameter", "m", "smallest separation allowed by the far-field dipole model")
        t.real("max_step", "parameter", "s", "largest RK4 substep")
        t.integer("steps_per_ac_period", "parameter", "RK4 substeps per AC period 2*pi/omega_f (instantaneous model)")
        t.boolean("step_mean_outputs", "parameter", "publish r, v, sigma, omega, h as their means over the last "
                                                    "communication step instead of their end values (L, P, f_em, "
                                                    "tau_em stay end values)")
        t.array("r0", self.r0, "parameter", "m", "initial position of satellite {j}, {axis}, frame I")
        t.array("v0", self.v0, "parameter", "m/s", "initial velocity of satellite {j}, {axis}, frame I")
        t.array("sigma0", self.sigma0, "parameter", "1", "initial MRP of B_{j} relative to I, {axis}")
        t.array("omega0", self.omega0, "parameter", "rad/s",
                "initial angular velocity of B_{j} relative to I, {axis}, body frame B_{j}")
        t.array("h0", self.h0, "parameter", "N.m.s",
                "initial wheel angular momentum of satellite {j}, {axis}, body frame B_{j} (0 without wheels)")
        u = self.inputs
        t.array("mu_sin", u.mu_sin, "input", "A.m2", "sine amplitude of the dipole of satellite {j}, {axis}, frame I")
        t.array("mu_cos", u.mu_cos, "input", "A.m2", "cosine amplitude of the dipole of satellite {j}, {axis}, frame I")
        t.array("mu_dc", u.mu_dc, "input", "A.m2", "DC dipole of satellite {j}, {axis}, frame I")
        t.array("hdot_cmd", u.hdot_cmd, "input", "N.m",
                "commanded wheel torque dh/dt of satellite {j}, {axis}, body frame B_{j} (ignored without wheels)")
        add_state(t, "output", dict(zip(("r", "v", "sigma", "omega", "h"), self.state_out)))
        t.array("L", self.L, "output", "N.m.s", "system angular momentum, {axis}, frame I (paper eq. 3-3)")
        t.array("P", self.P, "output", "kg.m/s", "system linear momentum, {axis}, frame I")
        t.array("f_em", self.f_em, "output", "N", "cycle-averaged EM force on satellite {j}, {axis}, frame I")
        t.array("tau_em", self.tau_em, "output", "N.m", "cycle-averaged EM torque on satellite {j}, {axis}, frame I")
        t.array("B_earth", self.B_earth, "output", "T", "geomagnetic field at the formation centre, {axis}, frame I")

    # -- lifecycle ---------------------------------------------------------------------------
    def _build_params(self) -> PlantParams:
        params = PlantParams(mass=self.mass.copy(), inertia=self.inertia.copy(), rw_count=self.rw_count,
                             orbit=orbit_of(self), em_model=self.em_model, ac_frequency=self.ac_frequency,
                             gravity_gradient=self.gravity_gradient, geomagnetic_field=self.geomagnetic_field,
                             min_distance=self.min_distance)
        params.validate()
        for name in ("max_step",):
            if not (np.isfinite(getattr(self, name)) and getattr(self, name) > 0.0):
                raise ModelInputError(f"{name} = {getattr(self, name)!r} s must be finite and positive")
        if self.steps_per_ac_period < 4:
            raise ModelInputError(f"steps_per_ac_period = {self.steps_per_ac_period} must be at least 4")
        return params

    def _initialise(self):
        params = self._build_params()
        for i, name in enumerate(STATE_NAMES):
            check_finite(name, getattr(self, name))
            self.X[i] = getattr(self, name)
        for j in range(params.rw_count, self.n):
            if np.any(self.h0[j] != 0.0):
                raise ModelInputError(f"h0[{j + 1},*] must be 0: satellite {j + 1} carries no wheels "
                                      f"(rw_count = {params.rw_count})")
        check_separation(self.X[R], params.min_distance)
        self.X[SIGMA] = mrp_shadow(self.X[SIGMA])
        self.params = params
        self._publish(self.clock.time, self.X)

    def _step(self, t, h):
        self.X[...] = propagate(t, self.X, self.inputs, self.params, h, max_step=self.max_step,
                                steps_per_ac_period=self.steps_per_ac_period, mean=self._mean)
        self._publish(t + h, self._mean if self.step_mean_outputs else self.X)

    def _publish(self, t, state):
        self.state_out[...] = state
        published_outputs(self.X, self.inputs, self.params, self.L, self.P, self.f_em, self.tau_em)
        self.B_earth[:] = self.params.orbit.earth_field(t)

    # -- FMU state (rollback) ----------------------------------------------------------------
    def _internal_state(self):
        return {"X": self.X.tolist(), "state_out": self.state_out.tolist()}

    def _restore_internal(self, state):
        self.X[...] = np.asarray(state["X"])
        self.params = self._build_params() if self.initialised else None
        if self.params is not None:
            self._publish(self.clock.time, np.asarray(state.get("state_out", state["X"])))   # older states: end values
