"""The EMFF systems as data: the FMU each instance runs, the connections, the stepping order and
the formation parameters the instances share.

``build.py`` builds every model named here, writes one SSP per system
(:mod:`emff_system.archives`) and builds the system's scenario FMUs; the master reads the
stepping order, the shared-parameter names and the inputs meant to stay unconnected back from the
SSP's ``org.emff-fmi.master`` annotation. A connection names variables by
their base name, ``("plant.r", "controller.r")``; the SSP writer expands it per element
(``r[1,1]`` … ``r[n,3]``).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

from orbit_plant.multiplexing import COSINE, SINE, amplitude_name

# the formation's physical parameters, the coils' AC frequency and whether the Earth's field acts: every
# instance that declares one must use the same value
FORMATION = ("mass", "inertia", "rw_count", "altitude", "inclination", "raan", "arg_latitude0", "phase0",
             "greenwich0", "ac_frequency", "geomagnetic_field")
STATE = ("r", "v", "sigma", "omega", "h")   # the plant's state outputs, the controllers' inputs


def wire(source: str, target: str, *bases: str) -> tuple[tuple[str, str], ...]:
    """Connections ``source.base → target.base`` for each base name."""
    return tuple((f"{source}.{base}", f"{target}.{base}") for base in bases)


@dataclass(frozen=True, kw_only=True)
class System:
    """One SSP system."""

    name: str
    title: str
    instances: dict[str, str]                   # instance name → FMU model name, in the SSP's order
    connections: tuple[tuple[str, str], ...]    # ("source.base", "target.base")
    order: tuple[str, ...]                      # Gauss-Seidel stepping order: each reads what the earlier produced
    parameters: dict[str, dict[str, float]] = field(default_factory=dict)   # per instance, in every scenario
    shared_parameters: tuple[str, ...] = FORMATION   # base names all instances that have them must agree on
    scenario_fmus: dict[str, str] = field(default_factory=dict)   # whole-system FMU name → scenario it runs
    open_inputs: tuple[str, ...] = ()   # "instance.base": inputs meant to stay unconnected (keep their start values)

    def __post_init__(self):
        if sorted(self.order) != sorted(self.instances):
            raise ValueError(f"system {self.name}: stepping order {self.order} is not the instances "
                             f"{tuple(self.instances)}")
        targets = [target for _, target in self.connections]
        for end in [source for source, _ in self.connections] + targets:
            if end.partition(".")[0] not in self.instances:
                raise ValueError(f"system {self.name}: connection end {end!r} names no instance")
        doubled = sorted({target for target in targets if targets.count(target) > 1})
        if doubled:
            raise ValueError(f"system {self.name}: inputs fed twice: {doubled}")
        strays = [end for end in self.open_inputs if end.partition(".")[0] not in self.instances]
        if strays:
            raise ValueError(f"system {self.name}: open inputs of no instance: {strays}")
        unknown = set(self.parameters) - set(self.instances)
        if unknown:
            raise ValueError(f"system {self.name}: parameters for no instance: {sorted(unknown)}")


# controller → allocator → plant, the plant's state fed back to the controller (and the field to the allocator,
# for its ac_phase option)
_ACTUATION = (*wire("controller", "allocator", "f_cmd", "tau_cmd"), *wire("plant", "allocator", "r", "B_earth"),
              *wire("allocator", "plant", "mu_sin", "mu_cos"), *wire("controller", "plant", "hdot_cmd"))
_PROPOSED = {"controller": "EmffController", "allocator": "DipoleAllocator", "plant": "OrbitPlant"}
_PROPOSED_LOOP = wire("plant", "controller", *STATE, "B_earth") + _ACTUATION

SYSTEMS = {system.name: system for system in (
    System(name="EmffProposed", title="Null-space kinematics controller with minimum-norm dipole allocation",
           instances=_PROPOSED, connections=_PROPOSED_LOOP, order=("controller", "allocator", "plant"),
           parameters={"allocator": {"objective": 0}},
           scenario_fmus={"Maintenance": "maintenance", "Reconfiguration": "reconfiguration",
                          "UnloadingOff": "unloading"},
           open_inputs=("controller.mu_dc", "plant.mu_dc")),   # no unloader: no DC dipole
    System(name="EmffConventional", title="Conventional comparison law with minimum-torque dipole allocation",
           instances={**_PROPOSED, "controller": "ConventionalController"},
           connections=wire("plant", "controller", *STATE, "tau_em") + _ACTUATION,
           order=("controller", "allocator", "plant"), parameters={"allocator": {"objective": 1}},
           scenario_fmus={"MaintenanceConventional": "maintenance"}, open_inputs=("plant.mu_dc",)),
    # the unloader first, so that the controller feeds forward the DC dipole that will act
    System(name="EmffUnloading", title="Null-space controller, minimum-norm allocation and the chief's unloading",
           instances={"unloader": "MomentumUnloader", **_PROPOSED},
           connections=(wire("plant", "unloader", "sigma", "h", "B_earth") + _PROPOSED_LOOP
                        + wire("unloader", "controller", "mu_dc") + wire("unloader", "plant", "mu_dc")),
           order=("unloader", "controller", "allocator", "plant"), parameters={"allocator": {"objective": 0}},
           scenario_fmus={"Unloading": "unloading"}),
)}


def with_frequencies(system: System, frequencies: int) -> System:
    """``system`` with the allocator's amplitudes of AC frequencies 2..K wired to the plant
    (``mu_sin_2``, ``mu_cos_2``, …: :func:`~orbit_plant.multiplexing.amplitude_name`); K = 1: itself."""
    bases = [amplitude_name(kind, q) for q in range(2, frequencies + 1) for kind in (SINE, COSINE)]
    return replace(system, connections=system.connections + wire("allocator", "plant", *bases)) if bases else system


def models() -> tuple[str, ...]:
    """Every FMU model the systems use, in order of first use."""
    return tuple(dict.fromkeys(model for system in SYSTEMS.values() for model in system.instances.values()))


def systems_running(scenario: str) -> tuple[str, ...]:
    """The systems with a scenario FMU of ``scenario``: those ``python -m emff_system paper`` runs
    it in and its acceptance checks compare."""
    return tuple(name for name, system in SYSTEMS.items() if scenario in system.scenario_fmus.values())
