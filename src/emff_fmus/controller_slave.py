"""The controller adapters' common part: the formation's parameters and targets, the state as
inputs and the commands as outputs.

The commands are computed in ``doStep`` from the inputs at its start and held over the step: in
Initialization Mode, and until the first step, they are zero (a get of an output there validates
the parameters, see :mod:`fmi_adapter.slave`)."""
from __future__ import annotations

import numpy as np

from emff_controller.kinematics import ControllerParams
from emff_fmus.formation import COMMANDS, EARTH_FIELD, STATE, add_signals, configured_defaults
from fmi_adapter.fmu_state import state_array, state_fields, state_list
from fmi_adapter.slave import EmffSlave


class ControllerSlave(EmffSlave):
    """Base of the controller adapters: the formation's parameters and targets
    (:class:`~emff_controller.kinematics.ControllerParams` but its ``L_d`` and ``gains``), the
    state as inputs and the commands as outputs. Subclasses register their own parameters and
    implement ``_initialise`` (setting ``self.params``) and ``_commands(t)`` returning a ControlOutput."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        n, t = self.n, self.table
        self.formation = t.parameters(ControllerParams, n, exclude=EARTH_FIELD + ("L_d", "gains"),
                                      defaults=configured_defaults(self))
        self.state = {name: np.zeros((n, 3)) for name in STATE}
        add_signals(t, "input", self.state)
        self.f_cmd, self.tau_cmd, self.hdot_cmd = (np.zeros((n, 3)) for _ in COMMANDS)
        add_signals(t, "output", {name: getattr(self, name) for name in COMMANDS})

    def _controller_params(self, **given) -> ControllerParams:
        """The validated :class:`ControllerParams` of the slave's values and ``given`` fields."""
        params = self.formation.build(**given)
        params.validate()
        return params

    def _step(self, t, h):
        out = self._commands(t)
        self.f_cmd[...], self.tau_cmd[...], self.hdot_cmd[...] = out.f_cmd, out.tau_cmd, out.hdot_cmd

    def _commands(self, t: float):
        raise NotImplementedError

    def _internal_state(self):
        return {"commands": [a.tolist() for a in (self.f_cmd, self.tau_cmd, self.hdot_cmd)]}

    def _restore_internal(self, state):
        state_fields(state, ("commands",))
        commands = (self.f_cmd, self.tau_cmd, self.hdot_cmd)
        values = [state_array(value, name, array.shape)
                  for value, name, array in zip(state_list(state["commands"], "commands", 3), COMMANDS, commands)]
        if self.initialised:
            self._initialise()
        for array, value in zip(commands, values):
            array[...] = value
