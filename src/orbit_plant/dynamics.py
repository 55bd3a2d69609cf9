"""Equations of motion of n EMFF satellites with reaction wheels (paper eqs. 1, 3, 5).

State ``X`` is one array of shape (5, n, 3): ``X[0] = r_j`` (m, frame I), ``X[1] = ṙ_j`` (m/s, I),
``X[2] = σ_j`` (MRP of B_j relative to I), ``X[3] = ω_j`` (rad/s, body B_j, relative to I),
``X[4] = h_j`` (N·m·s, body B_j). ``h_j`` is the wheels' absolute spin momentum and the inertia
``J_j`` excludes the wheels' spin inertia (Schaub & Junkins convention); satellites
``rw_count + 1 .. n`` carry no wheels and keep ``h_j ≡ 0``.

    r̈_j = f_j / m_j + n² (3 ô ôᵀ − E) r_j
    σ̇_j = Z(σ_j) ω_j
    J_j ω̇_j = τ_j − ḣ_j − ω_j × (J_j ω_j + h_j) + τ_g,j + τ_m,j,    ḣ_j = u_h,j

with τ_j = C^{B_j/I} τ_j,I the EM torque in the body frame. In the near-field model the coils'
correction to the dipole law (:mod:`orbit_plant.coils`) is tabulated at the state each step starts
from and held over the step (``Actuation.coil_correction``). Inputs (held over a step): ``mu_sin``,
``mu_cos``, ``mu_dc`` (n, 3) A·m² frame I; ``hdot_cmd`` (n, 3) N·m body frames.

The compiled loops :func:`rates` and :func:`rk4` (one communication step) take the parameters as
one record, :class:`~orbit_plant.parameters.PlantConstants` (``PlantParams.constants``), and the
step's inputs as another, :class:`Actuation`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from modelbase.compiled import jit, record
from modelbase.errors import check_finite

from .attitude import dcm_from_mrp1, mrp_rate1
from .coils import add_corrections, corrections, overlapping_pair
from .electromagnetics import AVERAGED, NEAR_FIELD, closest_pair, dipole_sets, pair_force_torque
from .environment import gravity_gradient_torque1, magnetic_torque1, tidal_acceleration1
from .errors import SeparationError
from .parameters import IntegratorSettings, PlantParams, check_coils_apart, longest_substep

R, V, SIGMA, OMEGA, H = range(5)
OK, TOO_CLOSE, COILS_OVERLAP = 0, 1, 2   # status of rk4


@dataclass
class PlantInputs:
    """Actuator inputs held constant over one communication step."""

    mu_sin: np.ndarray    # (n, 3) A·m², frame I
    mu_cos: np.ndarray    # (n, 3) A·m², frame I
    mu_dc: np.ndarray     # (n, 3) A·m², frame I
    hdot_cmd: np.ndarray  # (n, 3) N·m, body frames

    @classmethod
    def zeros(cls, n: int) -> "PlantInputs":
        return cls(*(np.zeros((n, 3)) for _ in range(4)))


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


_last_tables: list = [None, None]   # [key, (C, D)] of the last coil tabulation


def _coil_tables(X: np.ndarray, coil_radius: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`~orbit_plant.coils.corrections` at the positions and attitudes of X, reused when they
    are those of the last call (a step's published outputs and the next step's start share a state)."""
    r, sigma = np.ascontiguousarray(X[0], dtype=float), np.ascontiguousarray(X[2], dtype=float)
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
    if ideal is None:
        zeros = np.zeros((p.n, 3))
        return Actuation(array(u.mu_sin), array(u.mu_cos), array(u.mu_dc), array(u.hdot_cmd), False, zeros, zeros,
                         C, D)
    return Actuation(array(u.mu_sin), array(u.mu_cos), array(u.mu_dc), array(u.hdot_cmd), True, array(ideal[0]),
                     array(ideal[1]), C, D)


