"""The allocation's compiled Newton-KKT iteration and the allocator's warm path (one home).

Everything here runs compiled (numba) on plain arrays, so the allocator's warm path
(:func:`warm_solve`) and the compiled closed loop call it without Python; the Python strategy
(:mod:`~dipole_allocator.objectives`: cold starts, restarts, homotopy) calls the same functions.
The objectives, their scaled units and formulas are :mod:`~dipole_allocator.formulas`.

The Lagrangian Hessian is exact (the constraints are bilinear, :mod:`~dipole_allocator.derivatives`);
a small Levenberg term regularises the flat phase direction of the (μs, μc) family of solutions.
Objective 1's φ is nearly flat: its Newton steps lift the reduced Hessian to ``INERTIA_MARGIN``
(globalised) or, tracking a nearby minimum, to ``TRACKING_MARGIN·ε``, and backtrack on an ℓ1 merit;
converged to a saddle (a pitchfork of the path of minima), Newton escapes once along the negative
curvature. With K > 1 AC frequencies objective 0's steps go by blocks (:mod:`~dipole_allocator.blocks`).
The iteration's phases: :func:`_evaluate` (constraints and gradient at x̂),
:func:`_lagrangian_hessian`, :func:`_second_order` (at a KKT point), :func:`_lift_inertia`,
:func:`_kkt_step` and :func:`_backtrack`.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from modelbase.compiled import jit, record

from .blocks import block_kkt_step, block_local_minimum
from .derivatives import peak_dipole, set_hessian_loop, sets_from
from .formulas import (COMMAND_OK, command_check, command_scale, constraints, relative_residual, row_scales,
                       scales)
from .null_space import is_local_minimum, lowest_curvature_direction, reduced_min_eigenvalue
from .null_space_step import null_space_step, uses_normal_equations
from .settings import MIN_TORQUE

NEWTON_ITERATIONS = 30      # default iteration limit of one solve
HOMOTOPY_ITERATIONS = 300   # objective 1, globalised: the quartic objective is flat, the steps short
LEVENBERG_DAMPING = 1e-6
INERTIA_MARGIN = 1e-3       # globalised objective-1 Newton steps keep the reduced Hessian ≥ this
TRACKING_MARGIN = 1e-3      # warm objective-1 Newton steps keep it ≥ this·ε (near-exact: fast when tracking)
ESCAPE_STEP = 0.1           # step off a saddle of objective 1, relative to max(1, |x̂|∞)
SECOND_ORDER_TOLERANCE = 1e-8   # relative, of the positive semi-definiteness test

MINIMUM, SADDLE, FAILED, LINALG = 0, 1, 2, 3   # end of a Newton solve: accepted, saddle, failed, LAPACK error


# -- Newton-KKT ---------------------------------------------------------------------------------
@record
class KktProblem(NamedTuple):
    """One allocation as the compiled Newton-KKT takes it (one numba record); vectors in frame I."""

    objective: int            # MIN_NORM or MIN_TORQUE
    regularisation: float     # objective 1's ε (0 for objective 0)
    r_I: np.ndarray           # (n, 3) positions, m
    f_cmd_I: np.ndarray       # (n, 3) commanded forces, N
    tau_cmd_I: np.ndarray     # (n, 3) commanded torques, N·m
    length: float             # d̄, m (:func:`scales`)
    force: float              # F_s, N
    mu_s: float               # μ_s, A·m²
    rows: np.ndarray          # (constraints,) row scales (:func:`row_scales`)
    tolerance: float          # largest accepted relative residual
    mu_max: float             # largest peak dipole of a coil axis, A·m²
    column: np.ndarray        # (S, n) int: first column of member (set s, satellite j) in x, −1 off the
                              # assignment (S = 2K sets: the K frequencies' sines, then their cosines)


@record
class KktEnd(NamedTuple):
    """Where a Newton-KKT solve ends (written in place): the last iterate evaluated."""

    sets_I: np.ndarray        # (S, n, 3) the dipole sets (K = 1: sine, cosine), A·m², frame I
    nu: np.ndarray            # (constraints,) multipliers of the physical constraints


@record
class KktWork(NamedTuple):
    """The iteration's arrays, allocated once per solve (scaled units unless said)."""

    res: np.ndarray           # (nc,) constraint residuals at x̂, physical units
    J: np.ndarray             # (nc, nx) their Jacobian, physical units (nx = 6n for one frequency)
    f: np.ndarray             # (n, 3) averaged force at x̂, N, frame I
    t: np.ndarray             # (n, 3) averaged torque at x̂, N·m, frame I
    Jf_all: np.ndarray        # (3n, nx) force Jacobian, all n satellites
    Jt_all: np.ndarray        # (3n, nx) torque Jacobian, all n satellites
    sets_try: np.ndarray      # (S, n, 3) the sets at a line-search trial point, A·m², frame I
    res_try: np.ndarray       # the same six at a line-search trial point
    J_try: np.ndarray
    f_try: np.ndarray
    t_try: np.ndarray
    Jf_try: np.ndarray
    Jt_try: np.ndarray
    alpha: np.ndarray         # (n, 3) force multipliers of the Hessian (row 0: zero)
    beta: np.ndarray          # (n, 3) torque multipliers (objective 1: τ̂/T_s)
    Hq: np.ndarray            # (3n, 3n) one set's constraint Hessian
    tau_hat: np.ndarray       # (3n,) τ̂ (objective 1)
    Jt_hat: np.ndarray        # (3n, nx) ∂τ̂/∂x̂ (objective 1)
    J_hat: np.ndarray         # (nc, nx) ∂ĉ/∂x̂
    H: np.ndarray             # (nx, nx) Lagrangian Hessian
    K: np.ndarray             # (nx + nc, nx + nc) KKT matrix (empty when solved by blocks)
    rhs: np.ndarray           # (nx + nc,) its right-hand side


