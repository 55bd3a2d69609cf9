"""DipoleAllocator: FMI 2.0 adapter of the AC dipole allocation (:mod:`dipole_allocator.allocation`).

At each ``doStep(t, h)`` the commanded forces and torques sampled at t are turned into the sine
and cosine dipole amplitudes (frame I) for [t, t + h], warm-started from the previous solution.
With ``ac_phase = 1`` and ``geomagnetic_field`` on, the outputs are that solution with its common
AC phase rotated to minimise the geomagnetic mean-rate drift over [t, t + h] in the field
``B_earth`` sampled at t
(:func:`dipole_allocator.phase.cancel_drift`; t is the FMU's own ``t0 + k·h``); the warm start
keeps the solution as solved.
A failed allocation holds the last good dipoles, sets ``status`` and logs a warning (or, with
``stop_on_failure``, returns fmi2Error).

Initial outputs (in Initialization Mode, from the first get of an output, and after
``exitInitializationMode``): the allocation of the inputs set so far, or, while the positions are
all zero (not yet connected), no solution (zero dipoles, ``status`` 2, ``residual`` 1).
"""
from __future__ import annotations

import numpy as np
from pythonfmu.enums import Fmi2Status

from dipole_allocator.allocation import (FEASIBLE, NO_SOLUTION, REALISED, SOLVED, STATUS_DESCRIPTION,
                                         DipoleAllocator as Allocator)
from dipole_allocator.phase import cancel_drift
from dipole_allocator.settings import CANCEL_DRIFT, AllocatorSettings
from emff_fmus.formation import add_frequency_signals, add_signals, configured_multiplexing
from fmi_adapter.fmu_state import state_array, state_fields, state_list, state_number
from fmi_adapter.slave import EmffSlave
from modelbase.errors import ModelInputError
from orbit_plant.electromagnetics import check_separation


