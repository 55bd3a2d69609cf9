"""The allocation's compiled core: both objectives' formulas and the Newton-KKT iteration (one home).

Everything here runs compiled (numba) on plain arrays, so the allocator's warm path
(:func:`warm_solve`) and the compiled closed loop call it without Python; the Python strategy
(:mod:`~dipole_allocator.objectives`: cold starts, restarts, homotopy) calls the same functions.

Objectives (``objective``, :mod:`~dipole_allocator.settings`):

* ``MIN_NORM`` (0, proposed law): min ½|x̂|² s.t. the forces and torques of satellites 2..n;
* ``MIN_TORQUE`` (1, conventional law): min φ = ½|τ̂|² + ½ε|x̂|², τ̂ = τ/T_s on all n satellites,
  s.t. the forces of satellites 2..n.

Scaled units (:class:`~dipole_allocator.scaling.Scaling`): ``x̂ = x/μ_s``, constraint rows ``ĉ =
c·rows``, ``τ̂ = τ/T_s`` with ``T_s = F_s d̄``. The Lagrangian Hessian is exact (the constraints are
bilinear, :mod:`~dipole_allocator.derivatives`); a small Levenberg term regularises the flat phase
direction of the (μs, μc) family of solutions. Objective 1's φ is nearly flat: its Newton steps
lift the reduced Hessian to ``INERTIA_MARGIN`` (globalised) or, tracking a nearby minimum, to
``TRACKING_MARGIN·ε``, and backtrack on an ℓ1 merit; converged to a saddle (a pitchfork of the path
of minima), Newton escapes once along the negative curvature.
"""
from __future__ import annotations

import math

import numpy as np

from modelbase.compiled import jit
from orbit_plant.attitude import cross1
from orbit_plant.electromagnetics import MU0_OVER_4PI, mean_separation

from .derivatives import averaged_derivatives_loop, set_hessian_loop
from .null_space import is_local_minimum, lowest_curvature_direction, reduced_min_eigenvalue
from .settings import MIN_NORM, MIN_TORQUE

# A command may miss momentum conservation by this much (relative), e.g. one computed for positions
# one step old (Jacobi stepping): satellites 2..n get the command, satellite 1 the difference.
CONSERVATION_TOLERANCE = 1e-3
NEWTON_ITERATIONS = 30      # default iteration limit of one solve
HOMOTOPY_ITERATIONS = 300   # objective 1, globalised: the quartic objective is flat, the steps short
LEVENBERG_DAMPING = 1e-6
INERTIA_MARGIN = 1e-3       # globalised objective-1 Newton steps keep the reduced Hessian ≥ this
TRACKING_MARGIN = 1e-3      # warm objective-1 Newton steps keep it ≥ this·ε (near-exact: fast when tracking)
ESCAPE_STEP = 0.1           # step off a saddle of objective 1, relative to max(1, |x̂|∞)
SECOND_ORDER_TOLERANCE = 1e-8   # relative, of the positive semi-definiteness test

MINIMUM, SADDLE, FAILED, LINALG = 0, 1, 2, 3   # end of a Newton solve: accepted, saddle, failed, LAPACK error
COMMAND_OK, BAD_R, BAD_F, BAD_TAU, LINEAR, ANGULAR = range(6)   # command_check's verdicts
MAX_POSITION = 1e9     # m: largest |r| element allocated (fields fall as d^-4, dipoles as d^2: powers overflow)
MAX_COMMAND = 1e100    # N, N·m: largest |f_cmd|, |tau_cmd| element allocated (the solver squares them)


# -- the objectives' formulas -------------------------------------------------------------------
@jit
def command_scale(objective, length, f_cmd, tau_cmd):
    """Size of the constrained command (N·m): ``|f_cmd|∞ d̄``, objective 0 also ``|τ_cmd|∞``."""
    scale = np.abs(f_cmd).max() * length
    if objective == MIN_NORM:
        scale = max(scale, np.abs(tau_cmd).max())
    return scale


@jit
def scales(objective, r, f_cmd, tau_cmd):
    """(d̄, F_s, μ_s): mean separation (m), force scale (N) and the dipole whose pair force at d̄ is F_s,
    ``F_s = 3 (μ0/4π) μ_s²/d̄⁴`` (A·m²)."""
    length = mean_separation(r)
    force = max(command_scale(objective, length, f_cmd, tau_cmd) / length, 1e-300)
    return length, force, math.sqrt(force * length ** 4 / (3.0 * MU0_OVER_4PI))


@jit
def row_scales(objective, force, length, n):
    """Scale of each constraint row: 1/F_s (forces of satellites 2..n), 1/(F_s d̄) (their torques)."""
    m3 = 3 * n - 3
    rows = np.empty(2 * m3 if objective == MIN_NORM else m3)
    rows[:m3] = 1.0 / force
    rows[m3:] = 1.0 / (force * length)
    return rows