# -- compiled loops ------------------------------------------------------------------------------
@jit
def rates(t, X, c, u, B_I, dX):
    """Time derivative dX (5, n, 3) of X = (r, ṙ, σ, ω, h) at t (paper eqs. 1, 3, 5; module docstring).

    ``c`` the plant's :class:`~orbit_plant.parameters.PlantConstants`, ``u`` the step's
    :class:`Actuation`; ``B_I`` (3,) the geomagnetic field at t, T, frame I, used if
    ``c.geomagnetic``.
    """
    n = X.shape[1]
    f = np.empty((n, 3))
    tau = np.empty((n, 3))
    sets = np.empty((3, n, 3))
    weights = np.empty(3)
    if u.ideal:
        f[:] = u.f_ideal
        tau[:] = u.tau_ideal
        mu_now = u.mu_dc
    else:
        mu_now = dipole_sets(t, c.em_mode, c.omega_f, u.mu_sin, u.mu_cos, u.mu_dc, sets, weights)
        pair_force_torque(X[0], sets, sets, weights, f, tau)
        if c.em_mode == NEAR_FIELD:
            add_corrections(X[0], u.coil_dcm, mu_now, 1.0, u.coil_correction, f, tau)
    mass, inertia, mean_motion = c.mass, c.inertia, c.mean_motion
    a = mean_motion * t + c.phase0
    o = np.empty(3)
    o[0], o[1], o[2] = math.cos(a), math.sin(a), 0.0
    C = np.empty((3, 3))
    v3 = np.empty(3)
    tq = np.empty(3)
    o_B = np.empty(3)
    for j in range(n):
        r, v, s, w, h = X[0, j], X[1, j], X[2, j], X[3, j], X[4, j]
        dcm_from_mrp1(s, C)
        for i in range(3):
            dX[0, j, i] = v[i]
            dX[1, j, i] = f[j, i] / mass[j]
        if c.gravity_gradient:
            tidal_acceleration1(r, o, mean_motion, v3)
            for i in range(3):
                dX[1, j, i] += v3[i]
        mrp_rate1(s, w, dX[2, j])
        J = inertia[j]
        for i in range(3):   # τ_B − ḣ − ω × (J ω + h)
            dX[4, j, i] = u.hdot[j, i] * c.wheels[j]
            v3[i] = J[i, 0] * w[0] + J[i, 1] * w[1] + J[i, 2] * w[2] + h[i]
        for i in range(3):
            tq[i] = C[i, 0] * tau[j, 0] + C[i, 1] * tau[j, 1] + C[i, 2] * tau[j, 2] - dX[4, j, i]
        tq[0] -= w[1] * v3[2] - w[2] * v3[1]
        tq[1] -= w[2] * v3[0] - w[0] * v3[2]
        tq[2] -= w[0] * v3[1] - w[1] * v3[0]
        if c.gravity_gradient:
            for i in range(3):
                o_B[i] = C[i, 0] * o[0] + C[i, 1] * o[1] + C[i, 2] * o[2]
            gravity_gradient_torque1(o_B, J, mean_motion, v3)
            for i in range(3):
                tq[i] += v3[i]
        if c.geomagnetic:   # C (μ × B_e)
            magnetic_torque1(mu_now[j], B_I, v3)
            for i in range(3):
                tq[i] += C[i, 0] * v3[0] + C[i, 1] * v3[1] + C[i, 2] * v3[2]
        Ji = c.inertia_inv[j]
        for i in range(3):
            dX[3, j, i] = Ji[i, 0] * tq[0] + Ji[i, 1] * tq[1] + Ji[i, 2] * tq[2]


@jit
def _stage(out, X, a, k):
    """out = X + a·k over all elements."""
    o, x, d = out.reshape(-1), X.reshape(-1), k.reshape(-1)
    for i in range(o.shape[0]):
        o[i] = x[i] + a * d[i]


