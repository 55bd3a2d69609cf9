"""The null-space kinematics controller (paper Sec. IV, Theorems 1–2; docs/model.md).

Sizes: n satellites, m wheel-carrying satellites (1..m), N = 6n + 3m − 3, K = N − 3.

    ζ   = [ṙ_2 … ṙ_n, ω_1 … ω_n, ξ_1 … ξ_m],   ξ_j = h_j − (1/m) C^{B_j/I} L
    A   = [m_2 r̃_21 … m_n r̃_n1, C^{I/B_1} J_1 … C^{I/B_n} J_n, C^{I/B_1} … C^{I/B_m}]   (A ζ = 0)
    S   = [E_K ; −C^{B_m/I} A_s]                  (null space of A, A_s = first K columns)
    u_c = [B]⁻¹ [M] S (Sᵀ[M]S)⁻¹ (−K1 δq_s − K2 δv − Sᵀ u_d)   (targets fixed in I)

``u_c = [f_c,2 … f_c,n (frame I), τ_c,1 … τ_c,n (body), ḣ_1 … ḣ_m (body)]`` and
``f_c,1 = −Σ_{j≥2} f_c,j``. The commanded EM forces and torques conserve L (Theorem 1):
``Σ_j (r_j × f_c,j + C^{I/B_j} τ_c,j) = 0``, so the dipole allocator can realise them.

The compiled law :func:`null_space_law` never forms A, S or [M]: [M] = blkdiag(W, E_3) with W the
block-diagonal first K rows (m_j E, J_j, E) and C^{B_m/I} orthogonal, so Sᵀ[M]S = W + A_sᵀA_s, and
with ``z = (E_3 + A_s W⁻¹ A_sᵀ)⁻¹ A_s W⁻¹ w`` (Woodbury; E_3 + A_s W⁻¹ A_sᵀ ≥ E_3)

    [M] S (Sᵀ[M]S)⁻¹ w = [w − A_sᵀ z ; −C^{B_m/I} z],
    A_s W⁻¹ A_sᵀ = Σ_{j≥2} m_j (|r_j1|² E − r_j1 r_j1ᵀ) + Σ_j C^{I/B_j} J_jᵀ C^{B_j/I} + (m − 1) E,

one 3 × 3 solve and O(n) work; A_s W⁻¹ = [r̃_21 … r̃_n1, C^{I/B_1} … C^{I/B_n}, C^{I/B_1} … C^{I/B_m−1}].
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np

from modelbase.compiled import jit, record
from modelbase.declared import N, declared_as, group, parameter
from modelbase.errors import ModelInputError, check_finite
from orbit_plant.attitude import cross1, dcm_from_mrp1, mrp_error1
from orbit_plant.dynamics import H, OMEGA, R, SIGMA, V, angular_momentum_loop
from orbit_plant.environment import Orbit, gravity_gradient_torque1, radial_unit1, tidal_acceleration1
from orbit_plant.formation import default_positions
from orbit_plant.parameters import PlantParams, validate_formation, validate_orbit

PAPER_GAINS = {"k1_position": 150.0, "k1_attitude": 620.0, "k2_velocity": 130.0, "k2_rate": 530.0, "k2_wheel": 0.01}
"""The paper's gains of the null-space law (Sec. V), the defaults of :class:`Gains`."""


@dataclass(frozen=True, kw_only=True)
class Gains:
    """Diagonal gains of K1 = blkdiag(k1_position E, k1_attitude E, 0) and
    K2 = blkdiag(k2_velocity E, k2_rate E, k2_wheel E)."""

    k1_position: float = parameter(PAPER_GAINS["k1_position"], "N/m",
                                   "K1 gain on the position errors r_j - r_jd (frame I), j >= 2")
    k1_attitude: float = parameter(PAPER_GAINS["k1_attitude"], "N.m",
                                   "K1 gain on the attitude errors (MRP of B_j relative to its target D_j)")
    k2_velocity: float = parameter(PAPER_GAINS["k2_velocity"], "N.s/m", "K2 gain on the velocities (frame I), j >= 2")
    k2_rate: float = parameter(PAPER_GAINS["k2_rate"], "N.m.s", "K2 gain on the body rates omega_j (body frame B_j)")
    k2_wheel: float = parameter(PAPER_GAINS["k2_wheel"], "1/s",
                                "K2 gain on the wheel-momentum errors xi_j - xi_jd (body frame B_j), j < rw_count")

    def validate(self) -> None:
        """Raise :class:`ModelInputError` for a negative or non-finite gain."""
        validate_gains(self)


