"""Both objectives' formulas, compiled: scales, constraints, residual and the command's check.

Objectives (``objective``, :mod:`~dipole_allocator.settings`):

* ``MIN_NORM`` (0, proposed law): min ½|x̂|² s.t. the forces and torques of satellites 2..n;
* ``MIN_TORQUE`` (1, conventional law): min φ = ½|τ̂|² + ½ε|x̂|², τ̂ = τ/T_s on all n satellites,
  s.t. the forces of satellites 2..n.

Scaled units (:class:`~dipole_allocator.scaling.Scaling`): ``x̂ = x/μ_s``, constraint rows ``ĉ =
c·rows``, ``τ̂ = τ/T_s`` with ``T_s = F_s d̄``. All vectors are in frame I. The Newton-KKT iteration
on them is :mod:`~dipole_allocator.kkt`; the Python strategy (:mod:`~dipole_allocator.objectives`)
calls the same functions.
"""
from __future__ import annotations

import math

import numpy as np

from modelbase.compiled import jit
from orbit_plant.attitude import cross1
from orbit_plant.electromagnetics import MU0_OVER_4PI, mean_separation

from .derivatives import averaged_derivatives_loop
from .settings import MIN_NORM

# A command may miss momentum conservation by this much (relative), e.g. one computed for positions
# one step old (Jacobi stepping): satellites 2..n get the command, satellite 1 the difference.
CONSERVATION_TOLERANCE = 1e-3
COMMAND_OK, BAD_R, BAD_F, BAD_TAU, LINEAR, ANGULAR = range(6)   # command_check's verdicts
MAX_POSITION = 1e9     # m: largest |r| element allocated (fields fall as d^-4, dipoles as d^2: powers overflow)
MAX_COMMAND = 1e100    # N, N·m: largest |f_cmd|, |tau_cmd| element allocated (the solver squares them)


@jit
def command_scale(objective, length, f_cmd, tau_cmd):
    """Size of the constrained command: ``|f_cmd|∞ d̄``, objective 0 also ``|τ_cmd|∞``.

    Parameters
    ----------
    objective : int
        MIN_NORM or MIN_TORQUE.
    length : float
        Mean separation d̄, m.
    f_cmd, tau_cmd : ndarray (n, 3)
        Commanded forces (N) and torques (N·m), frame I.

    Returns
    -------
    float
        N·m.
    """
    scale = np.abs(f_cmd).max() * length
    if objective == MIN_NORM:
        scale = max(scale, np.abs(tau_cmd).max())
    return scale


@jit
def scales(objective, r_I, f_cmd, tau_cmd):
    """The allocation's scales, ``F_s = 3 (μ0/4π) μ_s²/d̄⁴``.

    Parameters
    ----------
    objective : int
        MIN_NORM or MIN_TORQUE.
    r_I, f_cmd, tau_cmd : ndarray (n, 3)
        Positions (m), commanded forces (N) and torques (N·m), frame I.

    Returns
    -------
    length, force, mu_s : float
        Mean separation d̄ (m), force scale F_s (N) and the dipole μ_s whose pair force at d̄ is F_s (A·m²).
    """
    length = mean_separation(r_I)
    force = max(command_scale(objective, length, f_cmd, tau_cmd) / length, 1e-300)
    return length, force, math.sqrt(force * length ** 4 / (3.0 * MU0_OVER_4PI))


@jit
def row_scales(objective, force, length, n):
    """Scale of each constraint row: 1/F_s (forces of satellites 2..n), 1/(F_s d̄) (their torques).

    Parameters
    ----------
    objective : int
        MIN_NORM or MIN_TORQUE.
    force, length : float
        F_s (N) and d̄ (m) of :func:`scales`.
    n : int
        Number of satellites.

    Returns
    -------
    ndarray (constraint_count(objective, n),)
        1/N and 1/(N·m).
    """
    m3 = 3 * n - 3
    rows = np.empty(2 * m3 if objective == MIN_NORM else m3)
    rows[:m3] = 1.0 / force
    rows[m3:] = 1.0 / (force * length)
    return rows


