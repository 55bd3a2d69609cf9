"""Whole-system FMU of one scenario: the project's Gauss-Seidel master (:mod:`cosim.algorithm.master`)
running the component FMUs of an SSP shipped in ``resources/``, in-process: the master calls the
components' Python slaves (the adapters and cores the component FMUs are made of) directly
instead of through their binaries (:class:`~cosim.fmi.python_slave.PythonSlave`), with the same
results, statuses, messages and FMU states as through FMI.

``build.py`` builds one per scenario (``fmus/Maintenance.fmu``, …), so that
``fmpy simulate fmus/Maintenance.fmu`` runs the closed loop. The component FMUs step Gauss-Seidel
((unloader →) controller → allocator → plant), so there is no extra delay per link.

Stepping: a host communication step of up to :data:`MAX_INNER_STEPS` inner steps is split into whole
inner steps of ``inner_step_size`` (the SSP's step, 0.1 s by default) and, when it is not a whole multiple of it,
one shorter last inner step. The inner master's time stays exact: it is rebased at every host
communication point (the FMU's own ``t0 + k·h``) and before the shorter step, and the component
FMUs rebase their own step counts at the times it passes (:class:`fmi_adapter.lifecycle.StepClock`).
Host steps that are multiples give the same results as always.

State: ``fmi2GetFMUstate``/``fmi2SetFMUstate`` (and serialisation) carry every component's
serialised FMU state (base64 in the JSON state) and the inner master's time; the outputs, among
them the allocator's failure count, are published again from the restored components.

In Initialization Mode the outputs are those of the initialised system (the scenario's initial
state, dipoles and status before any step), computed at the first get of an output. Needs FMPy
in the host's Python environment.
"""
from __future__ import annotations

import base64
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

from cosim.algorithm.master import Master
from cosim.errors import MasterError
from dipole_allocator.allocation import NO_SOLUTION, STATUS_DESCRIPTION
from emff_fmus.formation import SIGNALS
from emff_system.contract import role_contracts
from emff_system.scenarios import ac_phase_drift
from fmi_adapter.fmu_state import state_fields, state_list, state_number
from fmi_adapter.slave import EmffSlave
from modelbase.declared import description_of
from modelbase.errors import ModelInputError
from modelbase.names import element_name
from orbit_plant.formation import DEFAULT_COIL_RADIUS
from orbit_plant.parameters import IntegratorSettings, PlantParams

OUTPUTS = (("plant", "r"), ("plant", "v"), ("plant", "sigma"), ("plant", "omega"), ("plant", "h"),
           ("plant", "L"), ("plant", "P"), ("allocator", "mu_sin"), ("allocator", "mu_cos"),
           ("controller", "f_cmd"), ("controller", "hdot_cmd"))   # (component, signal): published outputs