def validate_gains(gains) -> None:
    """Raise :class:`ModelInputError` unless every field of the gains record is finite and non-negative.

    Parameters
    ----------
    gains : Gains or ConventionalGains
        The gains (their units as declared).
    """
    for name, value in vars(gains).items():
        if not (np.isfinite(value) and value >= 0.0):
            raise ModelInputError(f"{name} = {value!r} must be finite and non-negative")


@record
class ControllerConstants(NamedTuple):
    """:class:`ControllerParams` as the compiled laws take them (one numba record)."""

    mass: np.ndarray          # (n,) kg
    inertia: np.ndarray       # (n, 3, 3) kg·m², body frames
    rw_count: int             # m: satellites 1..m carry wheels
    r_d: np.ndarray           # (n, 3) m, target positions, frame I
    sigma_d: np.ndarray       # (n, 3) target MRPs relative to I
    L_d: np.ndarray           # (3,) N·m·s, target system angular momentum, frame I
    k1: np.ndarray            # (K,) diagonal of K1
    k2: np.ndarray            # (K,) diagonal of K2
    gravity_gradient: bool    # feed the tidal force and the gravity-gradient torque forward
    mean_motion: float        # n, rad/s
    phase0: float             # angle of ô from I's x axis at t = 0, rad


@dataclass(frozen=True, kw_only=True)
class ControllerParams:
    """What the controller knows of the formation (SI units; targets fixed in frame I)."""

    mass: np.ndarray = declared_as(PlantParams, "mass")
    inertia: np.ndarray = declared_as(PlantParams, "inertia")
    rw_count: int = declared_as(PlantParams, "rw_count")
    orbit: Orbit = declared_as(PlantParams, "orbit")
    r_d: np.ndarray = parameter(unit="m", description="target position of satellite {j}, {axis}, frame I "
                                "(targets' centre of mass at the origin)", shape=(N, 3), default_for=default_positions)
    sigma_d: np.ndarray = parameter(unit="1", description="target MRP of satellite {j} relative to I, {axis}",
                                    shape=(N, 3), default_for=lambda n: np.zeros((n, 3)))
    gravity_gradient: bool = parameter(True, None, "use the gravity-gradient force and torque in the commands "
                                                   "(the null-space law feeds both forward, the conventional law "
                                                   "cancels the force)")
    L_d: np.ndarray = parameter(default_factory=lambda: np.zeros(3), unit="N.m.s",
                                description="target system angular momentum, {axis}, frame I", shape=(3,))
    gains: Gains = group(Gains, "gains of the null-space law")

    @property
    def n(self) -> int:
        return int(self.mass.shape[0])

    @cached_property
    def constants(self) -> ControllerConstants:
        """These parameters as one record for the compiled laws, built once."""
        n, m, g = self.n, self.rw_count, self.gains
        k1 = np.concatenate((np.full(3 * n - 3, g.k1_position), np.full(3 * n, g.k1_attitude), np.zeros(3 * m - 3)))
        k2 = np.concatenate((np.full(3 * n - 3, g.k2_velocity), np.full(3 * n, g.k2_rate),
                             np.full(3 * m - 3, g.k2_wheel)))
        return ControllerConstants(
            mass=np.ascontiguousarray(self.mass, dtype=float), inertia=np.ascontiguousarray(self.inertia, dtype=float),
            rw_count=int(m), r_d=np.ascontiguousarray(self.r_d, dtype=float),
            sigma_d=np.ascontiguousarray(self.sigma_d, dtype=float), L_d=np.ascontiguousarray(self.L_d, dtype=float),
            k1=k1, k2=k2, gravity_gradient=bool(self.gravity_gradient),
            mean_motion=float(self.orbit.mean_motion), phase0=float(self.orbit.phase0))

    def validate(self) -> None:
        n = self.n
        validate_formation(self.mass, self.inertia, self.rw_count)
        validate_orbit(self.orbit)
        if self.r_d.shape != (n, 3) or self.sigma_d.shape != (n, 3):
            raise ModelInputError(f"inconsistent counts: r_d {self.r_d.shape}, sigma_d {self.sigma_d.shape} "
                                  f"for n = {n}")
        for name in ("r_d", "sigma_d", "L_d"):
            check_finite(name, getattr(self, name))
        com = self.mass @ self.r_d / self.mass.sum()
        if np.linalg.norm(com) > 1e-6 * max(1.0, np.abs(self.r_d).max()):
            raise ModelInputError(f"the targets r_d have their centre of mass at {com} m; it must be the "
                                  f"origin of frame I (EM forces are internal)")
        self.gains.validate()


