"""Test-only oracles: the far-field dipole forms Φ and Γ in plain numpy, written independently of the
compiled loops from the formulas of :mod:`orbit_plant.electromagnetics` (frame I, SI units):

    Φ(r) = (μ0/4π)(3 r rᵀ/d⁵ − E/d³),            B(a, r) = Φ(r) a
    Γ_ipq(r) = (3μ0/4π)/d⁵ (r_i δ_pq + r_p δ_iq + r_q δ_ip − 5 r_i r_p r_q/d²),   F(a, b, r) = Γ(r)[a, b]

with ``r = r_j − r_k`` for the field of satellite k acting on j; the diagonal (j = k) is zero.

And the controller laws of :mod:`emff_controller` as they were written in numpy before they were
compiled: the null-space law with A, S, [M] and [B]⁻¹ built explicitly and (Sᵀ[M]S) solved densely,
the comparison law, the chief's unloading dipole and the MRP error (with its own shadow switch).
"""
import numpy as np

from orbit_plant.attitude import dcm_from_mrp, tilde
from orbit_plant.dynamics import angular_momentum
from orbit_plant.electromagnetics import MU0_OVER_4PI
from orbit_plant.environment import gravity_gradient_torque, tidal_acceleration


def _pairs(r: np.ndarray):
    """``R[j, k] = r_j − r_k`` (n, n, 3), d = |R| with the diagonal set to 1, and the off-diagonal mask."""
    R = r[:, None, :] - r[None, :, :]
    off = ~np.eye(r.shape[0], dtype=bool)
    d = np.where(off, np.linalg.norm(R, axis=-1), 1.0)
    return R, d, off


def phi(r: np.ndarray) -> np.ndarray:
    """Φ(r_jk) (n, n, 3, 3) of positions r (n, 3), T·m/A per A·m², zero for j = k."""
    R, d, off = _pairs(r)
    E = np.eye(3)
    forms = MU0_OVER_4PI * (3.0 * R[..., :, None] * R[..., None, :] / d[..., None, None] ** 5
                            - E / d[..., None, None] ** 3)
    return forms * off[..., None, None]


def gamma(r: np.ndarray) -> np.ndarray:
    """Γ(r_jk) (n, n, 3, 3, 3) of positions r (n, 3), ``F(μ_k, μ_j, r_jk) = Γ(r_jk)[μ_k, μ_j]``."""
    R, d, off = _pairs(r)
    E = np.eye(3)
    terms = (np.einsum("jki,pq->jkipq", R, E) + np.einsum("jkp,iq->jkipq", R, E) + np.einsum("jkq,ip->jkipq", R, E)
             - 5.0 * np.einsum("jki,jkp,jkq->jkipq", R, R, R) / d[..., None, None, None] ** 2)
    return 3.0 * MU0_OVER_4PI * terms / d[..., None, None, None] ** 5 * off[..., None, None, None]


