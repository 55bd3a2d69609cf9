"""The closed loop compiled end to end: the yardstick of the project's speed (the limit loop).

The same loop as :mod:`emff_system.reference_loop` — (unloader →) controller → allocator → plant,
Gauss-Seidel, fixed step — with every step in one compiled function (:func:`_advance`): the
controller's and unloader's kernels, the allocator's warm path
(:func:`dipole_allocator.kkt.warm_solve`), the plant's RK4 (:func:`orbit_plant.dynamics.rk4`), its
published outputs and the geomagnetic field, with no Python between steps. It calls the very
kernels the in-process loop and the FMUs call, with the same inputs in the same order, so its
trajectory is bitwise equal to theirs (``tests/test_limit_loop.py``).

Only what the allocator does not do compiled leaves the loop: when the warm path does not solve a
step (the first step, a zero command, a hold, a restart), :func:`_advance` returns and
:class:`~dipole_allocator.allocation.DipoleAllocator` allocates that step in Python (the same
functions), then the loop goes on compiled. In the paper's maintenance case that is the first step
of 59 264.
"""
from __future__ import annotations

import numpy as np

from dipole_allocator.allocation import SOLVED, Allocation, WarmStart
from dipole_allocator.kkt import constraint_count, warm_solve
from emff_controller.conventional import ConventionalGains, conventional_law
from emff_controller.kinematics import null_space_law
from emff_controller.unloading import unloading_dipole_into
from fmi_adapter.blas import limit_blas_threads
from modelbase.compiled import jit
from orbit_plant.dynamics import TOO_CLOSE, Actuation, _plant_outputs, check_state, rk4, substeps
from orbit_plant.electromagnetics import NEAR_FIELD
from orbit_plant.environment import _magnetic_torque_rows, earth_field_into
from orbit_plant.errors import SeparationError
from orbit_plant.parameters import IntegratorSettings

from .reference_loop import loop_of, step_count
from .scenarios import Scenario, scenarios
from .systems import SYSTEMS

DONE, ALLOCATE, SEPARATION, NOT_FINITE = 0, 1, 2, 3   # why _advance returned


@jit
def _field(t, field, out):
    """B_e (3,) at time t into out (T, frame I): :meth:`orbit_plant.environment.Orbit.earth_field`
    of the record ``field`` (:class:`~orbit_plant.environment.EarthField`)."""
    times = np.empty(1)
    times[0] = t
    earth_field_into(times, field, out.reshape(1, 3))