@jit
def _work(n, nx, nc, S, dense):
    """A :class:`KktWork` for n satellites, nx unknowns, nc constraints and S dipole sets; ``dense``:
    with the KKT matrix (not solved by blocks)."""
    nk = nx + nc if dense else 0
    n3 = 3 * n
    return KktWork(np.empty(nc), np.empty((nc, nx)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n3, nx)),
                   np.empty((n3, nx)), np.empty((S, n, 3)), np.empty(nc), np.empty((nc, nx)), np.empty((n, 3)),
                   np.empty((n, 3)),
                   np.empty((n3, nx)), np.empty((n3, nx)), np.zeros((n, 3)), np.zeros((n, 3)), np.empty((n3, n3)),
                   np.zeros(n3), np.zeros((n3, nx)), np.empty((nc, nx)), np.empty((nx, nx)),
                   np.zeros((nk, nk)), np.empty(nx + nc))


@jit
def _min_torque_value(tau_hat, x, regularisation):
    """φ at x̂ with scaled torques τ̂ (3n)."""
    return (0.5 * tau_hat) @ tau_hat + (0.5 * regularisation * x) @ x


@jit
def _evaluate(p, x, end, w):
    """The sets of x̂ into ``end``, the constraints there into w (and w.J_hat; objective 1 also
    w.tau_hat, w.Jt_hat); returns the scaled residuals ĉ and the objective's gradient."""
    n = p.r_I.shape[0]
    n3, nx, nc = 3 * n, x.shape[0], p.rows.shape[0]
    sets_from(x, p.column, p.mu_s, end.sets_I)
    constraints(p.objective, p.r_I, end.sets_I, p.column, p.f_cmd_I, p.tau_cmd_I, w.res, w.J, w.f, w.t,
                w.Jf_all, w.Jt_all)
    J, J_hat, rows, mu_s = w.J, w.J_hat, p.rows, p.mu_s   # (locals in loops: no record access per element)
    res_hat = w.res * rows
    for i in range(nc):
        for q in range(nx):
            J_hat[i, q] = J[i, q] * rows[i] * mu_s
    if p.objective == MIN_TORQUE:
        torque_scale = p.force * p.length
        w.tau_hat[:] = w.t.reshape(n3) / torque_scale
        w.Jt_hat[:] = w.Jt_all * (p.mu_s / torque_scale)
        objective_grad = w.Jt_hat.T @ w.tau_hat + p.regularisation * x
    else:
        objective_grad = x.copy()
    return res_hat, objective_grad


