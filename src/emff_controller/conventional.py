"""The paper's comparison ("conventional") law (paper eq. 4-2), in frame I (docs/model.md).

Position by electromagnetic force, a PD law with gravity-gradient cancellation, for targets fixed in I:

    f_c,j = −f_g,j + m_j [λ_p1 λ_p2 (r_jd − r_j) − (λ_p1 + λ_p2) ṙ_j]

Attitude by the wheels alone, treating the EM torque actually generated (τ_j, body) as known:

    ḣ_j = τ_j − ω_j × (J_j ω_j + h_j) + λ_a1 δσ_j + λ_a2 δω_j      ⇒  J ω̇ = −λ_a1 δσ − λ_a2 δω + τ_g

Satellites without wheels (j > m) get no attitude control. No torque is commanded (the allocator's
objective 1 minimises the torques it generates).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from modelbase.compiled import jit
from modelbase.declared import parameter
from orbit_plant.attitude import cross1, dcm_from_mrp1, mrp_error1
from orbit_plant.environment import radial_unit1, tidal_acceleration1

from .kinematics import ControlOutput, ControllerParams, state_arrays, validate_gains


PAPER_CONVENTIONAL_GAINS = {"lambda_p1": 0.0125, "lambda_p2": 0.0125, "lambda_a1": 10.0, "lambda_a2": 15.0}
"""The paper's gains of the comparison law (Sec. V), the defaults of :class:`ConventionalGains`."""


@dataclass(frozen=True, kw_only=True)
class ConventionalGains:
    """Gains of the PD position law (λ_p1, λ_p2) and of the wheels' attitude law (λ_a1, λ_a2)."""

    lambda_p1: float = parameter(PAPER_CONVENTIONAL_GAINS["lambda_p1"], "1/s", "position gain lambda_p1")
    lambda_p2: float = parameter(PAPER_CONVENTIONAL_GAINS["lambda_p2"], "1/s", "position gain lambda_p2")
    lambda_a1: float = parameter(PAPER_CONVENTIONAL_GAINS["lambda_a1"], "N.m",
                                 "attitude gain lambda_a1 on the MRP error of B_j relative to its target D_j")
    lambda_a2: float = parameter(PAPER_CONVENTIONAL_GAINS["lambda_a2"], "N.m.s",
                                 "attitude gain lambda_a2 on the body rate omega_j (body frame B_j)")

    def validate(self) -> None:
        """Raise :class:`~modelbase.errors.ModelInputError` for a negative or non-finite gain."""
        validate_gains(self)


@jit
def conventional_law(t, r_I, v_I, sigma_BI, omega_B, h_B, tau_em_I, c, lambdas, f_cmd_I, tau_cmd_I, hdot_cmd_B):
    """The comparison law at time t (module docstring), in place.

    Parameters
    ----------
    t : float
        Time, s.
    r_I, v_I, sigma_BI, omega_B, h_B : ndarray (n, 3)
        The state as in :mod:`orbit_plant.dynamics`: m and m/s (frame I), MRPs of B_j relative to I,
        rad/s and N·m·s (body frames B_j).
    tau_em_I : ndarray (n, 3)
        The EM torque generated, N·m, frame I.
    c : ControllerConstants
        The controller's parameters (:class:`~emff_controller.kinematics.ControllerConstants`).
    lambdas : tuple of 4 floats
        (λ_p1, λ_p2) in 1/s, (λ_a1, λ_a2) in N·m and N·m·s.
    f_cmd_I, tau_cmd_I, hdot_cmd_B : ndarray (n, 3)
        Receive the commanded EM forces (N, frame I), torques (zero) and wheel torques (N·m, body
        frames, zero for j > m).
    """
    n, m = r_I.shape[0], c.rw_count
    lp1, lp2, la1, la2 = lambdas[0], lambdas[1], lambdas[2], lambdas[3]
    kp, kd = lp1 * lp2, lp1 + lp2
    o_I, a_g_I = np.empty(3), np.empty(3)
    radial_unit1(t, c.mean_motion, c.phase0, o_I)
    for i in range(3):
        f_cmd_I[0, i] = 0.0
    for j in range(1, n):   # f_1 = −Σ f_j exactly (it holds analytically when Σ m r = Σ m r_d = Σ m v = 0)
        if c.gravity_gradient:
            tidal_acceleration1(r_I[j], o_I, c.mean_motion, a_g_I)
        else:
            a_g_I[:] = 0.0
        for i in range(3):
            f_cmd_I[j, i] = -(c.mass[j] * a_g_I[i]) + c.mass[j] * (kp * (c.r_d[j, i] - r_I[j, i]) - kd * v_I[j, i])
            f_cmd_I[0, i] -= f_cmd_I[j, i]
    C_BI = np.empty((3, 3))
    H_B, w_x_H_B, sigma_BD = np.empty(3), np.empty(3), np.empty(3)
    for j in range(n):
        for i in range(3):
            tau_cmd_I[j, i] = 0.0
            hdot_cmd_B[j, i] = 0.0
        if j >= m:
            continue
        dcm_from_mrp1(sigma_BI[j], C_BI)
        mrp_error1(sigma_BI[j], c.sigma_d[j], sigma_BD)
        J, w_B = c.inertia[j], omega_B[j]
        for i in range(3):   # J ω + h
            H_B[i] = J[i, 0] * w_B[0] + J[i, 1] * w_B[1] + J[i, 2] * w_B[2] + h_B[j, i]
        cross1(w_B, H_B, w_x_H_B)
        for i in range(3):   # τ_B − ω × (J ω + h) + λ_a1 δσ + λ_a2 ω
            hdot_cmd_B[j, i] = (C_BI[i, 0] * tau_em_I[j, 0] + C_BI[i, 1] * tau_em_I[j, 1] + C_BI[i, 2] * tau_em_I[j, 2]
                                - w_x_H_B[i] + la1 * sigma_BD[i] + la2 * w_B[i])


def conventional_control(t: float, r, v, sigma, omega, h, tau_em_I, p: ControllerParams,
                         g: ConventionalGains) -> ControlOutput:
    """Commands at time t by :func:`conventional_law`.

    Parameters
    ----------
    t : float
        Time, s.
    r, v, sigma, omega, h : array_like (n, 3)
        The state (frames and units as in :func:`conventional_law`).
    tau_em_I : array_like (n, 3)
        The EM torque generated, N·m, frame I.
    p, g : ControllerParams, ConventionalGains
        The controller's parameters and the law's gains.

    Returns
    -------
    ControlOutput
        f_cmd (N, frame I), tau_cmd (zero), hdot_cmd (N·m, body frames), each (n, 3).
    """
    n = p.n
    out = ControlOutput(np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)))
    conventional_law(float(t), *state_arrays(n, r, v, sigma, omega, h, tau_em_I), p.constants,
                     (float(g.lambda_p1), float(g.lambda_p2), float(g.lambda_a1), float(g.lambda_a2)),
                     out.f_cmd, out.tau_cmd, out.hdot_cmd)
    return out