@jit
def rk4(t0, X, c, u, B_stages, h, X_mean):
    """Classical RK4 of :func:`rates` in ``B_stages.shape[0]`` equal substeps h from t0, in place on X.

    Substep i starts at ``t0 + i·h``; ``B_stages[i]`` holds B_e at its start, middle and end (T,
    frame I). MRPs switch to the shadow set after each substep. ``X_mean`` receives the state's
    mean over the substeps (trapezoidal rule on their ends; σ_j its end value if it switched sets).
    Returns (OK, 0, 0, 0.0), or (TOO_CLOSE, j, k, distance) after the first substep that brings a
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
        t = t0 + i * h
        rates(t, X, c, u, B_stages[i, 0], k1)
        _stage(Y, X, 0.5 * h, k1)
        rates(t + 0.5 * h, Y, c, u, B_stages[i, 1], k2)
        _stage(Y, X, 0.5 * h, k2)
        rates(t + 0.5 * h, Y, c, u, B_stages[i, 1], k3)
        _stage(Y, X, h, k3)
        rates(t + h, Y, c, u, B_stages[i, 2], k4)
        for e in range(x.shape[0]):
            x[e] += (h / 6.0) * (d1[e] + 2.0 * d2[e] + 2.0 * d3[e] + d4[e])
        for j in range(X.shape[1]):
            s = X[2, j]
            s2 = s[0] * s[0] + s[1] * s[1] + s[2] * s[2]
            if s2 > 1.0:
                switched[j] = True
                for m in range(3):
                    s[m] = -s[m] / s2
        weight = 0.5 if i == N - 1 else 1.0
        for e in range(x.shape[0]):
            xm[e] += weight * x[e]
        dist, j, k = closest_pair(X[0])
        if dist < c.min_distance:
            return TOO_CLOSE, j, k, dist
        if c.em_mode == NEAR_FIELD:
            dist, j, k = overlapping_pair(X[0], c.coil_radius)
            if dist >= 0.0:
                return COILS_OVERLAP, j, k, dist
    for e in range(x.shape[0]):
        xm[e] /= N
    for j in range(X.shape[1]):
        if switched[j]:
            for m in range(3):
                X_mean[2, j, m] = X[2, j, m]
    return OK, 0, 0, 0.0


@jit
def _angular_momentum(X, mass, inertia):
    """``L = Σ_j [m_j r_j × ṙ_j + C^{I/B_j} (J_j ω_j + h_j)]`` (paper eq. 3-3), frame I."""
    L = np.zeros(3)
    C = np.empty((3, 3))
    b = np.empty(3)
    for j in range(X.shape[1]):
        r, v, w, h = X[0, j], X[1, j], X[3, j], X[4, j]
        L[0] += mass[j] * (r[1] * v[2] - r[2] * v[1])
        L[1] += mass[j] * (r[2] * v[0] - r[0] * v[2])
        L[2] += mass[j] * (r[0] * v[1] - r[1] * v[0])
        dcm_from_mrp1(X[2, j], C)
        J = inertia[j]
        for i in range(3):
            b[i] = J[i, 0] * w[0] + J[i, 1] * w[1] + J[i, 2] * w[2] + h[i]
        for i in range(3):
            L[i] += C[0, i] * b[0] + C[1, i] * b[1] + C[2, i] * b[2]
    return L


@jit
def _plant_outputs(X, c, u, L, P, f, tau):
    """The plant's published quantities, in place: L (:func:`_angular_momentum`), P = Σ m_j ṙ_j and
    the cycle-averaged EM force and torque f, tau (n, 3), frame I."""
    L[:] = _angular_momentum(X, c.mass, c.inertia)
    P[:] = 0.0
    for j in range(X.shape[1]):
        for i in range(3):
            P[i] += c.mass[j] * X[1, j, i]
    n = X.shape[1]
    sets = np.empty((3, n, 3))
    weights = np.empty(3)
    dipole_sets(0.0, AVERAGED, 0.0, u.mu_sin, u.mu_cos, u.mu_dc, sets, weights)
    pair_force_torque(X[0], sets, sets, weights, f, tau)
    if c.em_mode == NEAR_FIELD:
        for s in range(3):
            if weights[s] != 0.0:
                add_corrections(X[0], u.coil_dcm, sets[s], weights[s], u.coil_correction, f, tau)


# -- numpy front end -----------------------------------------------------------------------------
def derivative(t: float, X: np.ndarray, u: PlantInputs, p: PlantParams, ideal=None) -> np.ndarray:
    """Time derivative of the state X (5, n, 3) at time t (paper eqs. 1, 3, 5).

    The EM force and torque come from the dipole model of ``p.em_model``; ``ideal = (f_I, tau_I)``
    (n, 3) each, N and N·m, frame I, applies those instead (ideal actuation). The modelled external
    torques are the gravity gradient (``p.gravity_gradient``) and ``μ × B_e`` (``p.geomagnetic_field``).
    """
    X = np.ascontiguousarray(X, dtype=float)
    B_I = p.orbit.earth_field(t) if p.geomagnetic_field else np.zeros(3)
    dX = np.empty_like(X)
    rates(float(t), X, p.constants, _actuation(u, p, ideal, X), B_I, dX)
    return dX


def substeps(duration: float, p: PlantParams, max_step: float, steps_per_ac_period: int) -> int:
    """Number of equal RK4 substeps for a communication step; instantaneous mode resolves 2π/ω_f."""
    return max(1, int(np.ceil(duration / longest_substep(p, max_step, steps_per_ac_period) - 1e-9)))


def propagate(t0: float, X: np.ndarray, u: PlantInputs, p: PlantParams, duration: float,
              max_step: float = IntegratorSettings.max_step,
              steps_per_ac_period: int = IntegratorSettings.steps_per_ac_period, ideal=None,
              mean: np.ndarray | None = None) -> np.ndarray:
    """Integrate from t0 over ``duration`` with classical RK4 in equal substeps ≤ ``max_step``.

    ``ideal`` as in :func:`derivative`, held over the step. Substep i starts at ``t0 + i·h`` (no
    accumulated time). MRPs switch to the shadow set after each substep. ``mean`` (5, n, 3), if
    given, receives the state's mean over the step: the trapezoidal rule on the substeps' ends,
    exact for the AC harmonics below ``steps_per_ac_period`` when the step is a whole number of AC
    periods (σ_j its end value if it switched to the shadow set during the step). Raises
    :class:`~orbit_plant.errors.SeparationError` if two satellites come closer than
    ``p.min_distance``, and :class:`ModelInputError` if the state becomes non-finite.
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
    """Raise :class:`ModelInputError` naming the first non-finite state element."""
    if np.isfinite(X).all():
        return
    for index, name in enumerate(("r", "v", "sigma", "omega", "h")):
        check_finite(name, X[index])


