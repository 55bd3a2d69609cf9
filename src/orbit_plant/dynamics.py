"""Equations of motion of n EMFF satellites with reaction wheels (paper eqs. 1, 3, 5).

State ``X`` is one array of shape (5, n, 3), indexed by name: ``X[R] = r_j`` (m, frame I),
``X[V] = ṙ_j`` (m/s, I), ``X[SIGMA] = σ_j`` (MRP of B_j relative to I), ``X[OMEGA] = ω_j`` (rad/s,
body B_j, relative to I), ``X[H] = h_j`` (N·m·s, body B_j): the wheels' absolute spin momentum, the
inertia ``J_j`` excluding their spin inertia (Schaub & Junkins); satellites ``rw_count + 1 .. n``
carry no wheels and keep ``h_j ≡ 0``.

    r̈_j = f_j / m_j + n² (3 ô ôᵀ − E) r_j
    σ̇_j = Z(σ_j) ω_j
    J_j ω̇_j = τ_j − ḣ_j − ω_j × (J_j ω_j + h_j) + τ_g,j + τ_m,j,    ḣ_j = u_h,j

with τ_j = C^{B_j/I} τ_j,I the EM torque in the body frame. In the near-field model the coils'
correction to the dipole law (:mod:`orbit_plant.coils`) is tabulated at the state each step starts
from and held over the step (``Actuation.coil_correction``). Inputs (held over a step): ``mu_sin``,
``mu_cos``, ``mu_dc`` (n, 3) A·m² frame I; ``hdot_cmd`` (n, 3) N·m body frames; ``mu_sin_q``,
``mu_cos_q`` (K − 1, n, 3) A·m² frame I of frequencies 2..K (:mod:`orbit_plant.multiplexing`).

The compiled loops :func:`rates` and :func:`rk4` (one communication step) take the parameters as
one record, :class:`~orbit_plant.parameters.PlantConstants` (``PlantParams.constants``), and the
step's inputs as another, :class:`Actuation`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from modelbase.compiled import jit, record
from modelbase.errors import ModelInputError, check_finite

from .attitude import dcm_from_mrp1, mrp_rate1
from .coils import add_corrections, corrections, overlapping_pair
from .electromagnetics import AVERAGED, NEAR_FIELD, closest_pair, dipole_sets, extra_frequencies, pair_force_torque
from .environment import gravity_gradient_torque1, magnetic_torque1, radial_unit1, tidal_acceleration1
from .errors import SeparationError
from .parameters import IntegratorSettings, PlantParams, check_coils_apart, substeps

R, V, SIGMA, OMEGA, H = range(5)   # the state's rows: r_I, v_I, sigma_BI, omega_B, h_B
OK, TOO_CLOSE, COILS_OVERLAP = 0, 1, 2   # status of rk4


@dataclass
class PlantInputs:
    """Actuator inputs held constant over one communication step."""

    mu_sin: np.ndarray    # (n, 3) A·m², frame I
    mu_cos: np.ndarray    # (n, 3) A·m², frame I
    mu_dc: np.ndarray     # (n, 3) A·m², frame I
    hdot_cmd: np.ndarray  # (n, 3) N·m, body frames
    mu_sin_q: np.ndarray | None = None   # (K − 1, n, 3) A·m², frame I: frequencies 2..K (None: K = 1)
    mu_cos_q: np.ndarray | None = None   # (K − 1, n, 3) A·m², frame I

    @classmethod
    def zeros(cls, n: int, frequencies: int = 1) -> "PlantInputs":
        """Zero inputs for n satellites and K = ``frequencies`` AC frequencies."""
        extra = [None if frequencies == 1 else np.zeros((frequencies - 1, n, 3)) for _ in range(2)]
        return cls(*(np.zeros((n, 3)) for _ in range(4)), *extra)


@record
class Actuation(NamedTuple):
    """A step's inputs as the compiled loops take them (one numba record), held over the step."""

    mu_sin: np.ndarray     # (n, 3) A·m², frame I
    mu_cos: np.ndarray     # (n, 3) A·m², frame I
    mu_dc: np.ndarray      # (n, 3) A·m², frame I
    hdot: np.ndarray       # (n, 3) N·m, body frames (applied on satellites with wheels)
    ideal: bool            # apply f_ideal, tau_ideal instead of the dipole model
    f_ideal: np.ndarray    # (n, 3) N, frame I
    tau_ideal: np.ndarray  # (n, 3) N·m, frame I
    coil_dcm: np.ndarray   # (n, 3, 3) C^{B/I} of the near-field corrections (NEAR_FIELD), else empty
    coil_correction: np.ndarray   # (n, n, 2, 3, 3, 3) coils.coil_corrections (NEAR_FIELD), else empty
    mu_sin_q: np.ndarray   # (K − 1, n, 3) A·m², frame I: sine amplitudes of frequencies 2..K
    mu_cos_q: np.ndarray   # (K − 1, n, 3) A·m², frame I: their cosine amplitudes


