"""Whole-system FMU of one scenario: the project's Gauss-Seidel master (:mod:`emff_system.master`)
running the component FMUs of an SSP shipped in ``resources/``.

``build.py`` builds one per scenario (``fmus/Maintenance.fmu``, …), so that
``fmpy simulate fmus/Maintenance.fmu --stop-time … --output-interval …`` runs the closed loop.
A communication step of the host is split into inner steps of ``inner_step_size`` (the SSP's
step, 0.1 s by default); it must be a whole multiple of it. The component FMUs step Gauss-Seidel
((unloader →) controller → allocator → plant), so there is no extra delay per link. Needs FMPy in
the host's Python environment.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

from emff_system.errors import MasterError
from emff_system.master import Master
from emff_fmus.formation import SIGNALS
from emff_system.scenarios import ac_phase_drift
from fmi_adapter.slave import EmffSlave
from orbit_plant.declared import description_of
from orbit_plant.errors import ModelInputError
from orbit_plant.parameters import IntegratorSettings, PlantParams

OUTPUTS = (("plant", "r"), ("plant", "v"), ("plant", "sigma"), ("plant", "omega"), ("plant", "h"),
           ("plant", "L"), ("plant", "P"), ("allocator", "mu_sin"), ("allocator", "mu_cos"),
           ("controller", "f_cmd"), ("controller", "hdot_cmd"))   # (component, signal): published outputs
UNLOADER_OUTPUTS = (("unloader", "mu_dc"),)

class EmffSystemFmu(EmffSlave):
    description = "Closed-loop EMFF system (plant, controller, dipole allocator) of one of the paper's scenarios"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.modelName = self.config.get("model_name", "EmffSystem")
        self.description = self.config.get("title", self.description)
        n, t = self.n, self.table
        self.ssp_file = self.config.get("ssp", "")
        self.scenario = self.config.get("scenario", "")
        self.inner_step_size = float(self.config.get("step_size", 0.1))
        if "stop_time" in self.config:
            self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=float(self.config["stop_time"]),
                                                        step_size=1.0)
        self.em_model = 0
        self.step_mean_outputs = False
        t.real("inner_step_size", "parameter", "s", "step of the inner Gauss-Seidel master (communication step "
                                                    "of the component FMUs)")
        t.integer("em_model", "parameter", "plant: " + description_of(PlantParams, "em_model"))
        t.boolean("step_mean_outputs", "parameter", "plant: " + description_of(IntegratorSettings, "step_mean_outputs"))
        self.values = {}
        for component, base in OUTPUTS + (UNLOADER_OUTPUTS if self.config.get("unloader") else ()):
            self.values[(component, base)] = array = np.zeros((3,) if base in ("L", "P") else (n, 3))
            t.array(base, array, "output", *SIGNALS[base])
        self.residual, self.status = 1.0, 2
        t.real("residual", "output", "1", "dipole allocator: max relative error of the generated forces and torques")
        t.integer("status", "output", "dipole allocator: 0 solved, 1 held the last solution, 2 no solution yet")
        self.failures = 0
        t.integer("failures", "output", "dipole allocator: allocations that failed since initialisation")
        self.master = self._outputs = None

    def _initialise(self):
        if not (np.isfinite(self.inner_step_size) and self.inner_step_size > 0.0):
            raise ModelInputError(f"inner_step_size = {self.inner_step_size!r} s must be finite and positive")
        if self.em_model not in (0, 1):
            raise ModelInputError(f"em_model = {self.em_model} must be 0 (averaged) or 1 (instantaneous)")
        try:
            self.master = Master(Path(self.resources) / self.ssp_file, scenario=self.scenario, log_level=5,
                                 logger_proxy=False)   # the host's FMPy may use the proxy for this FMU
            self.master.initialise(self.clock.time, overrides={"plant": {"em_model": self.em_model,
                                                                         "step_mean_outputs": self.step_mean_outputs}})
            self._warn_if_not_ac_synchronous()
            self._outputs = self.master.probe([f"{component}.{base}" for component, base in self.values]
                                              + ["allocator.residual", "allocator.status", "allocator.failures"])
            self._publish()
        except MasterError as exc:
            raise ModelInputError(str(exc)) from None

    def _warn_if_not_ac_synchronous(self):
        """In the instantaneous model an inner step of whole AC periods keeps the sampled AC phase
        fixed (README: "Why one AC period per step"); warn otherwise."""
        if not self.em_model:
            return
        omega_f = self.master.probe(["plant.ac_frequency"]).read()[0]
        drift = ac_phase_drift(self.inner_step_size, omega_f)
        if drift:
            self.log(f"em_model = 1: inner_step_size = {self.inner_step_size:g} s {drift}", Fmi2Status.warning)

    def _step(self, t, h):
        count = int(round(h / self.inner_step_size))
        if count < 1 or abs(count * self.inner_step_size - h) > 1e-9 * max(1.0, h):
            raise ModelInputError(f"communicationStepSize = {h!r} s must be a whole multiple of "
                                  f"inner_step_size = {self.inner_step_size!r} s")
        try:
            for _ in range(count):
                self.master.step(self.inner_step_size)
            self._publish()
        except MasterError as exc:
            raise ModelInputError(str(exc)) from None

    def _publish(self):
        *arrays, residual, status, failures = self._outputs.arrays()
        for array, values in zip(self.values.values(), arrays):
            array.ravel()[:] = values
        self.residual, self.status, self.failures = float(residual[0]), int(status[0]), int(failures[0])

    def terminate(self):
        if self.master is not None:
            self.master.close()
            self.master = None
