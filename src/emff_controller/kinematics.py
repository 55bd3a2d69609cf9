"""The null-space kinematics controller (paper Sec. IV, Theorems 1–2; docs/model.md).

Sizes: n satellites, m wheel-carrying satellites (1..m), N = 6n + 3m − 3, K = N − 3.

    ζ   = [ṙ_2 … ṙ_n, ω_1 … ω_n, ξ_1 … ξ_m],   ξ_j = h_j − (1/m) C^{B_j/I} L
    A   = [m_2 r̃_21 … m_n r̃_n1, C^{I/B_1} J_1 … C^{I/B_n} J_n, C^{I/B_1} … C^{I/B_m}]   (A ζ = 0)
    S   = [E_K ; −C^{B_m/I} A_s]                  (null space of A, A_s = first K columns)
    u_c = [B]⁻¹ [M] S (Sᵀ[M]S)⁻¹ (−K1 δq_s − K2 δv − Sᵀ u_d)   (targets fixed in I)

``u_c = [f_c,2 … f_c,n (frame I), τ_c,1 … τ_c,n (body), ḣ_1 … ḣ_m (body)]`` and
``f_c,1 = −Σ_{j≥2} f_c,j``. The commanded EM forces and torques conserve L (Theorem 1):
``Σ_j (r_j × f_c,j + C^{I/B_j} τ_c,j) = 0``, so the dipole allocator can realise them.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from orbit_plant.attitude import cross, dcm_from_mrp, mrp_error, tilde
from orbit_plant.declared import N, declared_as, group, parameter
from orbit_plant.dynamics import angular_momentum
from orbit_plant.errors import ModelInputError, check_finite
from orbit_plant.formation import default_positions
from orbit_plant.parameters import PlantParams, validate_formation, validate_orbit
from orbit_plant.environment import Orbit, gravity_gradient_torque, tidal_acceleration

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
    """Every field of the gains record ``gains`` must be finite and non-negative."""
    for name, value in vars(gains).items():
        if not (np.isfinite(value) and value >= 0.0):
            raise ModelInputError(f"{name} = {value!r} must be finite and non-negative")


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
    def mass_matrix(self) -> np.ndarray:
        """[M] of the law (constant for a parameter set), see :func:`mass_matrix`."""
        return mass_matrix(self)

    @cached_property
    def gain_vectors(self) -> tuple[np.ndarray, np.ndarray]:
        """Diagonals of K1 and K2 (N − 3 each)."""
        n, m, g = self.n, self.rw_count, self.gains
        k1 = np.concatenate((np.full(3 * n - 3, g.k1_position), np.full(3 * n, g.k1_attitude), np.zeros(3 * m - 3)))
        k2 = np.concatenate((np.full(3 * n - 3, g.k2_velocity), np.full(3 * n, g.k2_rate),
                             np.full(3 * m - 3, g.k2_wheel)))
        return k1, k2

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


def sizes(n: int, m: int) -> tuple[int, int]:
    """(N, K) = (6n + 3m − 3, N − 3)."""
    N = 6 * n + 3 * m - 3
    return N, N - 3


def constraint_matrix(r: np.ndarray, dcm_BI: np.ndarray, p: ControllerParams) -> np.ndarray:
    """A (3 × N) with A ζ = 0 ⇔ conservation of L (paper eq. 3-3)."""
    m = p.rw_count
    C_IB = np.swapaxes(dcm_BI, 1, 2)
    blocks = np.concatenate((p.mass[1:, None, None] * tilde(r[1:] - r[0]), C_IB @ p.inertia, C_IB[:m]))
    return blocks.transpose(1, 0, 2).reshape(3, -1)


def null_space_basis(A: np.ndarray, dcm_BI: np.ndarray, m: int) -> np.ndarray:
    """S = [E_K ; −C^{B_m/I} A_s] (N × K), so that A S = 0."""
    K = A.shape[1] - 3
    return np.vstack((np.eye(K), -dcm_BI[m - 1] @ A[:, :K]))


def mass_matrix(p: ControllerParams) -> np.ndarray:
    """[M] = blkdiag(m_2 E … m_n E, J_1 … J_n, E_3m)."""
    n, m = p.n, p.rw_count
    N, _ = sizes(n, m)
    M = np.zeros((N, N))
    for j in range(1, n):
        i = 3 * (j - 1)
        M[i:i + 3, i:i + 3] = p.mass[j] * np.eye(3)
    for j in range(n):
        i = 3 * (n - 1) + 3 * j
        M[i:i + 3, i:i + 3] = p.inertia[j]
    i = 6 * n - 3
    M[i:, i:] = np.eye(3 * m)
    return M


def apply_B_inverse(y: np.ndarray, n: int, m: int) -> np.ndarray:
    """u = [B]⁻¹ y, where [B] = E_N except the block (attitude rows j, wheel columns j) = −E, j ≤ m."""
    u = y.copy()
    a, w = 3 * (n - 1), 6 * n - 3
    u[a:a + 3 * m] += y[w:w + 3 * m]
    return u


@dataclass
class ControlOutput:
    f_cmd: np.ndarray       # (n, 3) N, frame I, all n satellites
    tau_cmd: np.ndarray     # (n, 3) N·m, frame I
    hdot_cmd: np.ndarray    # (n, 3) N·m, body frames (zero for j > m)


def control(t: float, r: np.ndarray, v: np.ndarray, sigma: np.ndarray, omega: np.ndarray, h: np.ndarray,
            p: ControllerParams, tau_ext_I: np.ndarray | None = None) -> ControlOutput:
    """The null-space law at time t for the state (frames as in :mod:`orbit_plant.dynamics`).

    ``tau_ext_I`` (n, 3), N·m, frame I: known external torques besides τ_g (the chief's
    magnetorquer torque μdc × B_e); they enter u_d and L̇ like τ_g.
    """
    n, m = p.n, p.rw_count
    C = dcm_from_mrp(sigma)                        # C^{B_j/I}
    C_IB = np.swapaxes(C, 1, 2)
    L = angular_momentum(np.array((r, v, sigma, omega, h)), p)

    # known external inputs u_d and L̇ (gravity gradient, paper eq. 1 and τ_g; given torques)
    f_g = np.zeros((n, 3))
    tau_known = np.zeros((n, 3))                  # body frames
    if p.gravity_gradient:
        o_hat = p.orbit.radial_unit(t)
        f_g = p.mass[:, None] * tidal_acceleration(r, o_hat, p.orbit.mean_motion)
        tau_known += gravity_gradient_torque(C @ o_hat, p.inertia, p.orbit.mean_motion)
    if tau_ext_I is not None:
        tau_known += np.einsum("jkl,jl->jk", C, tau_ext_I)
    L_dot = cross(r, f_g).sum(0) + np.einsum("jkl,jl->k", C_IB, tau_known)
    CL = C[:m] @ L
    L_dot_b = C[:m] @ L_dot - cross(omega[:m], CL)
    u_d = np.concatenate((f_g[1:].ravel(), tau_known.ravel(), (-L_dot_b / m).ravel()))

    # errors
    xi = h[:m] - CL / m
    xi_d = -(C[:m] @ p.L_d) / m
    dq = np.concatenate(((r[1:] - p.r_d[1:]).ravel(), mrp_error(sigma, p.sigma_d).ravel(), np.zeros(3 * m - 3)))
    dv = np.concatenate((v[1:].ravel(), omega.ravel(), (xi[:m - 1] - xi_d[:m - 1]).ravel()))
    k1, k2 = p.gain_vectors

    A = constraint_matrix(r, C, p)
    S = null_space_basis(A, C, m)
    MS = p.mass_matrix @ S
    w = -k1 * dq - k2 * dv - S.T @ u_d
    u = apply_B_inverse(MS @ np.linalg.solve(S.T @ MS, w), n, m)

    f_cmd = np.zeros((n, 3))
    f_cmd[1:] = u[:3 * n - 3].reshape(n - 1, 3)
    f_cmd[0] = -f_cmd[1:].sum(0)
    tau_B = u[3 * n - 3:6 * n - 3].reshape(n, 3)
    hdot = np.zeros((n, 3))
    hdot[:m] = u[6 * n - 3:].reshape(m, 3)
    return ControlOutput(f_cmd=f_cmd, tau_cmd=np.einsum("jkl,jl->jk", C_IB, tau_B), hdot_cmd=hdot)