_last_tables: list = [None, None]   # [key, (C, D)] of the last coil tabulation


def _coil_tables(X: np.ndarray, coil_radius: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`~orbit_plant.coils.corrections` at the positions and attitudes of X, reused when they
    are those of the last call (a step's published outputs and the next step's start share a state)."""
    r, sigma = np.ascontiguousarray(X[R], dtype=float), np.ascontiguousarray(X[SIGMA], dtype=float)
    radius = np.ascontiguousarray(coil_radius, dtype=float)
    key = (r.tobytes(), sigma.tobytes(), radius.tobytes())
    if _last_tables[0] != key:
        check_coils_apart(r, radius)   # the tabulation needs d_jk > a_j + a_k
        _last_tables[:] = [key, corrections(r, sigma, radius)]
    return _last_tables[1]


def _actuation(u: PlantInputs, p: PlantParams, ideal, X: np.ndarray) -> Actuation:
    """The record of u, and of ``ideal = (f_I, tau_I)`` if given; in the near-field model with the
    coil corrections tabulated at the state X."""
    def array(a):
        return np.ascontiguousarray(a, dtype=float)
    if p.em_model == NEAR_FIELD and ideal is None:
        C, D = _coil_tables(X, p.coil_radius)
    else:
        C, D = np.zeros((0, 3, 3)), np.zeros((0, 0, 2, 3, 3, 3))
    s_q, c_q = (extra_frequencies(a, p.n) for a in (u.mu_sin_q, u.mu_cos_q))
    K = p.multiplexing.frequencies
    if s_q.shape != (K - 1, p.n, 3) or c_q.shape != (K - 1, p.n, 3):
        raise ModelInputError(f"the amplitudes of frequencies 2..K have shapes {s_q.shape}, {c_q.shape}; the plant "
                              f"has K = {K} frequencies, expected {(K - 1, p.n, 3)}")
    if ideal is None:
        zeros = np.zeros((p.n, 3))
        return Actuation(array(u.mu_sin), array(u.mu_cos), array(u.mu_dc), array(u.hdot_cmd), False, zeros, zeros,
                         C, D, s_q, c_q)
    return Actuation(array(u.mu_sin), array(u.mu_cos), array(u.mu_dc), array(u.hdot_cmd), True, array(ideal[0]),
                     array(ideal[1]), C, D, s_q, c_q)


# -- compiled loops ------------------------------------------------------------------------------
@jit
def rates(t, X, c, u, B_I, dX):
    """Time derivative of the state at t (paper eqs. 1, 3, 5; module docstring). One loop over the
    satellites, no helper calls: it runs four times per RK4 substep.

    Parameters
    ----------
    t : float
        Time, s.
    X, dX : ndarray (5, n, 3)
        State (module docstring); dX receives dX/dt (units per s, frames as X).
    c, u : PlantConstants, Actuation
        The plant's parameters (:class:`~orbit_plant.parameters.PlantConstants`), the step's inputs.
    B_I : ndarray (3,)
        Geomagnetic field at t, T, frame I (used if ``c.geomagnetic``).
    """
    n = X.shape[1]
    f_I, tau_I = np.empty((n, 3)), np.empty((n, 3))   # EM force (N) and torque (N·m)
    count = 2 * u.mu_sin_q.shape[0] + 3
    sets, weights = np.empty((count, n, 3)), np.empty(count)
    if u.ideal:
        f_I[:] = u.f_ideal
        tau_I[:] = u.tau_ideal
        mu_I = u.mu_dc
    else:
        mu_I = dipole_sets(t, c.em_mode, c.omega_f, u.mu_sin, u.mu_cos, u.mu_sin_q, u.mu_cos_q, u.mu_dc, sets,
                           weights)
        pair_force_torque(X[R], sets, sets, weights, f_I, tau_I)
        if c.em_mode == NEAR_FIELD:
            add_corrections(X[R], u.coil_dcm, mu_I, 1.0, u.coil_correction, f_I, tau_I)
    mass, inertia, mean_motion = c.mass, c.inertia, c.mean_motion
    o_I = np.empty(3)
    radial_unit1(t, mean_motion, c.phase0, o_I)
    C_BI = np.empty((3, 3))
    work = np.empty((6, 3))   # 3-vectors of satellite j
    a_g_I, H_B, tau_B, o_B, tau_g_B, tau_m_I = work[0], work[1], work[2], work[3], work[4], work[5]
    for j in range(n):
        r_I, v_I, sigma_BI, omega_B, h_B = X[R, j], X[V, j], X[SIGMA, j], X[OMEGA, j], X[H, j]
        dcm_from_mrp1(sigma_BI, C_BI)
        for i in range(3):   # ṙ = v, v̇ = f/m (+ tidal)
            dX[R, j, i] = v_I[i]
            dX[V, j, i] = f_I[j, i] / mass[j]
        if c.gravity_gradient:
            tidal_acceleration1(r_I, o_I, mean_motion, a_g_I)
            for i in range(3):
                dX[V, j, i] += a_g_I[i]
        mrp_rate1(sigma_BI, omega_B, dX[SIGMA, j])
        J = inertia[j]
        for i in range(3):   # ḣ = u_h; J ω + h
            dX[H, j, i] = u.hdot[j, i] * c.wheels[j]
            H_B[i] = J[i, 0] * omega_B[0] + J[i, 1] * omega_B[1] + J[i, 2] * omega_B[2] + h_B[i]
        for i in range(3):   # τ_B − ḣ − ω × (J ω + h)
            tau_B[i] = C_BI[i, 0] * tau_I[j, 0] + C_BI[i, 1] * tau_I[j, 1] + C_BI[i, 2] * tau_I[j, 2] - dX[H, j, i]
        tau_B[0] -= omega_B[1] * H_B[2] - omega_B[2] * H_B[1]
        tau_B[1] -= omega_B[2] * H_B[0] - omega_B[0] * H_B[2]
        tau_B[2] -= omega_B[0] * H_B[1] - omega_B[1] * H_B[0]
        if c.gravity_gradient:
            for i in range(3):
                o_B[i] = C_BI[i, 0] * o_I[0] + C_BI[i, 1] * o_I[1] + C_BI[i, 2] * o_I[2]
            gravity_gradient_torque1(o_B, J, mean_motion, tau_g_B)
            for i in range(3):
                tau_B[i] += tau_g_B[i]
        if c.geomagnetic:   # C^{B/I} (μ × B_e)
            magnetic_torque1(mu_I[j], B_I, tau_m_I)
            for i in range(3):
                tau_B[i] += C_BI[i, 0] * tau_m_I[0] + C_BI[i, 1] * tau_m_I[1] + C_BI[i, 2] * tau_m_I[2]
        J_inv = c.inertia_inv[j]
        for i in range(3):
            dX[OMEGA, j, i] = J_inv[i, 0] * tau_B[0] + J_inv[i, 1] * tau_B[1] + J_inv[i, 2] * tau_B[2]


@jit
def _stage(out, X, a, k):
    """out = X + a·k over all elements."""
    o, x, d = out.reshape(-1), X.reshape(-1), k.reshape(-1)
    for i in range(o.shape[0]):
        o[i] = x[i] + a * d[i]


@jit
def rk4(t0, X, c, u, B_stages, dt, X_mean):
    """Classical RK4 of :func:`rates` in ``B_stages.shape[0]`` equal substeps from t0, in place on X.

    Substep i starts at ``t0 + i·dt``. MRPs switch to the shadow set after each substep.

    Parameters
    ----------
    t0, dt : float
        Start time and substep, s.
    X : ndarray (5, n, 3)
        State (module docstring), advanced in place.
    c, u : PlantConstants, Actuation
        The plant's parameters, the step's inputs (held over the substeps).
    B_stages : ndarray (N, 3, 3)
        ``B_stages[i]``: B_e at substep i's start, middle and end, T, frame I.
    X_mean : ndarray (5, n, 3)
        Receives the state's mean over the substeps (trapezoidal rule on their ends; σ_j its end
        value if it switched sets).

    Returns
    -------
    status, j, k, distance : int, int, int, float
        (OK, 0, 0, 0.0), or (TOO_CLOSE, j, k, distance in m) after the first substep that brings a
        pair below ``c.min_distance``, or (COILS_OVERLAP, j, k, distance) below a_j + a_k in the
        near-field model.
    """
    k1, k2, k3, k4, Y = (np.empty_like(X), np.empty_like(X), np.empty_like(X), np.empty_like(X),
                         np.empty_like(X))
    x, d1, d2, d3, d4 = X.reshape(-1), k1.reshape(-1), k2.reshape(-1), k3.reshape(-1), k4.reshape(-1)
    N = B_stages.shape[0]
    xm = X_mean.reshape(-1)
    for e in range(x.shape[0]):
        xm[e] = 0.5 * x[e]
    switched = np.zeros(X.shape[1], dtype=np.bool_)
    for i in range(N):
        t = t0 + i * dt
        rates(t, X, c, u, B_stages[i, 0], k1)
        _stage(Y, X, 0.5 * dt, k1)
        rates(t + 0.5 * dt, Y, c, u, B_stages[i, 1], k2)
        _stage(Y, X, 0.5 * dt, k2)
        rates(t + 0.5 * dt, Y, c, u, B_stages[i, 1], k3)
        _stage(Y, X, dt, k3)
        rates(t + dt, Y, c, u, B_stages[i, 2], k4)
        for e in range(x.shape[0]):
            x[e] += (dt / 6.0) * (d1[e] + 2.0 * d2[e] + 2.0 * d3[e] + d4[e])
        for j in range(X.shape[1]):
            sigma_BI = X[SIGMA, j]
            s2 = sigma_BI[0] * sigma_BI[0] + sigma_BI[1] * sigma_BI[1] + sigma_BI[2] * sigma_BI[2]
            if s2 > 1.0:
                switched[j] = True
                for m in range(3):
                    sigma_BI[m] = -sigma_BI[m] / s2
        weight = 0.5 if i == N - 1 else 1.0
        for e in range(x.shape[0]):
            xm[e] += weight * x[e]
        dist, j, k = closest_pair(X[R])
        if dist < c.min_distance:
            return TOO_CLOSE, j, k, dist
        if c.em_mode == NEAR_FIELD:
            dist, j, k = overlapping_pair(X[R], c.coil_radius)
            if dist >= 0.0:
                return COILS_OVERLAP, j, k, dist
    for e in range(x.shape[0]):
        xm[e] /= N
    for j in range(X.shape[1]):
        if switched[j]:
            for m in range(3):
                X_mean[SIGMA, j, m] = X[SIGMA, j, m]
    return OK, 0, 0, 0.0


@jit
def angular_momentum_loop(X, mass, inertia):
    """``L = Σ_j [m_j r_j × ṙ_j + C^{I/B_j} (J_j ω_j + h_j)]`` (paper eq. 3-3).

    Parameters
    ----------
    X : ndarray (5, n, 3)
        State (module docstring).
    mass, inertia : ndarray (n,), (n, 3, 3)
        m_j, kg; J_j, kg·m², body frames.

    Returns
    -------
    L_I : ndarray (3,)
        N·m·s, frame I.
    """
    L_I = np.zeros(3)
    C_BI = np.empty((3, 3))
    H_B = np.empty(3)
    for j in range(X.shape[1]):
        r_I, v_I, omega_B, h_B = X[R, j], X[V, j], X[OMEGA, j], X[H, j]
        L_I[0] += mass[j] * (r_I[1] * v_I[2] - r_I[2] * v_I[1])
        L_I[1] += mass[j] * (r_I[2] * v_I[0] - r_I[0] * v_I[2])
        L_I[2] += mass[j] * (r_I[0] * v_I[1] - r_I[1] * v_I[0])
        dcm_from_mrp1(X[SIGMA, j], C_BI)
        J = inertia[j]
        for i in range(3):
            H_B[i] = J[i, 0] * omega_B[0] + J[i, 1] * omega_B[1] + J[i, 2] * omega_B[2] + h_B[i]
        for i in range(3):
            L_I[i] += C_BI[0, i] * H_B[0] + C_BI[1, i] * H_B[1] + C_BI[2, i] * H_B[2]
    return L_I


@jit
def published_outputs_loop(X, c, u, L_I, P_I, f_I, tau_I):
    """The plant's published quantities at the state X (5, n, 3), in place.

    Parameters
    ----------
    X : ndarray (5, n, 3)
        State (module docstring).
    c, u : PlantConstants, Actuation
        The plant's parameters; the inputs whose cycle-averaged EM force and torque are published.
    L_I, P_I : ndarray (3,)
        Receive :func:`angular_momentum_loop` (N·m·s) and ``Σ m_j ṙ_j`` (kg·m/s), frame I.
    f_I, tau_I : ndarray (n, 3)
        Receive the cycle-averaged EM force (N) and torque (N·m), frame I.
    """
    L_I[:] = angular_momentum_loop(X, c.mass, c.inertia)
    P_I[:] = 0.0
    for j in range(X.shape[1]):
        for i in range(3):
            P_I[i] += c.mass[j] * X[V, j, i]
    n = X.shape[1]
    count = 2 * u.mu_sin_q.shape[0] + 3
    sets, weights = np.empty((count, n, 3)), np.empty(count)
    dipole_sets(0.0, AVERAGED, 0.0, u.mu_sin, u.mu_cos, u.mu_sin_q, u.mu_cos_q, u.mu_dc, sets, weights)
    pair_force_torque(X[R], sets, sets, weights, f_I, tau_I)
    if c.em_mode == NEAR_FIELD:
        for s in range(count):
            if weights[s] != 0.0:
                add_corrections(X[R], u.coil_dcm, sets[s], weights[s], u.coil_correction, f_I, tau_I)


# -- numpy front end -----------------------------------------------------------------------------
def derivative(t: float, X: np.ndarray, u: PlantInputs, p: PlantParams, ideal=None) -> np.ndarray:
    """Time derivative of the state at time t (paper eqs. 1, 3, 5), by :func:`rates`.

    The EM force and torque come from the dipole model of ``p.em_model``; the modelled external
    torques are the gravity gradient (``p.gravity_gradient``) and ``μ × B_e`` (``p.geomagnetic_field``).

    Parameters
    ----------
    t : float
        Time, s.
    X : ndarray (5, n, 3)
        State (module docstring).
    u, p : PlantInputs, PlantParams
        Dipoles (A·m², frame I) and wheel torques (N·m, body frames); the plant's parameters.
    ideal : (f_I, tau_I), optional
        (n, 3) each, N and N·m, frame I: applied instead of the dipole model (ideal actuation).

    Returns
    -------
    dX : ndarray (5, n, 3)
        ``dX/dt``, frames as X.
    """
    X = np.ascontiguousarray(X, dtype=float)
    B_I = p.orbit.earth_field(t) if p.geomagnetic_field else np.zeros(3)
    dX = np.empty_like(X)
    rates(float(t), X, p.constants, _actuation(u, p, ideal, X), B_I, dX)
    return dX


def propagate(t0: float, X: np.ndarray, u: PlantInputs, p: PlantParams, duration: float,
              max_step: float = IntegratorSettings.max_step,
              steps_per_ac_period: int = IntegratorSettings.steps_per_ac_period, ideal=None,
              mean: np.ndarray | None = None) -> np.ndarray:
    """Integrate from t0 over ``duration`` with classical RK4 in equal substeps, by :func:`rk4`.

    Substep i starts at ``t0 + i·h`` (no accumulated time). MRPs switch to the shadow set after
    each substep.

    Parameters
    ----------
    t0, duration, max_step : float
        Start time, duration and longest substep, s.
    X : ndarray (5, n, 3)
        State at t0 (module docstring); not modified.
    u, p : PlantInputs, PlantParams
        Inputs held over the step; the plant's parameters.
    steps_per_ac_period : int
        Substeps per AC period (instantaneous and near-field models).
    ideal : (f_I, tau_I), optional
        As in :func:`derivative`, held over the step.
    mean : ndarray (5, n, 3), optional
        Receives the state's mean over the step: the trapezoidal rule on the substeps' ends, exact
        for the AC harmonics below ``steps_per_ac_period`` when the step is a whole number of AC
        periods (σ_j its end value if it switched to the shadow set during the step).

    Returns
    -------
    X : ndarray (5, n, 3)
        State at ``t0 + duration``. Raises :class:`~orbit_plant.errors.SeparationError` if two
        satellites come closer than ``p.min_distance`` (or their coils overlap), and
        :class:`ModelInputError` if the state becomes non-finite.
    """
    N = substeps(duration, p, max_step, steps_per_ac_period)
    h = duration / N
    if p.geomagnetic_field:   # B_e at each substep's start, middle and end
        times = (t0 + np.arange(N) * h)[:, None] + np.array([0.0, 0.5 * h, h])
        B_stages = np.ascontiguousarray(p.orbit.earth_field(times))
    else:
        B_stages = np.zeros((N, 3, 3))
    X = np.array(X, dtype=float)
    X_mean = np.empty_like(X) if mean is None else mean
    status, j, k, d = rk4(float(t0), X, p.constants, _actuation(u, p, ideal, X), B_stages, h, X_mean)
    if status == TOO_CLOSE:
        raise SeparationError(int(j), int(k), float(d), p.min_distance)
    if status == COILS_OVERLAP:
        a_j, a_k = float(p.coil_radius[j]), float(p.coil_radius[k])
        raise SeparationError(int(j), int(k), float(d), a_j + a_k, (a_j, a_k))
    check_state(X)
    return X


def check_state(X: np.ndarray) -> None:
    """Raise :class:`ModelInputError` naming the first non-finite state element.

    Parameters
    ----------
    X : ndarray (5, n, 3)
        State (module docstring).
    """
    if np.isfinite(X).all():
        return
    for index, name in enumerate(("r", "v", "sigma", "omega", "h")):
        check_finite(name, X[index])


def angular_momentum(X: np.ndarray, p) -> np.ndarray:
    """``L = Σ_j [m_j r_j × ṙ_j + C^{I/B_j} (J_j ω_j + h_j)]`` (paper eq. 3-3), by :func:`angular_momentum_loop`.

    Parameters
    ----------
    X, p : ndarray (5, n, 3), PlantParams or ControllerParams
        State (module docstring); the formation's ``mass`` (n,), kg, and ``inertia`` (n, 3, 3), kg·m², body frames.

    Returns
    -------
    L_I : ndarray (3,)
        N·m·s, frame I.
    """
    return angular_momentum_loop(np.ascontiguousarray(X, dtype=float), np.ascontiguousarray(p.mass, dtype=float),
                                 np.ascontiguousarray(p.inertia, dtype=float))


def published_outputs(X: np.ndarray, u: PlantInputs, p: PlantParams, L: np.ndarray, P: np.ndarray,
                      f_em: np.ndarray, tau_em: np.ndarray) -> None:
    """The plant's published L, P and cycle-averaged EM force and torque of the inputs u at the
    state X, in place (one compiled call, :func:`published_outputs_loop`).

    Parameters
    ----------
    X : ndarray (5, n, 3)
        State (module docstring).
    u, p : PlantInputs, PlantParams
        The inputs, the plant's parameters.
    L, P : ndarray (3,)
        Receive the angular momentum (N·m·s) and the linear momentum (kg·m/s), frame I.
    f_em, tau_em : ndarray (n, 3)
        Receive the EM force (N) and torque (N·m), frame I.
    """
    X = np.ascontiguousarray(X, dtype=float)
    published_outputs_loop(X, p.constants, _actuation(u, p, None, X), L, P, f_em, tau_em)


def linear_momentum(X: np.ndarray, p: PlantParams) -> np.ndarray:
    """``P = Σ_j m_j ṙ_j``.

    Parameters
    ----------
    X, p : ndarray (5, n, 3), PlantParams
        State (module docstring); the plant's ``mass`` (n,), kg.

    Returns
    -------
    P_I : ndarray (3,)
        kg·m/s, frame I.
    """
    return (p.mass[:, None] * X[V]).sum(0)


def kinetic_energy(X: np.ndarray, p: PlantParams) -> float:
    """Translational plus body rotational kinetic energy ``Σ ½ m v² + ½ ωᵀ J ω``.

    The wheels' spin energy is not modelled (J excludes the spin inertia); it is constant while
    ḣ = 0, so this sum is conserved for a force- and torque-free formation with idle wheels.

    Parameters
    ----------
    X, p : ndarray (5, n, 3), PlantParams
        State (module docstring); the plant's ``mass`` (n,), kg, and ``inertia`` (n, 3, 3), kg·m², body frames.

    Returns
    -------
    float
        J.
    """
    v_I, omega_B = X[V], X[OMEGA]
    J_omega_B = np.einsum("jkl,jl->jk", p.inertia, omega_B)
    return float(0.5 * (p.mass * np.einsum("ji,ji->j", v_I, v_I)).sum()
                 + 0.5 * np.einsum("ji,ji->", omega_B, J_omega_B))
