"""The closed loop compiled end to end: the yardstick of the project's speed (the limit loop).

The same loop as :mod:`emff_system.reference_loop` — (unloader →) controller → allocator → plant,
Gauss-Seidel, fixed step — with every step in one compiled function (:func:`_advance`; its phases
:func:`_command`, :func:`_allocate_warm`, :func:`_integrate`, :func:`_record`): the controller's and
unloader's kernels, the allocator's warm path (:func:`dipole_allocator.kkt.warm_solve`), the plant's
RK4 (:func:`orbit_plant.dynamics.rk4`), its published outputs and the geomagnetic field, with no
Python between steps. It takes the run's constants, state and records as three records
(:class:`LoopConstants`, :class:`LoopState`, :class:`Records`). It calls the very
kernels the in-process loop and the FMUs call, with the same inputs in the same order, so its
trajectory is bitwise equal to theirs (``tests/test_limit_loop.py``).

Only what the allocator does not do compiled leaves the loop: when the warm path does not solve a
step (the first step, a zero command, a hold, a restart), :func:`_advance` returns and
:class:`~dipole_allocator.allocation.DipoleAllocator` allocates that step in Python (the same
functions), then the loop goes on compiled. In the paper's maintenance case that is the first step
of 59 264.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from dipole_allocator.allocation import SOLVED, Allocation, WarmStart
from dipole_allocator.formulas import constraint_count
from dipole_allocator.kkt import warm_solve
from emff_controller.conventional import ConventionalGains, conventional_law
from emff_controller.kinematics import ControllerConstants, null_space_law
from emff_controller.unloading import unloading_dipole_into
from fmi_adapter.blas import limit_blas_threads
from modelbase.compiled import jit, record
from orbit_plant.dynamics import (H, OMEGA, R, SIGMA, TOO_CLOSE, V, Actuation, check_state, published_outputs_loop,
                                  rk4)
from orbit_plant.electromagnetics import NEAR_FIELD
from orbit_plant.environment import EarthField, earth_field_into, magnetic_torque_rows
from orbit_plant.errors import SeparationError
from orbit_plant.parameters import IntegratorSettings, PlantConstants, substeps

from .reference_loop import loop_of, step_count
from .scenarios import Scenario, scenarios
from .systems import SYSTEMS

DONE, ALLOCATE, SEPARATION, NOT_FINITE = 0, 1, 2, 3   # why _advance returned


@record
class LoopConstants(NamedTuple):
    """What the compiled loop holds fixed over a run (one numba record)."""

    count: int                          # steps to run
    h: float                            # communication step, s
    substep_count: int                  # RK4 substeps per step
    plant: PlantConstants
    field: EarthField
    geomagnetic: bool                   # the plant applies μ × B_e (B_e sampled at the substeps)
    controller: ControllerConstants
    conventional: bool                  # the comparison law instead of the null-space law
    lambdas: tuple                      # its gains (λ_p1, λ_p2, λ_a1, λ_a2): 1/s, 1/s, N·m, N·m·s
    chief: int                          # the unloading satellite (0-based), −1 without the unloader
    k_dc: float                         # its gain, 1/s
    allocator: tuple                    # (objective, regularisation, tolerance, mu_max in A·m²)
    record_every: int                   # recording stride (the last step is recorded too)


@record
class LoopState(NamedTuple):
    """What the compiled loop advances in place (one numba record)."""

    X: np.ndarray                       # (5, n, 3) the plant's state (orbit_plant.dynamics)
    u: Actuation                        # the plant's inputs
    memory: tuple                       # the allocator's warm memory (:func:`_memory`)
    commands: tuple                     # (f_cmd_I, tau_cmd_I, hdot_cmd_B, tau_ext_I), each (n, 3)
    B_I: np.ndarray                     # (3,) B_e at the step's start, T, frame I
    L_I: np.ndarray                     # (3,) the plant's published angular momentum, N·m·s, frame I
    P_I: np.ndarray                     # (3,) its linear momentum, kg·m/s, frame I
    f_em_I: np.ndarray                  # (n, 3) its cycle-averaged EM force, N, frame I
    tau_em_I: np.ndarray                # (n, 3) and torque, N·m, frame I


@record
class Records(NamedTuple):
    """The recorded samples (every ``record_every``-th step and the last)."""

    r_I: np.ndarray                     # (samples, n, 3) m, frame I
    sigma_BI: np.ndarray                # (samples, n, 3) MRPs of B_j relative to I
    h_B: np.ndarray                     # (samples, n, 3) wheel momenta, N·m·s, body frames
    L_I: np.ndarray                     # (samples, 3) N·m·s, frame I
    mu_peak: np.ndarray                 # (samples, n) peak dipole per satellite, A·m²
    status: np.ndarray                  # (samples,) the allocator's status


@jit
def _field(t, field, out):
    """B_e (3,) at time t into out (T, frame I): :meth:`orbit_plant.environment.Orbit.earth_field`
    of the record ``field`` (:class:`~orbit_plant.environment.EarthField`)."""
    times = np.empty(1)
    times[0] = t
    earth_field_into(times, field, out.reshape(1, 3))


@jit
def _command(t, loop, state):
    """The unloader's dipole (into u.mu_dc) and the controller's commands (into state.commands) at t."""
    X, u = state.X, state.u
    f_cmd_I, tau_cmd_I, hdot_cmd_B, tau_ext_I = state.commands
    if loop.chief >= 0:
        unloading_dipole_into(X[H], X[SIGMA], state.B_I, loop.chief, loop.k_dc, u.mu_dc)
    if loop.conventional:
        conventional_law(t, X[R], X[V], X[SIGMA], X[OMEGA], X[H], state.tau_em_I, loop.controller, loop.lambdas,
                         f_cmd_I, tau_cmd_I, hdot_cmd_B)
    else:
        if loop.chief >= 0:
            magnetic_torque_rows(u.mu_dc, state.B_I, tau_ext_I)
        null_space_law(t, X[R], X[V], X[SIGMA], X[OMEGA], X[H], loop.controller, tau_ext_I, f_cmd_I, tau_cmd_I,
                       hdot_cmd_B)


@jit
def _allocate_warm(loop, state, column, sets, nu):
    """The allocator's compiled warm path on the step's commands (one frequency: ``column`` (2, n), sets
    (2, n, 3) and nu scratch). Solved: the dipoles into u, the warm memory moved on, True; else False
    (nothing changed)."""
    X, u = state.X, state.u
    x_last, nu_last, x_previous, nu_previous, flags = state.memory
    objective, regularisation, tolerance, mu_max = loop.allocator
    solved, _, _ = warm_solve(objective, regularisation, tolerance, mu_max, X[R], state.commands[0],
                              state.commands[1], x_last, nu_last, flags[1] != 0, x_previous, nu_previous,
                              flags[2] != 0, column, sets, nu)
    if not solved:
        return False
    n = X.shape[1]
    s, c = sets[0], sets[1]
    x_previous[:] = x_last
    nu_previous[:] = nu_last
    flags[1] = flags[2] = 1
    x_last[:3 * n] = s.reshape(3 * n)
    x_last[3 * n:] = c.reshape(3 * n)
    nu_last[:] = nu
    u.mu_sin[:] = s
    u.mu_cos[:] = c
    return True


@jit
def _integrate(t, sub, offsets, loop, state, B_stages, X_mean):
    """The plant's step from t: the wheel commands into u, B_e at each substep's start, middle and
    end (``offsets``) if geomagnetic, then :func:`~orbit_plant.dynamics.rk4` (its result)."""
    state.u.hdot[:] = state.commands[2]
    if loop.geomagnetic:
        for i in range(loop.substep_count):
            for e in range(3):
                _field((t + i * sub) + offsets[e], loop.field, B_stages[i, e])
    return rk4(t, state.X, loop.plant, state.u, B_stages, sub, X_mean)


@jit
def _record(step, loop, state, records, status):
    """Step ``step``'s sample (the state, L, the peak dipoles, the allocator's status) into records."""
    i = step // loop.record_every if step % loop.record_every == 0 else records.r_I.shape[0] - 1
    X, u = state.X, state.u
    records.r_I[i] = X[R]
    records.sigma_BI[i] = X[SIGMA]
    records.h_B[i] = X[H]
    records.L_I[i] = state.L_I
    for j in range(X.shape[1]):
        peak = 0.0
        for e in range(3):
            peak = max(peak, np.sqrt(u.mu_sin[j, e] ** 2 + u.mu_cos[j, e] ** 2))
        records.mu_peak[i, j] = peak
    records.status[i] = status


@jit
def _advance(k, given, loop, state, records):
    """Steps k .. loop.count − 1 in place (``state``, ``records``); ``given``: step k's dipoles are
    already in state.u (allocated in Python). Returns (reason, step, j, k, distance): DONE, or
    ALLOCATE (step's commands in state.commands, nothing of it done), SEPARATION (satellites j, k at
    ``distance``, m) or NOT_FINITE (the step's integration failed).
    """
    n = state.X.shape[1]
    flags = state.memory[4]
    sets, nu = np.empty((2, n, 3)), np.empty(state.memory[1].shape[0])
    column = np.empty((2, n), dtype=np.int64)   # one frequency: x = [μs; μc]
    for j in range(n):
        column[0, j], column[1, j] = 3 * j, 3 * n + 3 * j
    sub = loop.h / loop.substep_count
    B_stages = np.zeros((loop.substep_count, 3, 3))
    offsets = np.array([0.0, 0.5 * sub, sub])
    X_mean = np.empty_like(state.X)
    for step in range(k, loop.count):
        t = step * loop.h
        if not (given and step == k):
            _command(t, loop, state)
            if not flags[0] or not _allocate_warm(loop, state, column, sets, nu):
                return ALLOCATE, step, 0, 0, 0.0
            status = SOLVED
        else:
            status = flags[3]
        result, j, kk, distance = _integrate(t, sub, offsets, loop, state, B_stages, X_mean)
        if result == TOO_CLOSE:
            return SEPARATION, step, j, kk, distance
        if not np.all(np.isfinite(state.X)):
            return NOT_FINITE, step, 0, 0, 0.0
        published_outputs_loop(state.X, loop.plant, state.u, state.L_I, state.P_I, state.f_em_I, state.tau_em_I)
        _field(t + loop.h, loop.field, state.B_I)
        if step % loop.record_every == 0 or step == loop.count - 1:
            _record(step, loop, state, records, status)
    return DONE, loop.count, 0, 0, 0.0


def _memory(warm: WarmStart, n: int, rows: int):
    """The allocator's warm memory as the compiled loop keeps it: (x_last, nu_last, x_previous,
    nu_previous, flags = [warm path usable, previous known, previous multipliers known, status])."""
    usable = warm.usable and warm.last.multipliers is not None
    x_last = warm.flat_last.copy() if usable else np.zeros(6 * n)
    nu_last = warm.last.multipliers.copy() if usable else np.zeros(rows)
    previous = warm.previous if usable else None
    x_previous = previous[0].copy() if previous is not None else np.zeros(6 * n)
    known = previous is not None and previous[1] is not None
    nu_previous = previous[1].copy() if known else np.zeros(rows)
    status = warm.last.status if warm.last is not None else SOLVED
    return x_last, nu_last, x_previous, nu_previous, np.array([usable, previous is not None, known, status], dtype=np.int64)


def _warm_start(memory, n: int) -> WarmStart:
    """:class:`WarmStart` of the compiled loop's memory (usable: the last solution and the previous point)."""
    x_last, nu_last, x_previous, nu_previous, flags = memory
    last = Allocation(x_last[:3 * n].reshape(n, 3).copy(), x_last[3 * n:].reshape(n, 3).copy(), 0.0, 0, SOLVED,
                      multipliers=nu_last.copy())
    previous = (x_previous.copy(), nu_previous.copy() if flags[2] else None) if flags[1] else None
    return WarmStart(last, previous)