@jit
def constraint_count(objective, n):
    return 6 * n - 6 if objective == MIN_NORM else 3 * n - 3


@jit
def constraints(objective, r, s, c, f_cmd, tau_cmd, res, J, f, t, Jf_all, Jt_all):
    """Residuals ``res`` and Jacobian ``J`` (rows × 6n) of the objective's equality constraints
    (physical units), the averaged force f and torque t (n, 3) of the sets s, c on all n satellites
    and their Jacobians (3n × 6n), all in place."""
    averaged_derivatives_loop(r, s, c, f, t, Jf_all, Jt_all)
    n = r.shape[0]
    m3 = 3 * n - 3
    for i in range(m3):
        j, k = 1 + i // 3, i % 3
        res[i] = f[j, k] - f_cmd[j, k]
        J[i] = Jf_all[3 + i]
        if objective == MIN_NORM:
            res[m3 + i] = t[j, k] - tau_cmd[j, k]
            J[m3 + i] = Jt_all[3 + i]


@jit
def relative_residual(objective, length, f, t, f_cmd, tau_cmd):
    """``max(|Δf|∞ d̄, |Δτ|∞) / command_scale`` over satellites 2..n (satellite 1 follows from
    conservation; objective 1: forces only); the error itself for a zero command."""
    error = np.abs(f[1:] - f_cmd[1:]).max() * length
    if objective == MIN_NORM:
        error = max(error, np.abs(t[1:] - tau_cmd[1:]).max())
    scale = command_scale(objective, length, f_cmd, tau_cmd)
    return error / scale if scale > 0.0 else error


@jit
def command_check(objective, r, f_cmd, tau_cmd):
    """(verdict, j, k): ``COMMAND_OK``, or the first element of r, f_cmd, tau_cmd that is not finite
    or beyond MAX_POSITION / MAX_COMMAND, or a violated conservation law (linear; objective 0 also
    angular, ``Σ (r × f_cmd + τ_cmd) = 0``) to CONSERVATION_TOLERANCE."""
    n = r.shape[0]
    for verdict in (BAD_R, BAD_F, BAD_TAU):
        value = r if verdict == BAD_R else (f_cmd if verdict == BAD_F else tau_cmd)
        limit = MAX_POSITION if verdict == BAD_R else MAX_COMMAND
        for j in range(n):
            for k in range(3):
                if not abs(value[j, k]) <= limit:   # NaN too
                    return verdict, j, k
    if np.abs(f_cmd.sum(axis=0)).max() > CONSERVATION_TOLERANCE * np.abs(f_cmd).max():
        return LINEAR, 0, 0
    if objective == MIN_NORM:
        lsum = tau_cmd.sum(axis=0)
        moment, arm = np.zeros(3), np.empty(3)
        for j in range(n):
            cross1(r[j], f_cmd[j], arm)
            moment += arm
        if np.abs(moment + lsum).max() > CONSERVATION_TOLERANCE * command_scale(objective, mean_separation(r),
                                                                                f_cmd, tau_cmd):
            return ANGULAR, 0, 0
    return COMMAND_OK, 0, 0


# -- Newton-KKT ---------------------------------------------------------------------------------
@jit
def _min_torque_value(tau_hat, x, regularisation):
    """φ at x̂ with scaled torques τ̂ (3n)."""
    return (0.5 * tau_hat) @ tau_hat + (0.5 * regularisation * x) @ x