class DipoleAllocator(EmffSlave):
    description = ("AC dipole allocation for EMFF: sine/cosine dipole amplitudes realising commanded "
                   "forces and torques (objective 0 minimum dipole norm, 1 minimum generated torque)")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        n, t = self.n, self.table
        self.settings_parameters = t.parameters(AllocatorSettings, n)
        self.r, self.f_cmd, self.tau_cmd = (np.zeros((n, 3)) for _ in range(3))
        self.B_earth = np.zeros(3)
        add_signals(t, "input", {"r": self.r, "f_cmd": self.f_cmd, "tau_cmd": self.tau_cmd, "B_earth": self.B_earth})
        self.mu_sin, self.mu_cos = np.zeros((n, 3)), np.zeros((n, 3))
        add_signals(t, "output", {"mu_sin": self.mu_sin, "mu_cos": self.mu_cos})
        self.residual, self.status, self.iterations = 1.0, NO_SOLUTION, 0
        t.real("residual", "output", "1", "max relative error of the generated forces and torques, all satellites")
        t.integer("status", "output", STATUS_DESCRIPTION)
        t.integer("iterations", "output", "solver iterations of the last allocation")
        self.failures = 0
        t.integer("failures", "output", "allocations that failed (held or no solution) since initialisation")
        self.multiplexing = configured_multiplexing(self)
        extra = self.multiplexing.frequencies - 1
        self.mu_sin_q, self.mu_cos_q = np.zeros((extra, n, 3)), np.zeros((extra, n, 3))
        if extra:
            add_frequency_signals(t, "output", self.mu_sin_q, self.mu_cos_q)
        self.settings: AllocatorSettings | None = None
        self.allocator = None

    def _make_allocator(self):
        settings = self.settings_parameters.build(multiplexing=self.multiplexing)
        settings.validate()
        self.settings = settings
        return Allocator(self.n, settings)

    def _initialise(self):
        self.allocator = self._make_allocator()
        self.failures = 0
        if np.any(self.r):  # inputs already connected: consistent initial outputs
            self.table.check_inputs()
            self._allocate(self.clock.time)

    def _step(self, t, h):
        if not np.any(self.r):  # a master that starts connections at 0 has not delivered positions yet
            self.log(f"t = {t:g} s: positions are all zero (not yet connected?); no allocation", Fmi2Status.warning)
            return
        self._allocate(t)

    def _allocate(self, t: float):
        """Allocate the inputs for the step starting at ``t`` (s)."""
        check_separation(self.r, 1e-6)
        result = self.allocator.solve(self.r, self.f_cmd, self.tau_cmd)
        mu_sin, mu_cos = result.mu_sin, result.mu_cos
        if self.settings.ac_phase == CANCEL_DRIFT and self.settings.geomagnetic_field:
            mu_sin, mu_cos = cancel_drift(mu_sin, mu_cos, self.B_earth, self.settings.ac_frequency, t)
        if self.multiplexing.frequencies > 1:   # the rows by frequency (dipole_allocator.unknowns)
            mu_sin, mu_cos = (self.allocator.unknowns.per_frequency(rows) for rows in (mu_sin, mu_cos))
            self.mu_sin_q[...], self.mu_cos_q[...] = mu_sin[1:], mu_cos[1:]
            mu_sin, mu_cos = mu_sin[0], mu_cos[0]
        self.mu_sin[...], self.mu_cos[...] = mu_sin, mu_cos
        self.residual, self.status, self.iterations = result.residual, result.status, result.iterations
        if result.status not in REALISED:
            self.failures += 1
            message = f"t = {t:g} s: allocation failed, {result.message}; " + (
                "holding the last solution" if result.status != NO_SOLUTION else "dipoles set to zero")
            if self.settings.stop_on_failure:
                raise ModelInputError(message)
            self.log(message, Fmi2Status.warning)

    def _internal_state(self):
        return {"allocator": None if self.allocator is None else self.allocator.state(),
                "outputs": [self.mu_sin.tolist(), self.mu_cos.tolist(), self.residual, self.status, self.iterations,
                            self.failures]}

    def _restore_internal(self, state):
        state_fields(state, ("allocator", "outputs"))
        mu_sin, mu_cos, residual, status, iterations, failures = state_list(state["outputs"], "outputs", 6)
        shape = self.mu_sin.shape
        mu_sin, mu_cos = state_array(mu_sin, "mu_sin", shape), state_array(mu_cos, "mu_cos", shape)
        residual = state_number(residual, "residual", low=0.0)
        status = state_number(status, "status", integer=True, low=SOLVED, high=FEASIBLE)
        iterations = state_number(iterations, "iterations", integer=True, low=0)
        failures = state_number(failures, "failures", integer=True, low=0)
        warm = state["allocator"]
        if warm is None and self.initialised:
            raise ModelInputError("this FMU state of an initialised allocator has no allocator memory")
        allocator = None
        if warm is not None:
            self._check_warm_start(warm)
            allocator = self._make_allocator()
            allocator.restore(warm)
        self.allocator = allocator
        self.mu_sin[...], self.mu_cos[...] = mu_sin, mu_cos
        self.residual, self.status, self.iterations, self.failures = residual, status, iterations, failures

    def _check_warm_start(self, warm) -> None:
        """Raise :class:`ModelInputError` unless ``warm`` is the allocator's warm-start memory
        (:meth:`dipole_allocator.allocation.WarmStart.to_json`) for n satellites."""
        state_fields(warm, ("last", "previous", "retry"), "allocator memory")
        rows = int(self.multiplexing.members.sum())   # one per satellite and frequency it uses
        shape, size = (rows, 3), 6 * rows
        if warm["last"] is not None:
            mu_sin, mu_cos, residual, iterations, status, message, nu = state_list(warm["last"], "last solution", 7)
            state_array(mu_sin, "last mu_sin", shape), state_array(mu_cos, "last mu_cos", shape)
            state_number(residual, "last residual", low=0.0)
            state_number(iterations, "last iterations", integer=True, low=0)
            state_number(status, "last status", integer=True, low=SOLVED, high=FEASIBLE)
            if not isinstance(message, str):
                raise ModelInputError("this FMU state's last solution has no message text")
            if nu is not None:
                _vector(nu, "last multipliers")
        if warm["previous"] is not None:
            x, nu = state_list(warm["previous"], "previous point", 2)
            state_array(x, "previous point", (size,))
            if nu is not None:
                _vector(nu, "previous multipliers")
        if warm["retry"] is not None:
            state_array(warm["retry"], "retry point", (size,))


def _vector(value, name: str) -> None:
    """Raise :class:`ModelInputError` unless ``value`` of an FMU state is a finite 1-D list of numbers."""
    state_array(value, name, (len(value),) if isinstance(value, list) else (-1,))