def run(scenario: str | Scenario, system: str = "EmffProposed", orbits: float | None = None, em_model: int = 0,
        record_every: int = 10) -> dict[str, np.ndarray]:
    """:func:`emff_system.reference_loop.run` through :func:`_advance`: the same arrays."""
    if em_model == NEAR_FIELD:
        raise ValueError("the limit loop runs the averaged and instantaneous models (em_model 0, 1), not the "
                         "near-field model")
    limit_blas_threads()
    case = scenarios()[scenario] if isinstance(scenario, str) else scenario
    loop = loop_of(case, SYSTEMS[system], em_model)
    plant, alloc, orbit = loop.plant, loop.allocator, loop.plant.orbit
    n, h = plant.n, case.step_size
    count = step_count(case, orbits)
    samples = (count - 1) // record_every + 1 + (1 if (count - 1) % record_every else 0)
    records = Records(np.zeros((samples, n, 3)), np.zeros((samples, n, 3)), np.zeros((samples, n, 3)),
                      np.zeros((samples, 3)), np.zeros((samples, n)), np.zeros(samples, dtype=np.int64))
    u = Actuation(np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)), False, np.zeros((n, 3)),
                  np.zeros((n, 3)), np.zeros((0, 3, 3)), np.zeros((0, 0, 2, 3, 3, 3)), np.zeros((0, n, 3)),
                  np.zeros((0, n, 3)))
    gains = ConventionalGains()
    lambdas = (gains.lambda_p1, gains.lambda_p2, gains.lambda_a1, gains.lambda_a2)
    chief, k_dc = (int(loop.unloader["chief"]) - 1, float(loop.unloader["k_dc"])) if loop.unloader else (-1, 0.0)
    settings = alloc.settings
    allocator = (alloc.objective.code, alloc.objective.regularisation, settings.tolerance, settings.mu_max)
    rows = constraint_count(alloc.objective.code, n)
    substep_count = substeps(h, plant, IntegratorSettings.max_step, IntegratorSettings.steps_per_ac_period)
    constants = LoopConstants(count, h, substep_count, plant.constants, orbit.field_constants, plant.geomagnetic_field,
                              loop.controller.constants, loop.conventional, lambdas, chief, k_dc, allocator,
                              record_every)
    state = LoopState(loop.X0.copy(), u, _memory(alloc.warm, n, rows), tuple(np.zeros((n, 3)) for _ in range(4)),
                      orbit.earth_field(0.0), np.zeros(3), np.zeros(3), np.zeros((n, 3)), np.zeros((n, 3)))
    step, given = 0, False
    while True:
        reason, step, j, k, distance = _advance(step, given, constants, state, records)
        if reason == DONE:
            break
        if reason == SEPARATION:
            raise SeparationError(int(j), int(k), float(distance), plant.min_distance)
        if reason == NOT_FINITE:
            check_state(state.X)   # raises, naming the first non-finite element
        if state.memory[4][0]:
            alloc.warm = _warm_start(state.memory, n)
        a = alloc.solve(state.X[R], state.commands[0], state.commands[1])
        u.mu_sin[:], u.mu_cos[:] = a.mu_sin, a.mu_cos
        state = state._replace(memory=_memory(alloc.warm, n, rows))
        state.memory[4][3] = a.status
        given = True
    t = np.minimum(np.arange(samples) * record_every, count - 1) * h + h
    return {"t": t, "r": records.r_I, "sigma": records.sigma_BI, "h": records.h_B, "L": records.L_I,
            "mu": records.mu_peak, "status": records.status}