@jit
def _advance(k, count, given, h, substep_count, X, plant, u, field, geomagnetic, controller, conventional, lambdas,
             chief, k_dc, allocator, memory, commands, B_I, L, P, f_em, tau_em, record_every, records):
    """Steps k .. count − 1 in place (state X, inputs u, the plant's outputs, the allocator's warm
    ``memory``); ``given``: step k's dipoles are already in u (allocated in Python). Returns
    (reason, step, j, k, distance): DONE, or ALLOCATE (step's commands in ``commands``, nothing of
    it done), SEPARATION (satellites j, k at ``distance``) or NOT_FINITE (the step's integration failed).
    """
    n = X.shape[1]
    f_cmd, tau_cmd, hdot_cmd, tau_ext = commands
    x_last, nu_last, x_previous, nu_previous, flags = memory
    objective, regularisation, tolerance, mu_max = allocator
    s, c, nu = np.empty((n, 3)), np.empty((n, 3)), np.empty(nu_last.shape[0])
    r_rec, sigma_rec, h_rec, L_rec, mu_rec, status_rec = records
    sub = h / substep_count
    B_stages = np.zeros((substep_count, 3, 3))
    offsets = np.array([0.0, 0.5 * sub, sub])
    X_mean = np.empty_like(X)
    for step in range(k, count):
        t = step * h
        if not (given and step == k):
            if chief >= 0:
                unloading_dipole_into(X[4], X[2], B_I, chief, k_dc, u.mu_dc)
            if conventional:
                conventional_law(t, X[0], X[1], X[2], X[3], X[4], tau_em, controller, lambdas, f_cmd, tau_cmd,
                                 hdot_cmd)
            else:
                if chief >= 0:
                    _magnetic_torque_rows(u.mu_dc, B_I, tau_ext)
                null_space_law(t, X[0], X[1], X[2], X[3], X[4], controller, tau_ext, f_cmd, tau_cmd, hdot_cmd)
            if not flags[0]:
                return ALLOCATE, step, 0, 0, 0.0
            solved, _, _ = warm_solve(objective, regularisation, tolerance, mu_max, X[0], f_cmd, tau_cmd, x_last,
                                      nu_last, flags[1] != 0, x_previous, nu_previous, flags[2] != 0, s, c, nu)
            if not solved:
                return ALLOCATE, step, 0, 0, 0.0
            x_previous[:] = x_last
            nu_previous[:] = nu_last
            flags[1] = flags[2] = 1
            x_last[:3 * n] = s.reshape(3 * n)
            x_last[3 * n:] = c.reshape(3 * n)
            nu_last[:] = nu
            u.mu_sin[:] = s
            u.mu_cos[:] = c
            status = SOLVED
        else:
            status = flags[3]
        u.hdot[:] = hdot_cmd
        if geomagnetic:   # B_e at each substep's start, middle and end
            for i in range(substep_count):
                for e in range(3):
                    _field((t + i * sub) + offsets[e], field, B_stages[i, e])
        result, j, kk, distance = rk4(t, X, plant, u, B_stages, sub, X_mean)
        if result == TOO_CLOSE:
            return SEPARATION, step, j, kk, distance
        if not np.all(np.isfinite(X)):
            return NOT_FINITE, step, 0, 0, 0.0
        _plant_outputs(X, plant, u, L, P, f_em, tau_em)
        _field(t + h, field, B_I)
        if step % record_every == 0 or step == count - 1:
            i = step // record_every if step % record_every == 0 else r_rec.shape[0] - 1
            r_rec[i] = X[0]
            sigma_rec[i] = X[2]
            h_rec[i] = X[4]
            L_rec[i] = L
            for j in range(n):
                peak = 0.0
                for e in range(3):
                    peak = max(peak, np.sqrt(u.mu_sin[j, e] ** 2 + u.mu_cos[j, e] ** 2))
                mu_rec[i, j] = peak
            status_rec[i] = status
    return DONE, count, 0, 0, 0.0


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
    records = (np.zeros((samples, n, 3)), np.zeros((samples, n, 3)), np.zeros((samples, n, 3)), np.zeros((samples, 3)),
               np.zeros((samples, n)), np.zeros(samples, dtype=np.int64))
    u = Actuation(np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)), False, np.zeros((n, 3)),
                  np.zeros((n, 3)), np.zeros((0, 3, 3)), np.zeros((0, 0, 2, 3, 3, 3)))
    field = orbit.field_constants
    gains = ConventionalGains()
    lambdas = (gains.lambda_p1, gains.lambda_p2, gains.lambda_a1, gains.lambda_a2)
    chief, k_dc = (int(loop.unloader["chief"]) - 1, float(loop.unloader["k_dc"])) if loop.unloader else (-1, 0.0)
    settings = alloc.settings
    allocator = (alloc.objective.code, alloc.objective.regularisation, settings.tolerance, settings.mu_max)
    rows = constraint_count(alloc.objective.code, n)
    commands = tuple(np.zeros((n, 3)) for _ in range(4))
    X = loop.X0.copy()
    L, P, f_em, tau_em, B_I = np.zeros(3), np.zeros(3), np.zeros((n, 3)), np.zeros((n, 3)), orbit.earth_field(0.0)
    step, given = 0, False
    memory = _memory(alloc.warm, n, rows)
    substep_count = substeps(h, plant, IntegratorSettings.max_step, IntegratorSettings.steps_per_ac_period)
    while True:
        reason, step, j, k, distance = _advance(
            step, count, given, h, substep_count, X, plant.constants, u, field, plant.geomagnetic_field,
            loop.controller.constants, loop.conventional, lambdas, chief, k_dc, allocator, memory, commands, B_I, L,
            P, f_em, tau_em, record_every, records)
        if reason == DONE:
            break
        if reason == SEPARATION:
            raise SeparationError(int(j), int(k), float(distance), plant.min_distance)
        if reason == NOT_FINITE:
            check_state(X)   # raises, naming the first non-finite element
        if memory[4][0]:
            alloc.warm = _warm_start(memory, n)
        a = alloc.solve(X[0], commands[0], commands[1])
        u.mu_sin[:], u.mu_cos[:] = a.mu_sin, a.mu_cos
        memory = _memory(alloc.warm, n, rows)
        memory[4][3] = a.status
        given = True
    t = np.minimum(np.arange(samples) * record_every, count - 1) * h + h
    r, sigma, hw, L_rec, mu, status = records
    return {"t": t, "r": r, "sigma": sigma, "h": hw, "L": L_rec, "mu": mu, "status": status}