@dataclass
class ControlOutput:
    f_cmd: np.ndarray       # (n, 3) N, frame I, all n satellites
    tau_cmd: np.ndarray     # (n, 3) N·m, frame I
    hdot_cmd: np.ndarray    # (n, 3) N·m, body frames (zero for j > m)


# -- compiled law --------------------------------------------------------------------------------
@jit
def null_space_law(t, r_I, v_I, sigma_BI, omega_B, h_B, c, tau_ext_I, f_cmd_I, tau_cmd_I, hdot_cmd_B):
    """The null-space law at time t (module docstring), in place. Never raises: a non-finite or
    overflowing state gives non-finite commands (callers check).

    Parameters
    ----------
    t : float
        Time, s.
    r_I, v_I, sigma_BI, omega_B, h_B : ndarray (n, 3)
        The state as in :mod:`orbit_plant.dynamics`: m and m/s (frame I), MRPs of B_j relative to I,
        rad/s and N·m·s (body frames B_j).
    c : ControllerConstants
        The controller's parameters.
    tau_ext_I : ndarray (n, 3)
        Known external torques besides τ_g (the chief's magnetorquer torque μdc × B_e, else zeros),
        N·m, frame I; fed into u_d and L̇ like τ_g.
    f_cmd_I, tau_cmd_I, hdot_cmd_B : ndarray (n, 3)
        Receive the commanded EM forces (N, frame I) and torques (N·m, frame I) and the wheel
        torques (N·m, body frames, zero for j > m).
    """
    n = r_I.shape[0]
    C_BI = np.empty((n, 3, 3))               # C^{B_j/I}
    for j in range(n):
        dcm_from_mrp1(sigma_BI[j], C_BI[j])
    X = np.empty((5, n, 3))
    X[R], X[V], X[SIGMA], X[OMEGA], X[H] = r_I, v_I, sigma_BI, omega_B, h_B
    L_I = angular_momentum_loop(X, c.mass, c.inertia)
    f_g_I, tau_known_B = np.zeros((n, 3)), np.zeros((n, 3))
    L_dot_I = _known_inputs(t, r_I, C_BI, c, tau_ext_I, f_g_I, tau_known_B)
    r_j1_I = np.empty((n, 3))                # r_j1 = r_j − r_1 (row 0 unused)
    for j in range(1, n):
        for i in range(3):
            r_j1_I[j, i] = r_I[j, i] - r_I[0, i]
    w = _feedback(r_I, v_I, sigma_BI, omega_B, h_B, c, C_BI, r_j1_I, L_I, L_dot_I, f_g_I, tau_known_B)
    z_I = _woodbury(c, C_BI, r_j1_I, w)
    _commands(c, C_BI, r_j1_I, w, z_I, f_cmd_I, tau_cmd_I, hdot_cmd_B)