@jit
def _lagrangian_hessian(p, nu, end, w):
    """The physical multipliers of ν̂ into end.nu and the Lagrangian Hessian (scaled) into w.H: the
    constraints' part is block diagonal, each set's block that of one set (it depends only on the
    multipliers) restricted to the set's members."""
    n = p.r_I.shape[0]
    m3 = 3 * n - 3
    phys = nu * p.rows
    end.nu[:] = phys
    w.alpha[1:] = phys[:m3].reshape(n - 1, 3)
    if p.objective == MIN_TORQUE:
        w.beta[:] = w.tau_hat.reshape(n, 3) / (p.force * p.length)
    else:
        w.beta[1:] = phys[m3:].reshape(n - 1, 3)
    Hq = w.Hq
    set_hessian_loop(p.r_I, w.alpha, w.beta, Hq)
    Hq *= 0.5
    Hq *= p.mu_s ** 2
    if p.objective == MIN_TORQUE:
        w.H[:] = np.eye(w.H.shape[0]) * p.regularisation + w.Jt_hat.T @ w.Jt_hat
    else:
        w.H[:] = 0.0
        for i in range(w.H.shape[0]):
            w.H[i, i] = 1.0
    H, column = w.H, p.column
    for s in range(column.shape[0]):
        for j in range(n):
            a = column[s, j]
            if a < 0:
                continue
            for k in range(n):
                b = column[s, k]
                if b < 0:
                    continue
                for e in range(3):
                    for q in range(3):
                        H[a + e, b + q] += Hq[3 * j + e, 3 * k + q]


@jit
def _second_order(p, x, w, saddle, iteration):
    """At a KKT point: (MINIMUM or SADDLE, iteration, relative residual), the Hessian tested on
    null(Ĵ); at a SADDLE x̂, the Hessian and Ĵ into ``saddle`` = (x_end, H_end, J_end)."""
    residual = relative_residual(p.objective, p.length, w.f, w.t, p.f_cmd_I, p.tau_cmd_I)
    try:
        verdict = -1
        if _by_blocks(p):
            verdict = block_local_minimum(w.H, w.J_hat, p.column,
                                          SECOND_ORDER_TOLERANCE * max(1.0, np.abs(w.H).max()))
        if verdict == -1:
            minimum = is_local_minimum(w.H, w.J_hat, SECOND_ORDER_TOLERANCE,
                                       0.01 * p.regularisation if p.objective == MIN_TORQUE else 0.0)
        else:
            minimum = verdict == 1
    except Exception:
        return LINALG, iteration, residual
    if minimum:
        return MINIMUM, iteration, residual
    x_end, H_end, J_end = saddle
    x_end[:] = x
    H_end[:] = w.H
    J_end[:] = w.J_hat
    return SADDLE, iteration, residual


@jit
def _lift_inertia(p, tracking, w):
    """Objective 1 descends to a minimum, not a saddle of the quartic: w.H lifted so that the reduced
    Hessian is ≥ the margin (``tracking``: TRACKING_MARGIN·ε, else INERTIA_MARGIN). False if LAPACK fails."""
    try:
        lowest = reduced_min_eigenvalue(w.H, w.J_hat)   # (≈ 0 always: the phase symmetry)
    except Exception:
        return False
    floor = TRACKING_MARGIN * p.regularisation if tracking else INERTIA_MARGIN
    H = w.H
    if lowest < floor:
        for i in range(H.shape[0]):
            H[i, i] += floor - lowest
    return True


@jit
def _by_blocks(p):
    """Whether the Newton-KKT steps of p go by blocks (:mod:`~dipole_allocator.blocks`): objective 0
    with more than one frequency."""
    return p.objective != MIN_TORQUE and p.column.shape[0] > 2


@jit
def _kkt_step(grad, res_hat, w):
    """(finite, step): the solution (dx̂, dν̂) of ``[H + δE, Ĵᵀ; Ĵ, 0] step = −[∇L; ĉ]`` (δ =
    LEVENBERG_DAMPING) by dense LU, or by the null-space method where
    :func:`~dipole_allocator.null_space_step.uses_normal_equations`
    (:func:`~dipole_allocator.null_space_step.null_space_step`); finite False if it is singular or not finite."""
    H, J_hat, K, rhs = w.H, w.J_hat, w.K, w.rhs
    nx, nc = H.shape[0], J_hat.shape[0]
    if uses_normal_equations(nc, nx):
        return null_space_step(H, J_hat, grad, res_hat, LEVENBERG_DAMPING)
    for i in range(nx):
        for q in range(nx):
            K[i, q] = H[i, q]
        K[i, i] += LEVENBERG_DAMPING
        for q in range(nc):
            K[i, nx + q] = J_hat[q, i]
            K[nx + q, i] = J_hat[q, i]
    rhs[:nx] = -grad
    rhs[nx:] = -res_hat
    try:
        step = np.linalg.solve(K, rhs)
    except Exception:
        return False, rhs
    return bool(np.all(np.isfinite(step))), step


