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

from orbit_plant.attitude import cross, dcm_from_mrp, mrp_error
from orbit_plant.declared import parameter
from orbit_plant.environment import tidal_acceleration

from .kinematics import ControlOutput, ControllerParams, validate_gains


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
        """Raise :class:`~orbit_plant.errors.ModelInputError` for a negative or non-finite gain."""
        validate_gains(self)


def conventional_control(t: float, r, v, sigma, omega, h, tau_em_I, p: ControllerParams,
                         g: ConventionalGains) -> ControlOutput:
    """Commands at time t; ``tau_em_I`` (n, 3) is the EM torque generated, frame I."""
    n, m = p.n, p.rw_count
    f_g = np.zeros((n, 3))
    if p.gravity_gradient:
        f_g = p.mass[:, None] * tidal_acceleration(r, p.orbit.radial_unit(t), p.orbit.mean_motion)
    f = -f_g + p.mass[:, None] * (g.lambda_p1 * g.lambda_p2 * (p.r_d - r) - (g.lambda_p1 + g.lambda_p2) * v)
    f[0] = -f[1:].sum(0)  # exact Σ f = 0 (it holds analytically when Σ m r = Σ m r_d = Σ m v = 0)
    C = dcm_from_mrp(sigma)
    tau_B = np.einsum("jkl,jl->jk", C, tau_em_I)
    Jw = np.einsum("jkl,jl->jk", p.inertia, omega)
    hdot = tau_B - cross(omega, Jw + h) + g.lambda_a1 * mrp_error(sigma, p.sigma_d) + g.lambda_a2 * omega
    hdot[m:] = 0.0
    return ControlOutput(f_cmd=f, tau_cmd=np.zeros((n, 3)), hdot_cmd=hdot)
