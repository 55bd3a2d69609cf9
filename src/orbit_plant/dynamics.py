"""Equations of motion of n EMFF satellites with reaction wheels (paper eqs. 1, 3, 5).

State ``X`` is one array of shape (5, n, 3): ``X[0] = r_j`` (m, frame I), ``X[1] = ṙ_j`` (m/s, I),
``X[2] = σ_j`` (MRP of B_j relative to I), ``X[3] = ω_j`` (rad/s, body B_j, relative to I),
``X[4] = h_j`` (N·m·s, body B_j). ``h_j`` is the wheels' absolute spin momentum and the inertia
``J_j`` excludes the wheels' spin inertia (Schaub & Junkins convention); satellites
``rw_count + 1 .. n`` carry no wheels and keep ``h_j ≡ 0``.

    r̈_j = f_j / m_j + n² (3 ô ôᵀ − E) r_j
    σ̇_j = Z(σ_j) ω_j
    J_j ω̇_j = τ_j − ḣ_j − ω_j × (J_j ω_j + h_j) + τ_g,j + τ_m,j,    ḣ_j = u_h,j

Inputs (held over a step): ``mu_sin``, ``mu_cos``, ``mu_dc`` (n, 3) A·m² frame I; ``hdot_cmd``
(n, 3) N·m body frames.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernels
from .errors import SeparationError, check_finite
from .parameters import AVERAGED, INSTANTANEOUS, PlantParams

R, V, SIGMA, OMEGA, H = range(5)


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


def _kernel_arguments(u: PlantInputs, p: PlantParams, ideal) -> tuple:
    """Arguments of :func:`~orbit_plant.kernels.rates` after t and X, before B_N."""
    em_mode, f_ideal, tau_ideal = p.em_model, np.zeros((p.n, 3)), np.zeros((p.n, 3))
    if ideal is not None:
        em_mode = kernels.IDEAL
        f_ideal, tau_ideal = (np.ascontiguousarray(a, dtype=float) for a in ideal)
    inputs = (np.ascontiguousarray(a, dtype=float) for a in (u.mu_sin, u.mu_cos, u.mu_dc, u.hdot_cmd))
    return (*inputs, *p.kernel_constants, em_mode, float(p.ac_frequency), f_ideal, tau_ideal,
            bool(p.gravity_gradient), p.orbit.mean_motion, float(p.orbit.phase0), bool(p.geomagnetic_field))


def derivative(t: float, X: np.ndarray, u: PlantInputs, p: PlantParams, ideal=None) -> np.ndarray:
    """Time derivative of the state X (5, n, 3) at time t (paper eqs. 1, 3, 5).

    The EM force and torque come from the dipole model of ``p.em_model``; ``ideal = (f_N, tau_N)``
    (n, 3) each, frame I, applies those instead (ideal actuation). The modelled external torques
    are the gravity gradient (``p.gravity_gradient``) and ``μ × B_e`` (``p.geomagnetic_field``).
    """
    X = np.ascontiguousarray(X, dtype=float)
    B_N = p.orbit.earth_field(t) if p.geomagnetic_field else np.zeros(3)
    dX = np.empty_like(X)
    kernels.rates(float(t), X, *_kernel_arguments(u, p, ideal), B_N, dX)
    return dX


def substeps(duration: float, p: PlantParams, max_step: float, steps_per_ac_period: int) -> int:
    """Number of equal RK4 substeps for a communication step; instantaneous mode resolves 2π/ω_f."""
    h_max = max_step
    if p.em_model == INSTANTANEOUS:
        h_max = min(h_max, 2.0 * np.pi / p.ac_frequency / steps_per_ac_period)
    return max(1, int(np.ceil(duration / h_max - 1e-9)))


def propagate(t0: float, X: np.ndarray, u: PlantInputs, p: PlantParams, duration: float,
              max_step: float = 0.1, steps_per_ac_period: int = 16, ideal=None,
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
    status, j, k, d = kernels.rk4(float(t0), X, *_kernel_arguments(u, p, ideal), B_stages, h,
                                  float(p.min_distance), X_mean)
    if status == kernels.TOO_CLOSE:
        raise SeparationError(int(j), int(k), float(d), p.min_distance)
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
    return kernels.angular_momentum(np.ascontiguousarray(X, dtype=float), np.ascontiguousarray(p.mass, dtype=float),
                                    np.ascontiguousarray(p.inertia, dtype=float))


def published_outputs(X: np.ndarray, u: PlantInputs, p: PlantParams, L: np.ndarray, P: np.ndarray,
                      f_em: np.ndarray, tau_em: np.ndarray) -> None:
    """In place: L (:func:`angular_momentum`), P (:func:`linear_momentum`) and the cycle-averaged
    EM force and torque (n, 3) of the inputs u at the state X, frame I (one compiled call)."""
    mass, inertia, _, _ = p.kernel_constants
    kernels.plant_outputs(np.ascontiguousarray(X, dtype=float),
                          *(np.ascontiguousarray(a, dtype=float) for a in (u.mu_sin, u.mu_cos, u.mu_dc)),
                          mass, inertia, L, P, f_em, tau_em)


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