@jit
def _known_inputs(t, r_I, C_BI, c, tau_ext_I, f_g_I, tau_known_B):
    """The known external inputs into f_g_I (n, 3), N, frame I (the tidal force, paper eq. 1) and
    tau_known_B (n, 3), N·m, body frames (τ_g and C^{B_j/I} tau_ext_I); returns L̇ (3,), N·m, frame I."""
    mass, inertia = c.mass, c.inertia
    n = r_I.shape[0]
    o_I, o_B, a_g_I = np.empty(3), np.empty(3), np.empty(3)
    if c.gravity_gradient:
        radial_unit1(t, c.mean_motion, c.phase0, o_I)
        for j in range(n):
            tidal_acceleration1(r_I[j], o_I, c.mean_motion, a_g_I)
            for i in range(3):
                f_g_I[j, i] = mass[j] * a_g_I[i]
                o_B[i] = C_BI[j, i, 0] * o_I[0] + C_BI[j, i, 1] * o_I[1] + C_BI[j, i, 2] * o_I[2]
            gravity_gradient_torque1(o_B, inertia[j], c.mean_motion, tau_known_B[j])
    L_dot_I = np.zeros(3)
    r_x_f_I = np.empty(3)
    for j in range(n):
        for i in range(3):
            tau_known_B[j, i] += C_BI[j, i, 0] * tau_ext_I[j, 0] + C_BI[j, i, 1] * tau_ext_I[j, 1] \
                + C_BI[j, i, 2] * tau_ext_I[j, 2]
        cross1(r_I[j], f_g_I[j], r_x_f_I)
        for i in range(3):
            L_dot_I[i] += r_x_f_I[i]
    for j in range(n):
        for i in range(3):
            L_dot_I[i] += C_BI[j, 0, i] * tau_known_B[j, 0] + C_BI[j, 1, i] * tau_known_B[j, 1] \
                + C_BI[j, 2, i] * tau_known_B[j, 2]
    return L_dot_I


@jit
def _wheel_errors(omega_B, h_B, C_BI, L_I, L_dot_I, c, wheel_d_B, dv):
    """u_d of the wheels into wheel_d_B (m, 3), ``−(C^{B_j/I} L̇ − ω_j × C^{B_j/I} L) / m``, N·m, body
    frames, and their errors ``ξ_j − ξ_jd`` (j < m, N·m·s, body frames) into the wheel rows of dv."""
    m, wh = c.rw_count, 6 * omega_B.shape[0] - 3
    L_B, w_x_L_B = np.empty(3), np.empty(3)
    for j in range(m):
        C_j = C_BI[j]
        for i in range(3):
            L_B[i] = C_j[i, 0] * L_I[0] + C_j[i, 1] * L_I[1] + C_j[i, 2] * L_I[2]
        cross1(omega_B[j], L_B, w_x_L_B)
        for i in range(3):
            wheel_d_B[j, i] = -(C_j[i, 0] * L_dot_I[0] + C_j[i, 1] * L_dot_I[1] + C_j[i, 2] * L_dot_I[2]
                                - w_x_L_B[i]) / m
            if j < m - 1:                    # ξ_j − ξ_jd = h_j − (C L)/m + (C L_d)/m
                L_d_B = C_j[i, 0] * c.L_d[0] + C_j[i, 1] * c.L_d[1] + C_j[i, 2] * c.L_d[2]
                dv[wh + 3 * j + i] = (h_B[j, i] - L_B[i] / m) - (-L_d_B / m)


@jit
def _feedback(r_I, v_I, sigma_BI, omega_B, h_B, c, C_BI, r_j1_I, L_I, L_dot_I, f_g_I, tau_known_B):
    """``w = −K1 δq − K2 δv − Sᵀ u_d`` (K,), with ``Sᵀ u_d = u_d,s − A_sᵀ q`` and
    ``q = C^{I/B_m} u_d,m`` (frame I); rows as ζ (module docstring)."""
    mass, inertia = c.mass, c.inertia
    n, m = r_I.shape[0], c.rw_count
    a, wh = 3 * (n - 1), 6 * n - 3           # first attitude and wheel rows of ζ
    K = 6 * n + 3 * m - 6
    dq, dv, ud = np.zeros(K), np.empty(K), np.empty(K)   # ud: Sᵀ u_d
    wheel_d_B = np.empty((m, 3))
    _wheel_errors(omega_B, h_B, C_BI, L_I, L_dot_I, c, wheel_d_B, dv)
    C_m = C_BI[m - 1]
    q_I = np.empty(3)
    for i in range(3):
        q_I[i] = C_m[0, i] * wheel_d_B[m - 1, 0] + C_m[1, i] * wheel_d_B[m - 1, 1] + C_m[2, i] * wheel_d_B[m - 1, 2]
    r_x_q_I = np.empty(3)
    for j in range(1, n):
        cross1(r_j1_I[j], q_I, r_x_q_I)      # (A_sᵀ q)_j = −m_j r_j1 × q
        for i in range(3):
            k = 3 * (j - 1) + i
            dq[k] = r_I[j, i] - c.r_d[j, i]
            dv[k] = v_I[j, i]
            ud[k] = f_g_I[j, i] + mass[j] * r_x_q_I[i]
    sigma_BD, q_B = np.empty(3), np.empty(3)
    for j in range(n):
        J, C_j = inertia[j], C_BI[j]
        mrp_error1(sigma_BI[j], c.sigma_d[j], sigma_BD)
        for i in range(3):
            q_B[i] = C_j[i, 0] * q_I[0] + C_j[i, 1] * q_I[1] + C_j[i, 2] * q_I[2]
        for i in range(3):                   # (A_sᵀ q)_j = J_jᵀ C^{B_j/I} q
            k = a + 3 * j + i
            dq[k] = sigma_BD[i]
            dv[k] = omega_B[j, i]
            ud[k] = tau_known_B[j, i] - (J[0, i] * q_B[0] + J[1, i] * q_B[1] + J[2, i] * q_B[2])
    for j in range(m - 1):
        C_j = C_BI[j]
        for i in range(3):
            ud[wh + 3 * j + i] = wheel_d_B[j, i] - (C_j[i, 0] * q_I[0] + C_j[i, 1] * q_I[1] + C_j[i, 2] * q_I[2])
    w = np.empty(K)
    for k in range(K):
        w[k] = -c.k1[k] * dq[k] - c.k2[k] * dv[k] - ud[k]
    return w