@jit
def _iterate(objective, regularisation, r, f_cmd, tau_cmd, length, force, mu_s, rows, tolerance, mu_max,
             x0, nu0, has_nu, max_iterations, tracking, s_out, c_out, nu_out, x_end, H_end, J_end):
    """Newton on the KKT conditions from ``x0`` (6n, A·m²) and the multipliers ``nu0`` of the
    physical constraints (``has_nu`` False: least squares at x0).

    Converged (ĉ to 1 % of ``tolerance``, the Lagrangian gradient to 1e-9), the point is a MINIMUM if
    the Lagrangian Hessian is positive semi-definite on null(J), else a SADDLE (then ``x_end``,
    ``H_end``, ``J_end`` hold x̂, the Hessian and the scaled Jacobian there). ``tracking``: continuing
    a nearby minimum (objective 1's inertia margin). Returns (status, iterations, relative residual);
    ``s_out``, ``c_out`` (n, 3) receive the sets of the last iterate evaluated, ``nu_out`` its
    physical multipliers.
    """
    n = r.shape[0]
    n3, nx, nc, m3 = 3 * n, 6 * n, rows.shape[0], 3 * n - 3
    torque_scale = force * length
    min_torque = objective == MIN_TORQUE
    x = x0 / mu_s
    nu = nu0 / rows if has_nu else np.zeros(nc)
    eye = np.eye(nx)
    K = np.zeros((nx + nc, nx + nc))
    rhs = np.empty(nx + nc)
    res, J = np.empty(nc), np.empty((nc, nx))
    f, t = np.empty((n, 3)), np.empty((n, 3))
    Jf_all, Jt_all = np.empty((n3, nx)), np.empty((n3, nx))
    res_try, J_try = np.empty(nc), np.empty((nc, nx))
    f_try, t_try = np.empty((n, 3)), np.empty((n, 3))
    Jf_try, Jt_try = np.empty((n3, nx)), np.empty((n3, nx))
    alpha, beta = np.zeros((n, 3)), np.zeros((n, 3))
    Hq = np.empty((n3, n3))
    tau_hat = np.zeros(n3)
    Jt_hat = np.zeros((n3, nx))
    J_hat, H = np.empty((nc, nx)), np.empty((nx, nx))
    rho = 0.0   # the ℓ1 merit's weight, kept over the solve
    for iteration in range(1, max_iterations + 1):
        s_out[:] = (x[:n3] * mu_s).reshape(n, 3)
        c_out[:] = (x[n3:] * mu_s).reshape(n, 3)
        constraints(objective, r, s_out, c_out, f_cmd, tau_cmd, res, J, f, t, Jf_all, Jt_all)
        res_hat = res * rows
        for i in range(nc):
            for q in range(nx):
                J_hat[i, q] = J[i, q] * rows[i] * mu_s
        if min_torque:
            tau_hat[:] = t.reshape(n3) / torque_scale
            Jt_hat[:] = Jt_all * (mu_s / torque_scale)
            objective_grad = Jt_hat.T @ tau_hat + regularisation * x
        else:
            objective_grad = x.copy()
        if not has_nu:
            try:
                nu = -np.linalg.lstsq(J_hat.T, objective_grad, rcond=np.finfo(np.float64).eps * nx)[0]
            except Exception:
                return LINALG, iteration, 0.0
            has_nu = True
        grad = objective_grad + J_hat.T @ nu
        converged = (np.abs(res_hat).max() <= 0.01 * tolerance
                     and np.abs(grad).max() <= 1e-9 * max(1.0, np.abs(x).max()))
        phys = nu * rows
        nu_out[:] = phys
        alpha[1:] = phys[:m3].reshape(n - 1, 3)
        if min_torque:
            beta[:] = tau_hat.reshape(n, 3) / torque_scale
        else:
            beta[1:] = phys[m3:].reshape(n - 1, 3)
        set_hessian_loop(r, alpha, beta, Hq)
        Hq *= 0.5
        Hq *= mu_s ** 2
        if min_torque:
            H[:] = eye * regularisation + Jt_hat.T @ Jt_hat
        else:
            H[:] = eye
        H[:n3, :n3] += Hq
        H[n3:, n3:] += Hq
        if converged:
            residual = relative_residual(objective, length, f, t, f_cmd, tau_cmd)
            try:
                minimum = is_local_minimum(H, J_hat, SECOND_ORDER_TOLERANCE,
                                           0.01 * regularisation if min_torque else 0.0)
            except Exception:
                return LINALG, iteration, residual
            if minimum:
                return MINIMUM, iteration, residual
            x_end[:] = x
            H_end[:] = H
            J_end[:] = J_hat
            return SADDLE, iteration, residual
        if min_torque:   # descend to a minimum, not a saddle of the quartic: reduced Hessian ≥ the margin
            try:
                lowest = reduced_min_eigenvalue(H, J_hat)   # (≈ 0 always: the phase symmetry)
            except Exception:
                return LINALG, iteration, 0.0
            floor = TRACKING_MARGIN * regularisation if tracking else INERTIA_MARGIN
            if lowest < floor:
                for i in range(nx):
                    H[i, i] += floor - lowest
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
            return FAILED, iteration, 0.0
        if not np.all(np.isfinite(step)):
            return FAILED, iteration, 0.0
        dx, dnu = step[:nx], step[nx:]
        limit = 2.0 * max(1.0, np.abs(x).max())
        shrink = min(1.0, limit / max(np.abs(dx).max(), 1e-300))   # guard against wild steps
        if min_torque:   # backtracking on φ + ρ|ĉ|₁, ρ above the largest multiplier
            rho = max(rho, 1.1 * np.abs(nu + dnu).max())
            merit = _min_torque_value(tau_hat, x, regularisation) + rho * np.abs(res_hat).sum()
            slope = objective_grad @ dx - rho * np.abs(res_hat).sum()
            for _ in range(20):
                x_try = x + shrink * dx
                constraints(objective, r, (x_try[:n3] * mu_s).reshape(n, 3), (x_try[n3:] * mu_s).reshape(n, 3),
                            f_cmd, tau_cmd, res_try, J_try, f_try, t_try, Jf_try, Jt_try)
                trial = (_min_torque_value(t_try.reshape(n3) / torque_scale, x_try, regularisation)
                         + rho * np.abs(res_try * rows).sum())
                if trial <= merit + 1e-4 * shrink * min(slope, 0.0):
                    break
                shrink *= 0.5
        x = x + shrink * dx
        nu = nu + shrink * dnu
        if np.abs(x).max() * mu_s > 1e3 * mu_max:
            return FAILED, iteration, 0.0
    return FAILED, max_iterations, 0.0