def field(r: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """Field at satellite j from satellite k's dipole, ``B[j, k] = Φ(r_jk) μ_k`` (n, n, 3), T."""
    return np.einsum("jkpq,kq->jkp", phi(r), mu)


# -- the controller laws (null-space law: u = [B]⁻¹ [M] S (Sᵀ[M]S)⁻¹ (−K1 δq − K2 δv − Sᵀ u_d)) ------


def law_sizes(n: int, m: int) -> tuple[int, int]:
    """(N, K) = (6n + 3m − 3, N − 3)."""
    N = 6 * n + 3 * m - 3
    return N, N - 3


def constraint_matrix(r, dcm_BI, p):
    """A (3 × N) with A ζ = 0 ⇔ conservation of L (paper eq. 3-3)."""
    m = p.rw_count
    C_IB = np.swapaxes(dcm_BI, 1, 2)
    blocks = np.concatenate((p.mass[1:, None, None] * tilde(r[1:] - r[0]), C_IB @ p.inertia, C_IB[:m]))
    return blocks.transpose(1, 0, 2).reshape(3, -1)


def null_space_basis(A, dcm_BI, m):
    """S = [E_K ; −C^{B_m/I} A_s] (N × K), so that A S = 0."""
    K = A.shape[1] - 3
    return np.vstack((np.eye(K), -dcm_BI[m - 1] @ A[:, :K]))


def law_mass_matrix(p):
    """[M] = blkdiag(m_2 E … m_n E, J_1 … J_n, E_3m)."""
    n, m = p.n, p.rw_count
    N, _ = law_sizes(n, m)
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


def dense_solution(M, S, w, refinements=2):
    """u = [M] S (Sᵀ[M]S)⁻¹ w: Sᵀ[M]S formed in extended precision (np.longdouble) and solved with
    iterative refinement of float64 LU solves; float64 alone loses ~1e-11 of the result to cond(Sᵀ[M]S)."""
    MS = M.astype(np.longdouble) @ S.astype(np.longdouble)
    G = S.T.astype(np.longdouble) @ MS
    x = np.linalg.solve(G.astype(float), w).astype(np.longdouble)
    for _ in range(refinements):
        x += np.linalg.solve(G.astype(float), (w - G @ x).astype(float))
    return (MS @ x).astype(float)


def null_space_control(t, r, v, sigma, omega, h, p, tau_ext_I=None):
    """(f_cmd, tau_cmd, hdot_cmd) of the null-space law, (n, 3) each (frames I, I, body)."""
    n, m = p.n, p.rw_count
    C = dcm_from_mrp(sigma)
    C_IB = np.swapaxes(C, 1, 2)
    L = angular_momentum(np.array((r, v, sigma, omega, h)), p)
    f_g = np.zeros((n, 3))
    tau_known = np.zeros((n, 3))
    if p.gravity_gradient:
        o_hat = p.orbit.radial_unit(t)
        f_g = p.mass[:, None] * tidal_acceleration(r, o_hat, p.orbit.mean_motion)
        tau_known += gravity_gradient_torque(C @ o_hat, p.inertia, p.orbit.mean_motion)
    if tau_ext_I is not None:
        tau_known += np.einsum("jkl,jl->jk", C, tau_ext_I)
    L_dot = np.cross(r, f_g).sum(0) + np.einsum("jkl,jl->k", C_IB, tau_known)
    CL = C[:m] @ L
    L_dot_b = C[:m] @ L_dot - np.cross(omega[:m], CL)
    u_d = np.concatenate((f_g[1:].ravel(), tau_known.ravel(), (-L_dot_b / m).ravel()))
    xi = h[:m] - CL / m
    xi_d = -(C[:m] @ p.L_d) / m
    dq = np.concatenate(((r[1:] - p.r_d[1:]).ravel(), mrp_error(sigma, p.sigma_d).ravel(), np.zeros(3 * m - 3)))
    dv = np.concatenate((v[1:].ravel(), omega.ravel(), (xi[:m - 1] - xi_d[:m - 1]).ravel()))
    g = p.gains
    k1 = np.concatenate((np.full(3 * n - 3, g.k1_position), np.full(3 * n, g.k1_attitude), np.zeros(3 * m - 3)))
    k2 = np.concatenate((np.full(3 * n - 3, g.k2_velocity), np.full(3 * n, g.k2_rate), np.full(3 * m - 3, g.k2_wheel)))
    A = constraint_matrix(r, C, p)
    S = null_space_basis(A, C, m)
    w = -k1 * dq - k2 * dv - S.T @ u_d
    u = dense_solution(law_mass_matrix(p), S, w)
    a, wh = 3 * (n - 1), 6 * n - 3      # [B]⁻¹: the wheel torques add to the attitude rows j ≤ m
    u[a:a + 3 * m] += u[wh:wh + 3 * m].copy()
    f_cmd = np.zeros((n, 3))
    f_cmd[1:] = u[:3 * n - 3].reshape(n - 1, 3)
    f_cmd[0] = -f_cmd[1:].sum(0)
    tau_B = u[3 * n - 3:6 * n - 3].reshape(n, 3)
    hdot = np.zeros((n, 3))
    hdot[:m] = u[6 * n - 3:].reshape(m, 3)
    return f_cmd, np.einsum("jkl,jl->jk", C_IB, tau_B), hdot


def mrp_error(sb, sd):
    """σ_{B/D} of B relative to D, both relative to I, as the short set (Schaub & Junkins eq. 3.154)."""
    nb = np.einsum("...i,...i->...", sb, sb)[..., None]
    nd = np.einsum("...i,...i->...", sd, sd)[..., None]
    den = 1.0 + nd * nb + 2.0 * np.einsum("...i,...i->...", sd, sb)[..., None]
    num = (1.0 - nd) * sb - (1.0 - nb) * sd + 2.0 * np.cross(sb, sd)
    bad = np.abs(den) < 1e-12
    if np.any(bad):
        return mrp_error(sb, np.where(bad, -sd / np.maximum(nd, 1e-300), sd))
    e = num / den
    e2 = np.einsum("...i,...i->...", e, e)[..., None]
    return np.where(e2 > 1.0, -e / np.where(e2 > 1.0, e2, 1.0), e)


def conventional_control(t, r, v, sigma, omega, h, tau_em_I, p, g):
    """(f_cmd, tau_cmd, hdot_cmd) of the comparison law (paper eq. 4-2)."""
    n, m = p.n, p.rw_count
    f_g = np.zeros((n, 3))
    if p.gravity_gradient:
        f_g = p.mass[:, None] * tidal_acceleration(r, p.orbit.radial_unit(t), p.orbit.mean_motion)
    f = -f_g + p.mass[:, None] * (g.lambda_p1 * g.lambda_p2 * (p.r_d - r) - (g.lambda_p1 + g.lambda_p2) * v)
    f[0] = -f[1:].sum(0)
    C = dcm_from_mrp(sigma)
    tau_B = np.einsum("jkl,jl->jk", C, tau_em_I)
    Jw = np.einsum("jkl,jl->jk", p.inertia, omega)
    hdot = tau_B - np.cross(omega, Jw + h) + g.lambda_a1 * mrp_error(sigma, p.sigma_d) + g.lambda_a2 * omega
    hdot[m:] = 0.0
    return f, np.zeros((n, 3)), hdot


def unloading_dipole(h_B, sigma, B_earth_I, chief, k_dc):
    """DC dipoles (n, 3), frame I: ``k_DC / (B·B) · (h_I × B)`` on the chief (paper eq. 4-2-5)."""
    mu = np.zeros_like(h_B)
    b2 = float(B_earth_I @ B_earth_I)
    if b2 > 0.0:
        mu[chief] = k_dc / b2 * np.cross(dcm_from_mrp(sigma[chief]).T @ h_B[chief], B_earth_I)
    return mu