@jit
def _woodbury(c, C_BI, r_j1_I, w):
    """``z = G⁻¹ y`` (3,), frame I, with ``y = A_s W⁻¹ w`` and ``G = E + A_s W⁻¹ A_sᵀ`` (module
    docstring)."""
    mass, inertia = c.mass, c.inertia
    n, m = C_BI.shape[0], c.rw_count
    a, wh = 3 * (n - 1), 6 * n - 3
    y, G = np.zeros(3), np.zeros((3, 3))
    r_x_w_I = np.empty(3)
    for j in range(1, n):
        cross1(r_j1_I[j], w[3 * (j - 1):3 * j], r_x_w_I)
        d2 = r_j1_I[j, 0] * r_j1_I[j, 0] + r_j1_I[j, 1] * r_j1_I[j, 1] + r_j1_I[j, 2] * r_j1_I[j, 2]
        for i in range(3):
            y[i] += r_x_w_I[i]
            G[i, i] += mass[j] * d2
            for k in range(3):
                G[i, k] -= mass[j] * r_j1_I[j, i] * r_j1_I[j, k]
    JtC = np.empty(3)                        # row p of J_jᵀ C^{B_j/I}
    for j in range(n):
        J, C_j = inertia[j], C_BI[j]
        for i in range(3):
            y[i] += C_j[0, i] * w[a + 3 * j] + C_j[1, i] * w[a + 3 * j + 1] + C_j[2, i] * w[a + 3 * j + 2]
        for p in range(3):                   # G += Cᵀ (Jᵀ C)
            for k in range(3):
                JtC[k] = J[0, p] * C_j[0, k] + J[1, p] * C_j[1, k] + J[2, p] * C_j[2, k]
            for i in range(3):
                for k in range(3):
                    G[i, k] += C_j[p, i] * JtC[k]
    for j in range(m - 1):
        C_j = C_BI[j]
        for i in range(3):
            y[i] += C_j[0, i] * w[wh + 3 * j] + C_j[1, i] * w[wh + 3 * j + 1] + C_j[2, i] * w[wh + 3 * j + 2]
    for i in range(3):
        G[i, i] += m                         # E + (m − 1) E of the wheels
    z_I = np.empty(3)
    _solve3_spd(G, y, z_I)
    return z_I