UNLOADER_OUTPUTS = (("unloader", "mu_dc"),)
MAX_INNER_STEPS = 10 ** 6   # per host communication step (about 13 min of the averaged closed loop)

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
        self.coil_radius = DEFAULT_COIL_RADIUS
        self.step_mean_outputs = False
        t.real("inner_step_size", "parameter", "s", "step of the inner Gauss-Seidel master (communication step "
                                                    "of the component FMUs)")
        t.integer("em_model", "parameter", "plant: " + description_of(PlantParams, "em_model"))
        t.real("coil_radius", "parameter", "m", "plant: radius of every satellite's three orthogonal circular coils, "
                                                "centred at its centre of mass along its body axes (em_model 2)")
        t.boolean("step_mean_outputs", "parameter", "plant: " + description_of(IntegratorSettings, "step_mean_outputs"))
        self.values = {}
        for component, base in OUTPUTS + (UNLOADER_OUTPUTS if self.config.get("unloader") else ()):
            self.values[(component, base)] = array = np.zeros((3,) if base in ("L", "P") else (n, 3))
            t.array(base, array, "output", *SIGNALS[base])
        self.residual, self.status = 1.0, NO_SOLUTION
        t.real("residual", "output", "1", "dipole allocator: max relative error of the generated forces and torques")
        t.integer("status", "output", f"dipole allocator: {STATUS_DESCRIPTION}")
        self.failures = 0
        t.integer("failures", "output", "dipole allocator: allocations that failed since initialisation")
        self.master = self._outputs = None
        self.omega_f = None         # the plant's ω_f (rad/s), read in the instantaneous model
        self._warned_short_step = False   # about a shorter inner step that breaks AC synchronism

    def _check_parameters(self):
        if not (np.isfinite(self.inner_step_size) and self.inner_step_size > 0.0):
            raise ModelInputError(f"inner_step_size = {self.inner_step_size!r} s must be finite and positive")
        if self.em_model not in (0, 1, 2):
            raise ModelInputError(f"em_model = {self.em_model} must be 0 (averaged), 1 (instantaneous) or 2 "
                                  f"(near-field)")
        if not (np.isfinite(self.coil_radius) and self.coil_radius > 0.0):
            raise ModelInputError(f"coil_radius = {self.coil_radius!r} m must be finite and positive")

    def _initialise(self):
        self._check_parameters()
        with _as_model_error():
            self._load()
            radii = {element_name("coil_radius", (j + 1,)): self.coil_radius for j in range(self.n)} if self.em_model == 2 else {}
            self.master.initialise(self.clock.time, overrides={"plant": {"em_model": self.em_model, **radii,
                                                                         "step_mean_outputs": self.step_mean_outputs}})
            self.omega_f = self.master.probe(["plant.ac_frequency"]).read()[0] if self.em_model else None
            self._warned_short_step = False
            self._warn_if_not_ac_synchronous(self.inner_step_size, f"inner_step_size = {self.inner_step_size:g} s")
            self._publish()

    def _load(self):
        """The master and its components (once per instance) and the reader of the published outputs."""
        if self.master is not None:
            return
        self.master = Master(Path(self.resources) / self.ssp_file, scenario=self.scenario, log_level=5,
                             logger_proxy=False,   # the host's FMPy may use the proxy for this FMU
                             in_process=True,      # the components' slaves, of this FMU's package
                             contracts=role_contracts())
        self._outputs = self.master.probe([f"{component}.{base}" for component, base in self.values]
                                          + ["allocator.residual", "allocator.status", "allocator.failures"])

    def _warn_if_not_ac_synchronous(self, step: float, what: str) -> bool:
        """In the instantaneous model an inner step of whole AC periods keeps the sampled AC phase
        fixed (docs/validation.md: "Why one AC period per step"); warn otherwise (``what`` names the step).
        Returns whether it warned."""
        drift = ac_phase_drift(step, self.omega_f) if self.em_model else None
        if drift:
            self.log(f"em_model = {self.em_model}: {what} {drift}", Fmi2Status.warning)
        return drift is not None

    def inner_steps(self, h: float) -> tuple[int, float]:
        """How a host step of ``h`` s is taken: (number of whole inner steps, the shorter last step
        in s or 0.0). A step within 1e-9 (relative) of a whole multiple counts as that multiple."""
        count = int(round(h / self.inner_step_size))
        if count >= 1 and abs(count * self.inner_step_size - h) <= 1e-9 * max(1.0, h):
            return count, 0.0
        count = int(h // self.inner_step_size)
        return count, h - count * self.inner_step_size

    def _step(self, t, h):
        if not h / self.inner_step_size <= MAX_INNER_STEPS:
            raise ModelInputError(f"communicationStepSize = {h!r} s is more than {MAX_INNER_STEPS:.0e} inner steps of "
                                  f"inner_step_size = {self.inner_step_size!r} s: take shorter communication steps")
        count, rest = self.inner_steps(h)
        with _as_model_error():
            self.master.rebase(t)
            for _ in range(count):
                self.master.step(self.inner_step_size)
            if rest:
                if not self._warned_short_step:   # once, not at every host step
                    self._warned_short_step = self._warn_if_not_ac_synchronous(
                        rest, f"communicationStepSize = {h:g} s ends with an inner step of {rest:g} s, which")
                self.master.rebase(t + count * self.inner_step_size)
                self.master.step(rest)
            self._publish()

    def _publish(self):
        *arrays, residual, status, failures = self._outputs.arrays()
        for array, values in zip(self.values.values(), arrays):
            array.ravel()[:] = values
        self.residual, self.status, self.failures = float(residual[0]), int(status[0]), int(failures[0])

    def _internal_state(self):
        return {"master": self.master.get_state() if self.initialised else None}

    def _restore_internal(self, state):
        state_fields(state, ("master",))
        if state["master"] is None:
            return
        self._check_master_state(state["master"])
        self._check_parameters()
        with _as_model_error():
            if self.master is None:   # a state restored into a fresh instance: build the system first
                self._initialise()
            self.master.set_state(state["master"])
            self._publish()

    @staticmethod
    def _check_master_state(master) -> None:
        """Raise :class:`ModelInputError` unless ``master`` has the layout of :meth:`Master.get_state`
        (the components' serialized states are checked by the components)."""
        state_fields(master, ("time", "components"), "master state")
        start, k, time = state_list(master["time"], "master time", 3)
        state_number(start, "master start time"), state_number(time, "master time")
        state_number(k, "master step count", integer=True, low=0)
        components = master["components"]
        if not isinstance(components, dict):
            raise ModelInputError("this FMU state's master components are not an object")
        for name, blob in components.items():
            try:
                base64.b64decode(blob, validate=True)
            except (TypeError, ValueError):
                raise ModelInputError(f"this FMU state's state of component {name} is not base64 text") from None

    def terminate(self):
        """Release the component FMUs (also after a failure: an exception here would be fatal)."""
        def close():
            if self.master is not None:
                master, self.master = self.master, None
                master.close()

        self.guard.run("terminate", close)


@contextmanager
def _as_model_error():
    """The master's errors (naming component, call, time and the FMU's message) as model errors."""
    try:
        yield
    except MasterError as exc:
        raise ModelInputError(str(exc)) from None