@jit
def constraint_count(objective, n):
    """Number of equality constraints: 6n − 6 (objective 0) or 3n − 3 (objective 1).

    Parameters
    ----------
    objective, n : int
        MIN_NORM or MIN_TORQUE; the number of satellites.
    """
    return 6 * n - 6 if objective == MIN_NORM else 3 * n - 3


@jit
def constraints(objective, r_I, sets, column, f_cmd, tau_cmd, res, J, f, t, Jf_all, Jt_all):
    """The objective's equality constraints (physical units) and the averaged force and torque of
    the sets, all in place.

    Parameters
    ----------
    objective : int
        MIN_NORM or MIN_TORQUE.
    r_I : ndarray (n, 3)
        Positions, m, frame I.
    sets : ndarray (S, n, 3)
        The dipole sets, A·m², frame I: the sine sets of the K frequencies, then their cosine sets
        (K = 1: ``[μs, μc]``), zero off the assignment.
    column : ndarray (S, n) int
        First column of member (s, j) in the unknowns x, −1 off the assignment
        (:func:`~dipole_allocator.derivatives.averaged_derivatives_loop`).
    f_cmd, tau_cmd : ndarray (n, 3)
        Commanded forces (N) and torques (N·m), frame I.
    res, J : ndarray (rows,), (rows, columns)
        Receive the residuals (N, N·m) and their Jacobian with respect to x.
    f, t : ndarray (n, 3)
        Receive the averaged force (N) and torque (N·m) on all n satellites, frame I.
    Jf_all, Jt_all : ndarray (3n, columns)
        Receive their Jacobians.
    """
    averaged_derivatives_loop(r_I, sets, column, f, t, Jf_all, Jt_all)
    n = r_I.shape[0]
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
    conservation; objective 1: forces only); the error itself for a zero command.

    Parameters
    ----------
    objective : int
        MIN_NORM or MIN_TORQUE.
    length : float
        d̄, m.
    f, t, f_cmd, tau_cmd : ndarray (n, 3)
        Achieved and commanded forces (N) and torques (N·m), frame I.

    Returns
    -------
    float
        Dimensionless (N·m for a zero command).
    """
    error = np.abs(f[1:] - f_cmd[1:]).max() * length
    if objective == MIN_NORM:
        error = max(error, np.abs(t[1:] - tau_cmd[1:]).max())
    scale = command_scale(objective, length, f_cmd, tau_cmd)
    return error / scale if scale > 0.0 else error


@jit
def command_check(objective, r_I, f_cmd, tau_cmd):
    """Whether a command can be allocated.

    Parameters
    ----------
    objective : int
        MIN_NORM or MIN_TORQUE.
    r_I, f_cmd, tau_cmd : ndarray (n, 3)
        Positions (m), commanded forces (N) and torques (N·m), frame I.

    Returns
    -------
    verdict, j, k : int, int, int
        ``COMMAND_OK``, or the first element (j, k) of r_I, f_cmd, tau_cmd that is not finite or
        beyond MAX_POSITION / MAX_COMMAND, or a violated conservation law (LINEAR; objective 0 also
        ANGULAR, ``Σ (r × f_cmd + τ_cmd) = 0``) to CONSERVATION_TOLERANCE.
    """
    n = r_I.shape[0]
    for verdict in (BAD_R, BAD_F, BAD_TAU):
        value = r_I if verdict == BAD_R else (f_cmd if verdict == BAD_F else tau_cmd)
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
            cross1(r_I[j], f_cmd[j], arm)
            moment += arm
        if np.abs(moment + lsum).max() > CONSERVATION_TOLERANCE * command_scale(objective, mean_separation(r_I),
                                                                                f_cmd, tau_cmd):
            return ANGULAR, 0, 0
    return COMMAND_OK, 0, 0