def angular_momentum(X: np.ndarray, p) -> np.ndarray:
    """``L = Σ_j [m_j r_j × ṙ_j + C^{I/B_j} (J_j ω_j + h_j)]`` (paper eq. 3-3), N·m·s, frame I.

    ``p`` has the formation's ``mass`` (n,) and ``inertia`` (n, 3, 3) (plant or controller parameters).
    """
    return _angular_momentum(np.ascontiguousarray(X, dtype=float), np.ascontiguousarray(p.mass, dtype=float),
                             np.ascontiguousarray(p.inertia, dtype=float))


def published_outputs(X: np.ndarray, u: PlantInputs, p: PlantParams, L: np.ndarray, P: np.ndarray,
                      f_em: np.ndarray, tau_em: np.ndarray) -> None:
    """In place: L (:func:`angular_momentum`), P (:func:`linear_momentum`) and the cycle-averaged
    EM force and torque (n, 3) of the inputs u at the state X, frame I (one compiled call)."""
    X = np.ascontiguousarray(X, dtype=float)
    _plant_outputs(X, p.constants, _actuation(u, p, None, X), L, P, f_em, tau_em)


def linear_momentum(X: np.ndarray, p: PlantParams) -> np.ndarray:
    """``P = Σ_j m_j ṙ_j`` (kg·m/s, frame I)."""
    return (p.mass[:, None] * X[V]).sum(0)


def kinetic_energy(X: np.ndarray, p: PlantParams) -> float:
    """Translational plus body rotational kinetic energy ``Σ ½ m v² + ½ ωᵀ J ω`` (J).

    The wheels' spin energy is not modelled (J excludes the spin inertia); it is constant while
    ḣ = 0, so this sum is conserved for a force- and torque-free formation with idle wheels.
    """
    v, omega = X[V], X[OMEGA]
    Jw = np.einsum("jkl,jl->jk", p.inertia, omega)
    return float(0.5 * (p.mass * np.einsum("ji,ji->j", v, v)).sum() + 0.5 * np.einsum("ji,ji->", omega, Jw))