@jit
def _backtrack(p, x, dx, shrink, rho, res_hat, objective_grad, w):
    """Objective 1: the fraction of the step dx̂ from ``shrink``, halved (at most 20 times) until the
    ℓ1 merit φ + ρ|ĉ|₁ decreases enough."""
    n3 = 3 * p.r_I.shape[0]
    torque_scale = p.force * p.length
    merit = _min_torque_value(w.tau_hat, x, p.regularisation) + rho * np.abs(res_hat).sum()
    slope = objective_grad @ dx - rho * np.abs(res_hat).sum()
    for _ in range(20):
        x_try = x + shrink * dx
        sets_from(x_try, p.column, p.mu_s, w.sets_try)
        constraints(p.objective, p.r_I, w.sets_try, p.column, p.f_cmd_I, p.tau_cmd_I, w.res_try, w.J_try, w.f_try,
                    w.t_try, w.Jf_try, w.Jt_try)
        trial = (_min_torque_value(w.t_try.reshape(n3) / torque_scale, x_try, p.regularisation)
                 + rho * np.abs(w.res_try * p.rows).sum())
        if trial <= merit + 1e-4 * shrink * min(slope, 0.0):
            break
        shrink *= 0.5
    return shrink


@jit
def _iterate(p, x0, nu0, has_nu, max_iterations, tracking, end, saddle):
    """Newton on the KKT conditions of the :class:`KktProblem` p from ``x0`` (6n, A·m²) and the
    multipliers ``nu0`` of the physical constraints (``has_nu`` False: least squares at x0).

    Converged (ĉ to 1 % of ``p.tolerance``, the Lagrangian gradient to 1e-9), the point is a MINIMUM
    if the Lagrangian Hessian is positive semi-definite on null(J), else a SADDLE (then ``saddle`` =
    (x_end, H_end, J_end) holds x̂, the Hessian and the scaled Jacobian there). ``tracking``:
    continuing a nearby minimum (objective 1's inertia margin). Returns (status, iterations,
    relative residual); ``end`` (:class:`KktEnd`) receives the last iterate evaluated.
    """
    nx, nc = x0.shape[0], p.rows.shape[0]
    min_torque = p.objective == MIN_TORQUE
    x = x0 / p.mu_s
    nu = nu0 / p.rows if has_nu else np.zeros(nc)
    blocks = _by_blocks(p)
    w = _work(p.r_I.shape[0], nx, nc, p.column.shape[0], not blocks)
    rho = 0.0   # the ℓ1 merit's weight, kept over the solve
    for iteration in range(1, max_iterations + 1):
        res_hat, objective_grad = _evaluate(p, x, end, w)
        if not has_nu:
            try:
                nu = -np.linalg.lstsq(w.J_hat.T, objective_grad, rcond=np.finfo(np.float64).eps * nx)[0]
            except Exception:
                return LINALG, iteration, 0.0
            has_nu = True
        grad = objective_grad + w.J_hat.T @ nu
        converged = (np.abs(res_hat).max() <= 0.01 * p.tolerance
                     and np.abs(grad).max() <= 1e-9 * max(1.0, np.abs(x).max()))
        _lagrangian_hessian(p, nu, end, w)
        if converged:
            return _second_order(p, x, w, saddle, iteration)
        if min_torque and not _lift_inertia(p, tracking, w):
            return LINALG, iteration, 0.0
        if blocks:
            finite, step = block_kkt_step(w.H, w.J_hat, grad, res_hat, p.column, LEVENBERG_DAMPING)
        else:
            finite, step = _kkt_step(grad, res_hat, w)
        if not finite:
            return FAILED, iteration, 0.0
        dx, dnu = step[:nx], step[nx:]
        limit = 2.0 * max(1.0, np.abs(x).max())
        shrink = min(1.0, limit / max(np.abs(dx).max(), 1e-300))   # guard against wild steps
        if min_torque:   # backtracking on φ + ρ|ĉ|₁, ρ above the largest multiplier
            rho = max(rho, 1.1 * np.abs(nu + dnu).max())
            shrink = _backtrack(p, x, dx, shrink, rho, res_hat, objective_grad, w)
        x = x + shrink * dx
        nu = nu + shrink * dnu
        if np.abs(x).max() * p.mu_s > 1e3 * p.mu_max:
            return FAILED, iteration, 0.0
    return FAILED, max_iterations, 0.0


