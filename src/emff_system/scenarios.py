"""The paper's three numerical cases (Sec. V; shared/spec/scenarios.md) as parameter sets.

Each scenario gives, per component instance of the SSP (``plant``, ``controller``, ``allocator``,
``unloader``), the FMU parameter values that differ from the FMUs' defaults (paper satellites:
200 kg, J = diag(107, 107, 134) kg·m², 700 km, gravity gradient on, paper gains).

Choices the paper leaves open (documented here and in the README):

* simulation length: whole orbits (maintenance 2, reconfiguration 2, unloading 3);
* communication step 0.1 s (the attitude loop, poles near −5 rad/s, needs it); one AC period in the
  instantaneous model (:meth:`Scenario.step_for`);
* the conventional run uses ω_f = 8π like the proposed one (the paper says both 4π and 8π);
* reconfiguration start: seed 2026, positions r_d + U(−RECONFIG_POSITION_SPREAD, +…) per axis
  (centre of mass kept at the origin), attitudes σ0 ~ U(−RECONFIG_MRP_SPREAD, +…) per axis, at rest.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from orbit_plant.formation import paper_targets

RECONFIG_SEED = 2026
RECONFIG_POSITION_SPREAD = 0.005  # m
RECONFIG_MRP_SPREAD = 0.005        # MRP, about 1.1° of rotation per axis


def expand(name: str, array) -> dict[str, float]:
    """``{"r0[1,1]": …}`` for every element of ``array`` (1-based structured names)."""
    array = np.asarray(array, dtype=float)
    return {f"{name}[{','.join(str(i + 1) for i in index)}]": float(array[index]) for index in np.ndindex(array.shape)}


def ac_phase_drift(step: float, ac_frequency: float) -> str | None:
    """Why a step of ``step`` s is not AC-synchronous at ω_f = ``ac_frequency`` (not a whole number
    of AC periods, so the controller samples the oscillation at a moving phase), or None."""
    period = 2.0 * np.pi / ac_frequency
    periods = step / period
    if abs(periods - round(periods)) <= 1e-9 * max(1.0, periods):
        return None
    return (f"is not a whole number of AC periods ({period:g} s): the controller samples the AC oscillation "
            f"at a different phase every step")


@dataclass(frozen=True)
class Scenario:
    name: str
    title: str
    orbits: float
    parameters: dict[str, dict[str, float]] = field(default_factory=dict)
    step_size: float = 0.1

    @property
    def ac_period(self) -> float:
        """2π/ω_f (s)."""
        return 2.0 * np.pi / self.parameters["plant"]["ac_frequency"]

    def step_for(self, em_model: int) -> float:
        """Communication step: ``step_size`` in the averaged model; in the instantaneous model one AC
        period, so that the dipole amplitudes are held over whole AC cycles (as the averaged model
        and the allocation assume) and the controller samples the oscillating state at the same AC
        phase every step. (At 0.1 s and ω_f = 16π the ω_f oscillation of μ×B_e aliases into the
        commands: τ_cmd jumps between 0.05 and 0.37 N·m from step to step in the reconfiguration,
        against 0.023 N·m in the averaged model.)"""
        return self.ac_period if em_model else self.step_size


def reconfiguration_start(targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The seeded random initial positions and MRPs of the reconfiguration case."""
    rng = np.random.default_rng(RECONFIG_SEED)
    r0 = targets + rng.uniform(-RECONFIG_POSITION_SPREAD, RECONFIG_POSITION_SPREAD, size=targets.shape)
    r0 -= r0.mean(axis=0)  # equal masses: keep the centre of mass at the origin
    sigma0 = rng.uniform(-RECONFIG_MRP_SPREAD, RECONFIG_MRP_SPREAD, size=targets.shape)
    return r0, sigma0


def _case(name, title, orbits, targets, rw_count, ac_frequency, geomagnetic, r0=None, sigma0=None):
    r0 = targets if r0 is None else r0
    plant = {"rw_count": rw_count, "ac_frequency": ac_frequency, "geomagnetic_field": geomagnetic,
             **expand("r0", r0)}
    if sigma0 is not None:
        plant.update(expand("sigma0", sigma0))
    controller = {"rw_count": rw_count, **expand("r_d", targets)}
    return Scenario(name, title, orbits, {"plant": plant, "controller": controller, "allocator": {},
                                          "unloader": {"chief": 5, "k_dc": 0.02}})


def scenarios() -> dict[str, Scenario]:
    maintenance = paper_targets("maintenance")
    unloading = paper_targets("unloading")
    r0, sigma0 = reconfiguration_start(maintenance)
    cases = (
        _case("maintenance", "Formation maintenance (paper Sec. V-A)", 2.0, maintenance, 5, 8 * np.pi, False),
        _case("reconfiguration", "Formation reconfiguration from a seeded random start, wheels on 1-3 "
                                 "(paper Sec. V-B)", 2.0, maintenance, 3, 16 * np.pi, True, r0, sigma0),
        _case("unloading", "Momentum accumulation and the chief's unloading, z targets of 2 and 3 swapped "
                           "(paper Sec. V-C)", 3.0, unloading, 5, 16 * np.pi, True),
    )
    return {case.name: case for case in cases}


@dataclass(frozen=True)
class System:
    """One SSP: which controller FMU, the allocator objective and whether the unloader is in."""

    name: str
    title: str
    controller: str
    objective: int
    unloader: bool


SYSTEMS = (
    System("EmffProposed", "Null-space kinematics controller with minimum-norm dipole allocation",
           "EmffController", 0, False),
    System("EmffConventional", "Conventional comparison law with minimum-torque dipole allocation",
           "ConventionalController", 1, False),
    System("EmffUnloading", "Null-space controller, minimum-norm allocation and the chief's unloading",
           "EmffController", 0, True),
)