@jit
def newton(objective, regularisation, r, f_cmd, tau_cmd, length, force, mu_s, rows, tolerance, mu_max,
           x0, nu0, has_nu, max_iterations, escape, tracking, s_out, c_out, nu_out):
    """:func:`_iterate`; at a saddle of objective 1 with ``escape``, one step of ESCAPE_STEP along the
    lowest curvature in null(J) and a globalised Newton from there (no second escape).
    Returns (status, iterations, residual); the end point in ``s_out``, ``c_out``, ``nu_out``."""
    nx, nc = x0.shape[0], rows.shape[0]
    x_end, H_end, J_end = np.empty(nx), np.empty((nx, nx)), np.empty((nc, nx))
    status, iterations, residual = _iterate(objective, regularisation, r, f_cmd, tau_cmd, length, force, mu_s, rows,
                                            tolerance, mu_max, x0, nu0, has_nu, max_iterations, tracking,
                                            s_out, c_out, nu_out, x_end, H_end, J_end)
    if status != SADDLE or not escape or objective != MIN_TORQUE:
        return status, iterations, residual
    try:
        direction = lowest_curvature_direction(H_end, J_end)
    except Exception:
        return LINALG, iterations, residual
    x_out = x_end + ESCAPE_STEP * max(1.0, np.abs(x_end).max()) * direction
    status, more, residual = _iterate(objective, regularisation, r, f_cmd, tau_cmd, length, force, mu_s, rows,
                                      tolerance, mu_max, x_out * mu_s, nu_out.copy(), True, HOMOTOPY_ITERATIONS,
                                      False, s_out, c_out, nu_out, x_end, H_end, J_end)
    return status, iterations + more, residual


@jit
def warm_solve(objective, regularisation, tolerance, mu_max, r, f_cmd, tau_cmd, x_last, nu_last, has_previous,
               x_previous, nu_previous, has_nu_previous, s_out, c_out, nu_out):
    """The allocator's warm path: from the last solution ``x_last`` (6n, A·m²) and its multipliers,
    extrapolated linearly from the previous point if ``has_previous`` (the multipliers too if
    ``has_nu_previous``), Newton (tracking); objective 1 then, if that failed, a globalised Newton from the
    same start. Returns (solved, iterations, residual): solved if the command passes
    :func:`command_check`, is not zero, and the end point is a minimum within ``tolerance`` with
    every coil's peak dipole ≤ ``mu_max`` (then in s_out, c_out, nu_out). Otherwise the allocator
    starts again in Python (same functions, same results) to hold, report or restart.
    """
    if command_check(objective, r, f_cmd, tau_cmd)[0] != COMMAND_OK:
        return False, 0, 0.0
    length, force, mu_s = scales(objective, r, f_cmd, tau_cmd)
    if command_scale(objective, length, f_cmd, tau_cmd) == 0.0:
        return False, 0, 0.0
    rows = row_scales(objective, force, length, r.shape[0])
    x0 = 2.0 * x_last - x_previous if has_previous else x_last
    nu0 = 2.0 * nu_last - nu_previous if has_previous and has_nu_previous else nu_last
    status, iterations, residual = newton(objective, regularisation, r, f_cmd, tau_cmd, length, force, mu_s, rows,
                                          tolerance, mu_max, x0, nu0, True, NEWTON_ITERATIONS, True, True,
                                          s_out, c_out, nu_out)
    if status != MINIMUM and objective == MIN_TORQUE and status != LINALG:
        status, more, residual = newton(objective, regularisation, r, f_cmd, tau_cmd, length, force, mu_s, rows,
                                        tolerance, mu_max, x0, nu0, True, HOMOTOPY_ITERATIONS, True, False,
                                        s_out, c_out, nu_out)
        iterations += more
    if status != MINIMUM:
        return False, iterations, residual
    peak = np.sqrt(s_out ** 2 + c_out ** 2).max()
    return residual <= tolerance and peak <= mu_max, iterations, residual