@jit
def newton(p, x0, nu0, has_nu, max_iterations, escape, tracking, end):
    """:func:`_iterate`; at a saddle of objective 1 with ``escape``, one step of ESCAPE_STEP along the
    lowest curvature in null(J) and a globalised Newton from there (no second escape).

    Parameters
    ----------
    p : KktProblem
        The allocation.
    x0 : ndarray (nx,)
        Start ``[μs; μc]`` (6n; with K frequencies the members' sets, ``p.column``), A·m², frame I.
    nu0 : ndarray (constraints,)
        Start multipliers of the physical constraints, used if ``has_nu``.
    has_nu : bool
        False: the multipliers start as least squares at x0.
    max_iterations : int
        Newton iterations of the first solve.
    escape, tracking : bool
        Escape a saddle of objective 1; continuing a nearby minimum (the smaller inertia margin).
    end : KktEnd
        Receives the end point: sets (S, n, 3), A·m², frame I, and multipliers.

    Returns
    -------
    status, iterations, residual : int, int, float
        MINIMUM, SADDLE, FAILED or LINALG; the relative residual at a MINIMUM or SADDLE.
    """
    nx, nc = x0.shape[0], p.rows.shape[0]
    saddle = (np.empty(nx), np.empty((nx, nx)), np.empty((nc, nx)))
    status, iterations, residual = _iterate(p, x0, nu0, has_nu, max_iterations, tracking, end, saddle)
    if status != SADDLE or not escape or p.objective != MIN_TORQUE:
        return status, iterations, residual
    x_end, H_end, J_end = saddle
    try:
        direction = lowest_curvature_direction(H_end, J_end)
    except Exception:
        return LINALG, iterations, residual
    x_out = x_end + ESCAPE_STEP * max(1.0, np.abs(x_end).max()) * direction
    status, more, residual = _iterate(p, x_out * p.mu_s, end.nu.copy(), True, HOMOTOPY_ITERATIONS, False, end,
                                      saddle)
    return status, iterations + more, residual


@jit
def warm_solve(objective, regularisation, tolerance, mu_max, r_I, f_cmd_I, tau_cmd_I, x_last, nu_last, has_previous,
               x_previous, nu_previous, has_nu_previous, column, sets_out, nu_out):
    """The allocator's warm path: from the last solution and its multipliers, extrapolated linearly
    from the previous point if ``has_previous`` (the multipliers too if ``has_nu_previous``), Newton
    (tracking); objective 1 then, if that failed, a globalised Newton from the same start.
    Otherwise the allocator starts again in Python (same functions, same results) to hold, report
    or restart.

    Parameters
    ----------
    objective, regularisation, tolerance, mu_max : int, float, float, float
        As in :class:`KktProblem`.
    r_I, f_cmd_I, tau_cmd_I : ndarray (n, 3)
        Positions (m), commanded forces (N) and torques (N·m), frame I.
    x_last, x_previous : ndarray (nx,)
        The last and the previous solution ``[μs; μc]`` (the members' sets), A·m², frame I.
    nu_last, nu_previous : ndarray (constraints,)
        Their multipliers.
    has_previous, has_nu_previous : bool
        Whether x_previous, nu_previous are known.
    column : ndarray (S, n) int
        As in :class:`KktProblem` (one frequency: ``[[0, 3, …], [3n, 3n + 3, …]]``).
    sets_out, nu_out : ndarray (S, n, 3), (constraints,)
        Receive the dipole sets (one frequency: sine, cosine; A·m², frame I) and the multipliers.

    Returns
    -------
    solved, iterations, residual : bool, int, float
        Solved if the command passes :func:`command_check`, is not zero, and the end point is a
        minimum within ``tolerance`` with every coil's peak dipole (summed over the frequencies) ≤
        ``mu_max``.
    """
    if command_check(objective, r_I, f_cmd_I, tau_cmd_I)[0] != COMMAND_OK:
        return False, 0, 0.0
    length, force, mu_s = scales(objective, r_I, f_cmd_I, tau_cmd_I)
    if command_scale(objective, length, f_cmd_I, tau_cmd_I) == 0.0:
        return False, 0, 0.0
    rows = row_scales(objective, force, length, r_I.shape[0])
    p = KktProblem(objective, regularisation, r_I, f_cmd_I, tau_cmd_I, length, force, mu_s, rows, tolerance, mu_max,
                   column)
    end = KktEnd(sets_out, nu_out)
    x0 = 2.0 * x_last - x_previous if has_previous else x_last
    nu0 = 2.0 * nu_last - nu_previous if has_previous and has_nu_previous else nu_last
    status, iterations, residual = newton(p, x0, nu0, True, NEWTON_ITERATIONS, True, True, end)
    if status != MINIMUM and objective == MIN_TORQUE and status != LINALG:
        status, more, residual = newton(p, x0, nu0, True, HOMOTOPY_ITERATIONS, True, False, end)
        iterations += more
    if status != MINIMUM:
        return False, iterations, residual
    return residual <= tolerance and peak_dipole(sets_out) <= mu_max, iterations, residual
