"""The common AC phase of the allocated dipoles, which the averaged constraints leave free.

The plant applies ``μ_j(t) = μs_j sin ω_f t + μc_j cos ω_f t`` (frame I, global time t). Rotating
every (μs_j, μc_j) pair by the same angle φ,

    μs' = μs cos φ − μc sin φ,    μc' = μs sin φ + μc cos φ,

gives ``μ'(t) = μs sin(ω_f t + φ) + μc cos(ω_f t + φ)``: the waveform shifted by φ/ω_f. Every
averaged force and torque (½F(μs, μs) + ½F(μc, μc)), |x| and each coil axis' peak √(μs² + μc²)
are unchanged.

The instantaneous model feels the phase. Over a step [t_k, t_k + 2π/ω_f] in a constant field B_e
the torque ``μ_j(t) × B_e`` makes the angular momentum of body j oscillate about its value at t_k;
its mean over the cycle minus the value at t_k, which is what the controller samples, is

    ΔH_j = (a_j cos ψ − b_j sin ψ) / ω_f,    a_j = μs_j × B_e,  b_j = μc_j × B_e,  ψ = ω_f t_k

(frame I, N·m·s): the attitude turns at J⁻¹ΔH_j (the mean-rate drift) although the samples never
show it. With rotated dipoles ψ = ω_f t_k + φ, and

    ω_f² Σ_j |ΔH_j|² = Q(ψ) = ½(A + B) + ½(A − B) cos 2ψ − X sin 2ψ,
    A = Σ|a_j|²,  B = Σ|b_j|²,  X = Σ a_j·b_j,

whose minima are ψ* and ψ* + π (every dipole's sign flipped): :func:`drift_phase`.
:func:`cancel_drift` rotates the dipoles onto the minimum that is the smaller rotation.
"""
from __future__ import annotations

import math

import numpy as np

from orbit_plant.environment import magnetic_torque


def rotate_phase(mu_sin: np.ndarray, mu_cos: np.ndarray, phi: float) -> tuple[np.ndarray, np.ndarray]:
    """Every (μs_j, μc_j) pair rotated by φ: the AC waveform advanced by φ/ω_f.

    Parameters
    ----------
    mu_sin, mu_cos : ndarray (n, 3)
        A·m², frame I.
    phi : float
        rad.

    Returns
    -------
    mu_sin, mu_cos : ndarray (n, 3)
        A·m², frame I.
    """
    c, s = math.cos(phi), math.sin(phi)
    return mu_sin * c - mu_cos * s, mu_sin * s + mu_cos * c


def drift_terms(mu_sin: np.ndarray, mu_cos: np.ndarray, b_earth: np.ndarray) -> tuple[float, float, float]:
    """``(A, B, X)`` of Q(ψ) (module docstring), of the torques ``a_j = μs_j × B_e``, ``b_j = μc_j × B_e``.

    Parameters
    ----------
    mu_sin, mu_cos : ndarray (n, 3)
        A·m², frame I.
    b_earth : ndarray (3,)
        B_e, T, frame I.

    Returns
    -------
    A, B, X : float
        (N·m)².
    """
    a, b = magnetic_torque(mu_sin, b_earth), magnetic_torque(mu_cos, b_earth)
    return float(np.sum(a * a)), float(np.sum(b * b)), float(np.sum(a * b))


def drift_phase(terms: tuple[float, float, float]) -> float | None:
    """The phase ψ* in (−π/2, π/2] (rad) minimising Q(ψ) of :func:`drift_terms` (the other minimum is
    ψ* + π), or None where Q does not depend on ψ (A = B and X = 0: no field, no dipoles, or
    a_j, b_j of equal size and orthogonal in sum).

    ``½(A − B) cos 2ψ − X sin 2ψ = R cos(2ψ + δ)`` with ``δ = atan2(X, ½(A − B))``: the minimum
    is at ``2ψ + δ = π``.

    Parameters
    ----------
    terms : (A, B, X)
        :func:`drift_terms`, (N·m)².

    Returns
    -------
    float or None
        ψ*, rad.
    """
    A, B, X = terms
    half = 0.5 * (A - B)
    if half == 0.0 and X == 0.0:
        return None
    psi = 0.5 * (math.pi - math.atan2(X, half))   # in [0, π]
    return psi - math.pi if psi > 0.5 * math.pi else psi


def drift_rotation(mu_sin: np.ndarray, mu_cos: np.ndarray, b_earth: np.ndarray, theta: float) -> float:
    """The rotation that brings the step-start phase onto the nearer minimum of Q.

    Parameters
    ----------
    mu_sin, mu_cos : ndarray (n, 3)
        A·m², frame I.
    b_earth : ndarray (3,)
        B_e, T, frame I.
    theta : float
        The step-start phase ω_f t_k, rad.

    Returns
    -------
    float
        φ in (−π/2, π/2], rad; 0.0 where Q is constant.
    """
    psi = drift_phase(drift_terms(mu_sin, mu_cos, b_earth))
    if psi is None:
        return 0.0
    return math.remainder(psi - theta, math.pi)   # ψ* − θ modulo π (both minima), nearest to 0


def cancel_drift(mu_sin: np.ndarray, mu_cos: np.ndarray, b_earth: np.ndarray, ac_frequency: float,
                 t: float) -> tuple[np.ndarray, np.ndarray]:
    """The dipoles applied from the step start, rotated to minimise the geomagnetic mean-rate drift
    Σ_j |ΔH_j|²; the same arrays where Q is constant (zero field).

    Parameters
    ----------
    mu_sin, mu_cos : ndarray (n, 3)
        A·m², frame I.
    b_earth : ndarray (3,)
        B_e, T, frame I.
    ac_frequency, t : float
        ω_f (rad/s) and the step start (s).

    Returns
    -------
    mu_sin, mu_cos : ndarray (n, 3)
        A·m², frame I.
    """
    phi = drift_rotation(mu_sin, mu_cos, b_earth, ac_frequency * t)
    if phi == 0.0:
        return mu_sin, mu_cos
    return rotate_phase(mu_sin, mu_cos, phi)
