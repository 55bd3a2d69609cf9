"""The closed loop of a system and a scenario in-process, without FMI: the core functions the FMUs
call, in the systems' stepping order ((unloader →) controller → allocator → plant, Gauss-Seidel,
fixed step), with the plant's published L, P, f_em, tau_em and B_e at every step.

The system description (:mod:`emff_system.systems`) chooses the controller, the allocator's
settings and whether the unloader is in; the scenario (:mod:`emff_system.scenarios`) gives the
targets, the initial state and the parameters. The master on the SSP computes the same loop
through the FMUs (``tests/test_system.py`` compares them); benchmarks time it against the master.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Iterator

import numpy as np

from dipole_allocator.allocation import Allocation, DipoleAllocator
from dipole_allocator.settings import AS_SOLVED, AllocatorSettings
from emff_controller.conventional import ConventionalGains, conventional_control
from emff_controller.kinematics import ControllerParams, ControlOutput, control
from emff_controller.unloading import unloading_dipole
from fmi_adapter.blas import limit_blas_threads
from orbit_plant.dynamics import H, R, SIGMA, PlantInputs, propagate, published_outputs
from orbit_plant.environment import Orbit, magnetic_torque
from orbit_plant.formation import PAPER_INERTIA, PAPER_MASS
from orbit_plant.multiplexing import Multiplexing
from orbit_plant.parameters import PlantParams

from .scenarios import Scenario, scenarios
from .systems import SYSTEMS, System

CONTROLLERS = ("EmffController", "ConventionalController")   # the controller models the loop runs


@dataclass(frozen=True)
class Step:
    """One communication step from ``t`` (s)."""

    t: float
    r: np.ndarray               # positions (n, 3), m, frame I, that controller and allocator saw
    commands: ControlOutput     # the controller's
    allocation: Allocation      # the allocator's
    X: np.ndarray               # the plant's state (5, n, 3) at t + h
    L: np.ndarray               # the plant's published angular momentum (3,) at t + h, N·m·s, frame I
                                # (overwritten by the next step)


def step_count(case: Scenario, orbits: float | None = None) -> int:
    """Steps of ``case.step_size`` in ``orbits`` (default the scenario's)."""
    return int(round((orbits or case.orbits) * Orbit().period / case.step_size))


def _core_values(values: dict, cls, what: str) -> dict:
    """The entries of ``values`` (FMU parameter names, which are the core's field names) that
    configure the core dataclass ``cls``; the loop refuses values it would ignore."""
    names = {f.name for f in fields(cls)}
    unknown = set(values) - names
    if unknown:
        raise ValueError(f"the reference loop cannot apply {what} parameters {sorted(unknown)}")
    return values


@dataclass(frozen=True)
class Loop:
    """What a closed loop of ``system`` on ``case`` is made of (the FMUs' parameters as core records)."""

    plant: PlantParams
    controller: ControllerParams
    allocator: DipoleAllocator      # fresh: no warm start yet
    unloader: dict | None           # {"chief": 1-based, "k_dc": 1/s} if the system unloads
    conventional: bool              # the comparison law instead of the null-space law
    X0: np.ndarray                  # initial state (5, n, 3)


def loop_of(case: Scenario, system: System, em_model: int = 0, multiplexing: Multiplexing | None = None) -> Loop:
    """The :class:`Loop` of ``system`` on ``case`` with the plant's EM model ``em_model`` and the AC
    frequency assignment ``multiplexing`` (plant and allocator; None: one frequency)."""
    models = system.instances
    if models["controller"] not in CONTROLLERS:
        raise ValueError(f"the reference loop has no in-process model of {models['controller']}")
    n, m = case.targets.shape[0], case.rw_count
    orbit = Orbit()
    plant_values = {**case.formation, **case.parameters.get("plant", {})}
    plant = PlantParams(mass=np.full(n, PAPER_MASS), inertia=np.tile(PAPER_INERTIA, (n, 1, 1)), orbit=orbit,
                        em_model=em_model, multiplexing=multiplexing,
                        **_core_values(plant_values, PlantParams, "plant"))
    ctl = ControllerParams(mass=plant.mass, inertia=plant.inertia, rw_count=m, r_d=case.targets,
                           sigma_d=np.zeros((n, 3)), orbit=orbit)
    settings = AllocatorSettings(ac_frequency=plant.ac_frequency, geomagnetic_field=plant.geomagnetic_field,
                                 multiplexing=multiplexing, **system.parameters.get("allocator", {}),
                                 **case.parameters.get("allocator", {}))
    if settings.ac_phase != AS_SOLVED:
        raise ValueError(f"the reference loop keeps the dipoles' AC phase as solved: ac_phase = {settings.ac_phase} "
                         f"is not modelled")
    alloc = DipoleAllocator(n, settings)
    X = np.zeros((5, n, 3))
    X[R] = case.targets if case.r0 is None else case.r0
    if case.sigma0 is not None:
        X[SIGMA] = case.sigma0
    return Loop(plant, ctl, alloc, case.parameters["unloader"] if "unloader" in models else None,
                models["controller"] == "ConventionalController", X)


def steps(case: Scenario, system: System, orbits: float | None = None, em_model: int = 0,
          multiplexing: Multiplexing | None = None) -> Iterator[Step]:
    """The loop over ``orbits`` (default the scenario's), one :class:`Step` at a time (``multiplexing``
    as in :func:`loop_of`)."""
    limit_blas_threads()   # as the FMUs do
    loop = loop_of(case, system, em_model, multiplexing)
    plant, ctl, alloc, unloader, X = loop.plant, loop.controller, loop.allocator, loop.unloader, loop.X0
    orbit, n = plant.orbit, plant.n
    h = case.step_size
    u = PlantInputs.zeros(n, plant.multiplexing.frequencies)
    L, P, f_em, tau_em, B_I = np.zeros(3), np.zeros(3), np.zeros((n, 3)), np.zeros((n, 3)), orbit.earth_field(0.0)
    for k in range(step_count(case, orbits)):
        t = k * h
        r = X[R]
        if unloader:
            u.mu_dc[:] = unloading_dipole(X[H], X[SIGMA], B_I, int(unloader["chief"]) - 1, unloader["k_dc"])
        if loop.conventional:
            out = conventional_control(t, *X, tau_em, ctl, ConventionalGains())
        else:
            out = control(t, *X, ctl, magnetic_torque(u.mu_dc, B_I) if unloader else None)
        a = alloc.solve(r, out.f_cmd, out.tau_cmd)
        if u.mu_sin_q is None:
            u.mu_sin[:], u.mu_cos[:] = a.mu_sin, a.mu_cos
        else:   # the allocation's rows by frequency (dipole_allocator.unknowns)
            s, c = (alloc.unknowns.per_frequency(m) for m in (a.mu_sin, a.mu_cos))
            u.mu_sin[:], u.mu_sin_q[:], u.mu_cos[:], u.mu_cos_q[:] = s[0], s[1:], c[0], c[1:]
        u.hdot_cmd[:] = out.hdot_cmd
        X = propagate(t, X, u, plant, h)
        published_outputs(X, u, plant, L, P, f_em, tau_em)
        B_I = orbit.earth_field(t + h)
        yield Step(t, r, out, a, X, L)


def run(scenario: str | Scenario, system: str = "EmffProposed", orbits: float | None = None, em_model: int = 0,
        record_every: int = 10) -> dict[str, np.ndarray]:
    """Arrays of every ``record_every``-th step and the last: ``t`` (s, the step's end), ``r``,
    ``sigma``, ``h`` (samples, n, 3), ``L`` (samples, 3), ``mu`` (samples, n) the peak dipole
    per satellite (A·m²), ``status`` the allocator's."""
    case = scenarios()[scenario] if isinstance(scenario, str) else scenario
    count = step_count(case, orbits)
    rec = {"t": [], "r": [], "sigma": [], "h": [], "L": [], "mu": [], "status": []}
    for k, step in enumerate(steps(case, SYSTEMS[system], orbits, em_model)):
        if k % record_every == 0 or k == count - 1:
            a = step.allocation
            rec["t"].append(step.t + case.step_size)
            rec["r"].append(step.X[R].copy()), rec["sigma"].append(step.X[SIGMA].copy())
            rec["h"].append(step.X[H].copy())
            rec["L"].append(step.L.copy())
            rec["mu"].append(np.sqrt(a.mu_sin ** 2 + a.mu_cos ** 2).max(axis=1))
            rec["status"].append(a.status)
    return {key: np.array(value) for key, value in rec.items()}
