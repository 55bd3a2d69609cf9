"""OrbitPlant: FMI 2.0 co-simulation adapter of the EMFF plant (physics in :mod:`orbit_plant`).

Integrates n satellites' relative translation (frame I), attitude (MRP, B_j/I) and wheel momentum
between communication points with classical RK4 in equal substeps of at most ``max_step``; in the
instantaneous EM model the substep also resolves the AC period (``steps_per_ac_period`` per
2π/ω_f). Inputs are held over a communication step. ``f_em``/``tau_em`` are the cycle-averaged
electromagnetic force and torque of the current dipole inputs at the current configuration.
With ``step_mean_outputs`` the state outputs are the means over the last step (for a controller
that samples the instantaneous model once per AC period); L, P, f_em, tau_em stay end values.
In Initialization Mode the outputs hold the initial state of the parameters set so far (with its
L and P, f_em/tau_em of the dipole inputs and B_earth at the start time): a non-finite input set
there is an error at ``exitInitializationMode``.
"""
from __future__ import annotations

import numpy as np

from emff_fmus.formation import STATE, add_frequency_signals, add_signals, configured_defaults, configured_multiplexing
from fmi_adapter.fmu_state import state_array, state_fields
from fmi_adapter.slave import EmffSlave
from modelbase.errors import ModelInputError
from orbit_plant.dynamics import PlantInputs, propagate, published_outputs
from orbit_plant.parameters import InitialState, IntegratorSettings, PlantParams


class OrbitPlant(EmffSlave):
    description = ("Relative orbit, attitude and reaction-wheel dynamics of n EMFF satellites "
                   "under far-field dipole (or near-field coil) forces and torques (Takahashi, Sakamoto, Sakai, JGCD)")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        n, t = self.n, self.table
        self.plant_parameters = t.parameters(PlantParams, n, defaults=configured_defaults(self))
        self.integrator_parameters = t.parameters(IntegratorSettings, n)
        self.initial_parameters = t.parameters(InitialState, n)
        self.multiplexing = configured_multiplexing(self)
        self.inputs = PlantInputs.zeros(n, self.multiplexing.frequencies)
        self.X = np.zeros((5, n, 3))
        self.state_out = np.zeros((5, n, 3))     # published r, v, sigma, omega, h
        self._mean = np.zeros((5, n, 3))
        self.L, self.P, self.B_earth = np.zeros(3), np.zeros(3), np.zeros(3)
        self.f_em, self.tau_em = np.zeros((n, 3)), np.zeros((n, 3))
        self.params: PlantParams | None = None
        self.integrator: IntegratorSettings | None = None
        u = self.inputs
        add_signals(t, "input", {"mu_sin": u.mu_sin, "mu_cos": u.mu_cos, "mu_dc": u.mu_dc, "hdot_cmd": u.hdot_cmd})
        add_signals(t, "output", {**dict(zip(STATE, self.state_out)), "L": self.L, "P": self.P, "f_em": self.f_em,
                                  "tau_em": self.tau_em, "B_earth": self.B_earth})
        if self.multiplexing.frequencies > 1:
            add_frequency_signals(t, "input", u.mu_sin_q, u.mu_cos_q)

    # -- lifecycle ---------------------------------------------------------------------------
    def _build_params(self) -> tuple[PlantParams, IntegratorSettings]:
        params = self.plant_parameters.build(multiplexing=self.multiplexing)
        integrator = self.integrator_parameters.build()
        params.validate()
        integrator.validate()
        return params, integrator

    def _initialise(self):
        params, integrator = self._build_params()
        initial = self.initial_parameters.build()
        initial.validate(params)
        self.X[...] = initial.state()
        self.params, self.integrator = params, integrator
        self.table.check_inputs()   # f_em and tau_em are outputs of the dipole inputs from the start
        self._publish(self.clock.time, self.X)

    def _step(self, t, h):
        self.integrator.check_work(h, self.params)
        try:
            X = propagate(t, self.X, self.inputs, self.params, h, max_step=self.integrator.max_step,
                          steps_per_ac_period=self.integrator.steps_per_ac_period, mean=self._mean)
        except ModelInputError as exc:   # from a finite state and inputs: the state left floating point
            raise ModelInputError(f"the state diverged in the step from t = {t:g} s ({exc}): inputs or "
                                  f"parameters beyond the model's range (mass, inertia, dipoles)") from None
        self.X[...] = X
        self._publish(t + h, self._mean if self.integrator.step_mean_outputs else self.X)

    def _publish(self, t, state):
        self.state_out[...] = state
        published_outputs(self.X, self.inputs, self.params, self.L, self.P, self.f_em, self.tau_em)
        self.B_earth[:] = self.params.orbit.earth_field(t)

    # -- FMU state (rollback) ----------------------------------------------------------------
    def _internal_state(self):
        return {"X": self.X.tolist(), "state_out": self.state_out.tolist()}

    def _restore_internal(self, state):
        state_fields(state, ("X", "state_out"))
        X, published = (state_array(state[key], key, self.X.shape) for key in ("X", "state_out"))
        self.params, self.integrator = self._build_params() if self.initialised else (None, None)
        self.X[...] = X
        if self.params is not None:
            self._publish(self.clock.time, published)