@jit
def _commands(c, C_BI, r_j1_I, w, z_I, f_cmd_I, tau_cmd_I, hdot_cmd_B):
    """``[w − A_sᵀ z ; −C^{B_m/I} z]``, then [B]⁻¹ (the wheel torques added to the attitude rows
    j ≤ m): the commands into f_cmd_I, tau_cmd_I (frame I) and hdot_cmd_B (body frames), (n, 3)."""
    mass, inertia = c.mass, c.inertia
    n, m = C_BI.shape[0], c.rw_count
    a, wh = 3 * (n - 1), 6 * n - 3
    f_cmd_I[0, 0] = f_cmd_I[0, 1] = f_cmd_I[0, 2] = 0.0
    r_x_z_I = np.empty(3)
    for j in range(1, n):
        cross1(r_j1_I[j], z_I, r_x_z_I)
        for i in range(3):
            f_cmd_I[j, i] = w[3 * (j - 1) + i] + mass[j] * r_x_z_I[i]
            f_cmd_I[0, i] -= f_cmd_I[j, i]
    z_B, tau_B = np.empty(3), np.empty(3)
    for j in range(n):
        J, C_j = inertia[j], C_BI[j]
        for i in range(3):
            hdot_cmd_B[j, i] = 0.0
        if j < m:
            for i in range(3):
                Cz = C_j[i, 0] * z_I[0] + C_j[i, 1] * z_I[1] + C_j[i, 2] * z_I[2]
                hdot_cmd_B[j, i] = -Cz if j == m - 1 else w[wh + 3 * j + i] - Cz
        for p in range(3):
            z_B[p] = C_j[p, 0] * z_I[0] + C_j[p, 1] * z_I[1] + C_j[p, 2] * z_I[2]
        for i in range(3):
            tau_B[i] = w[a + 3 * j + i] - (J[0, i] * z_B[0] + J[1, i] * z_B[1] + J[2, i] * z_B[2]) + hdot_cmd_B[j, i]
        for i in range(3):
            tau_cmd_I[j, i] = C_j[0, i] * tau_B[0] + C_j[1, i] * tau_B[1] + C_j[2, i] * tau_B[2]


@jit
def _solve3_spd(G, y, z):
    """z = G⁻¹ y for a symmetric positive definite 3 × 3 G (Cholesky, lower triangle of G). A G that
    is not (numerically) positive definite gives non-finite z, never an exception."""
    l00 = np.sqrt(G[0, 0])
    l10 = G[1, 0] / l00
    l20 = G[2, 0] / l00
    l11 = np.sqrt(G[1, 1] - l10 * l10)
    l21 = (G[2, 1] - l20 * l10) / l11
    l22 = np.sqrt(G[2, 2] - l20 * l20 - l21 * l21)
    x0 = y[0] / l00
    x1 = (y[1] - l10 * x0) / l11
    x2 = (y[2] - l20 * x0 - l21 * x1) / l22
    z[2] = x2 / l22
    z[1] = (x1 - l21 * z[2]) / l11
    z[0] = (x0 - l10 * z[1] - l20 * z[2]) / l00


# -- numpy front end -----------------------------------------------------------------------------
def state_arrays(n: int, *arrays) -> tuple[np.ndarray, ...]:
    """The arrays as C-contiguous float64, for the compiled laws.

    Parameters
    ----------
    n : int
        Number of satellites.
    *arrays : array_like (n, 3)
        State or input arrays (any units and frames).

    Returns
    -------
    tuple of ndarray (n, 3)
        Raises :class:`ModelInputError` for another shape.
    """
    out = tuple(np.ascontiguousarray(x, dtype=float) for x in arrays)
    for x in out:
        if x.shape != (n, 3):
            raise ModelInputError(f"a state or input array has shape {x.shape}, expected ({n}, 3)")
    return out


def control(t: float, r: np.ndarray, v: np.ndarray, sigma: np.ndarray, omega: np.ndarray, h: np.ndarray,
            p: ControllerParams, tau_ext_I: np.ndarray | None = None) -> ControlOutput:
    """The null-space law at time t by :func:`null_space_law`.

    Parameters
    ----------
    t : float
        Time, s.
    r, v, sigma, omega, h : array_like (n, 3)
        The state as in :mod:`orbit_plant.dynamics` (m, m/s frame I; MRPs; rad/s, N·m·s body frames).
    p : ControllerParams
        The controller's parameters.
    tau_ext_I : array_like (n, 3), optional
        Known external torques besides τ_g (the chief's magnetorquer torque μdc × B_e), N·m, frame
        I; they enter u_d and L̇ like τ_g. Default zero.

    Returns
    -------
    ControlOutput
        f_cmd, tau_cmd (N, N·m, frame I), hdot_cmd (N·m, body frames), each (n, 3).
    """
    n = p.n
    *state, tau_ext = state_arrays(n, r, v, sigma, omega, h, np.zeros((n, 3)) if tau_ext_I is None else tau_ext_I)
    out = ControlOutput(np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)))
    null_space_law(float(t), *state, p.constants, tau_ext, out.f_cmd, out.tau_cmd, out.hdot_cmd)
    return out
