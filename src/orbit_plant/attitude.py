"""Attitude kinematics with modified Rodrigues parameters (MRP).

The numpy functions are vectorised over a leading satellite axis: ``sigma`` has shape (..., 3).
Conventions follow Schaub & Junkins, *Analytical Mechanics of Space Systems*, ch. 3:
``sigma_BI`` is the MRP of body frame B relative to frame I and ``dcm_BI = C^{B/I}`` maps I
components to B components (``x_B = C^{B/I} x_I``); ``omega_BI_B`` is the angular velocity of B
relative to I in B components (rad/s). The compiled loops (``*1`` for one satellite, used by the
equations of motion and the controller laws) hold the one implementation of the cross product, the DCM,
the MRP rate and the MRP error (the RK4 step switches to the shadow set inline, noting which
satellites switched).
"""
from __future__ import annotations

import numpy as np

from modelbase.compiled import jit


# -- compiled loops ------------------------------------------------------------------------------
@jit
def cross1(a, b, out):
    """``a × b``.

    Parameters
    ----------
    a, b : ndarray (3,)
        Vectors in one frame (any units).
    out : ndarray (3,)
        Receives a × b, in that frame.
    """
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@jit
def dcm_from_mrp1(sigma_BI, C_BI):
    """``C^{B/I} = E + (8 σ~² − 4 (1 − σᵀσ) σ~) / (1 + σᵀσ)²``.

    Parameters
    ----------
    sigma_BI : ndarray (3,)
        MRP of B relative to I.
    C_BI : ndarray (3, 3)
        Receives C^{B/I} (``x_B = C^{B/I} x_I``).
    """
    s2 = sigma_BI[0] * sigma_BI[0] + sigma_BI[1] * sigma_BI[1] + sigma_BI[2] * sigma_BI[2]
    a = 8.0 / (1.0 + s2) ** 2
    b = 4.0 * (1.0 - s2) / (1.0 + s2) ** 2
    for i in range(3):
        for k in range(3):
            C_BI[i, k] = a * sigma_BI[i] * sigma_BI[k]
        C_BI[i, i] += 1.0 - a * s2
    C_BI[0, 1] += b * sigma_BI[2]
    C_BI[0, 2] -= b * sigma_BI[1]
    C_BI[1, 0] -= b * sigma_BI[2]
    C_BI[1, 2] += b * sigma_BI[0]
    C_BI[2, 0] += b * sigma_BI[1]
    C_BI[2, 1] -= b * sigma_BI[0]


@jit
def mrp_rate1(sigma_BI, omega_B, out):
    """``σ̇ = ¼ [(1 − σᵀσ) ω + 2 σ × ω + 2 σ (σᵀω)]``.

    Parameters
    ----------
    sigma_BI : ndarray (3,)
        MRP of B relative to I.
    omega_B : ndarray (3,)
        ω of B relative to I, rad/s, frame B.
    out : ndarray (3,)
        Receives σ̇, 1/s.
    """
    s, w = sigma_BI, omega_B
    s2 = s[0] * s[0] + s[1] * s[1] + s[2] * s[2]
    sw = s[0] * w[0] + s[1] * w[1] + s[2] * w[2]
    out[0] = 0.25 * ((1.0 - s2) * w[0] + 2.0 * (s[1] * w[2] - s[2] * w[1]) + 2.0 * sw * s[0])
    out[1] = 0.25 * ((1.0 - s2) * w[1] + 2.0 * (s[2] * w[0] - s[0] * w[2]) + 2.0 * sw * s[1])
    out[2] = 0.25 * ((1.0 - s2) * w[2] + 2.0 * (s[0] * w[1] - s[1] * w[0]) + 2.0 * sw * s[2])


@jit
def mrp_shadow1(sigma):
    """Switch an MRP in place to its shadow set ``−σ / σᵀσ`` if σᵀσ > 1 (same attitude).

    Parameters
    ----------
    sigma : ndarray (3,)
        An MRP (of any frame relative to another).
    """
    s2 = sigma[0] * sigma[0] + sigma[1] * sigma[1] + sigma[2] * sigma[2]
    if s2 > 1.0:
        for i in range(3):
            sigma[i] = -sigma[i] / s2


@jit
def mrp_error1(sigma_BI, sigma_DI, out):
    """MRP ``σ_{B/D}`` of B relative to D, the short set (Schaub & Junkins eq. 3.154):
    ``[(1 − |σ_D|²) σ_B − (1 − |σ_B|²) σ_D + 2 σ_B × σ_D] / (1 + |σ_D|²|σ_B|² + 2 σ_D·σ_B)``.
    The denominator vanishes only when B and D differ by exactly 360°, i.e. coincide on opposite
    shadow sets; D's shadow set then gives a regular expression.

    Parameters
    ----------
    sigma_BI, sigma_DI : ndarray (3,)
        MRPs of B and of D relative to I.
    out : ndarray (3,)
        Receives σ_{B/D}.
    """
    sb = sigma_BI
    d0, d1, d2 = sigma_DI[0], sigma_DI[1], sigma_DI[2]
    nb = sb[0] * sb[0] + sb[1] * sb[1] + sb[2] * sb[2]
    nd = d0 * d0 + d1 * d1 + d2 * d2
    den = 1.0 + nd * nb + 2.0 * (d0 * sb[0] + d1 * sb[1] + d2 * sb[2])
    if abs(den) < 1e-12:
        scale = -1.0 / max(nd, 1e-300)
        d0, d1, d2 = d0 * scale, d1 * scale, d2 * scale
        nd = d0 * d0 + d1 * d1 + d2 * d2
        den = 1.0 + nd * nb + 2.0 * (d0 * sb[0] + d1 * sb[1] + d2 * sb[2])
    out[0] = ((1.0 - nd) * sb[0] - (1.0 - nb) * d0 + 2.0 * (sb[1] * d2 - sb[2] * d1)) / den
    out[1] = ((1.0 - nd) * sb[1] - (1.0 - nb) * d1 + 2.0 * (sb[2] * d0 - sb[0] * d2)) / den
    out[2] = ((1.0 - nd) * sb[2] - (1.0 - nb) * d2 + 2.0 * (sb[0] * d1 - sb[1] * d0)) / den
    mrp_shadow1(out)


@jit
def _mrp_shadow_rows(sigma):
    for j in range(sigma.shape[0]):
        mrp_shadow1(sigma[j])


@jit
def _mrp_error_rows(sb, sd, out):
    for j in range(sb.shape[0]):
        mrp_error1(sb[j], sd[j], out[j])


@jit
def _dcm_from_mrp_rows(sigma, out):
    for j in range(sigma.shape[0]):
        dcm_from_mrp1(sigma[j], out[j])


@jit
def _mrp_rate_rows(sigma, omega, out):
    for j in range(sigma.shape[0]):
        mrp_rate1(sigma[j], omega[j], out[j])


# -- numpy functions -----------------------------------------------------------------------------


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a × b`` over the last axis, broadcasting; a faster ``np.cross`` for small arrays.

    Parameters
    ----------
    a, b : ndarray (..., 3)
        Vectors in one frame (any units).

    Returns
    -------
    ndarray (..., 3)
        In that frame.
    """
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    first = a1 * b2 - a2 * b1
    out = np.empty(first.shape + (3,))
    out[..., 0] = first
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def tilde(x: np.ndarray) -> np.ndarray:
    """Cross-product matrix ``x~`` with ``x~ y = x × y``.

    Parameters
    ----------
    x : array_like (..., 3)
        Vectors (any frame and units).

    Returns
    -------
    ndarray (..., 3, 3)
        In x's frame and units.
    """
    x = np.asarray(x, dtype=float)
    out = np.zeros(x.shape + (3,))
    out[..., 0, 1], out[..., 0, 2] = -x[..., 2], x[..., 1]
    out[..., 1, 0], out[..., 1, 2] = x[..., 2], -x[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -x[..., 1], x[..., 0]
    return out


def dcm_from_mrp(sigma_BI: np.ndarray) -> np.ndarray:
    """``C^{B/I} = E + (8 σ~² − 4 (1 − σᵀσ) σ~) / (1 + σᵀσ)²`` (Schaub & Junkins eq. 3.147).

    Parameters
    ----------
    sigma_BI : array_like (..., 3)
        MRPs of B relative to I.

    Returns
    -------
    dcm_BI : ndarray (..., 3, 3)
        C^{B/I} (``x_B = C^{B/I} x_I``).
    """
    s = np.ascontiguousarray(sigma_BI, dtype=float)
    rows = s.reshape(-1, 3)
    out = np.empty((rows.shape[0], 3, 3))
    _dcm_from_mrp_rows(rows, out)
    return out.reshape(s.shape[:-1] + (3, 3))


def mrp_from_dcm(dcm_BI: np.ndarray) -> np.ndarray:
    """Inverse of :func:`dcm_from_mrp`, returning the short-rotation set (|σ| ≤ 1).

    Uses Sheppard's method for the quaternion, then ``σ = q_v / (1 + q_0)`` with q_0 ≥ 0.

    Parameters
    ----------
    dcm_BI : array_like (..., 3, 3)
        C^{B/I}.

    Returns
    -------
    sigma_BI : ndarray (..., 3)
        MRPs of B relative to I.
    """
    C = np.asarray(dcm_BI, dtype=float)
    flat = C.reshape(-1, 3, 3)
    out = np.empty((flat.shape[0], 3))
    for i, c in enumerate(flat):
        tr = np.trace(c)
        b2 = np.array([1.0 + tr, 1.0 + 2 * c[0, 0] - tr, 1.0 + 2 * c[1, 1] - tr, 1.0 + 2 * c[2, 2] - tr]) / 4.0
        k = int(np.argmax(b2))
        b = np.empty(4)
        b[k] = np.sqrt(b2[k])
        # C^{B/I} = (q0² − qᵀq) E + 2 q qᵀ − 2 q0 q~   (Schaub & Junkins eq. 3.97, passive)
        if k == 0:
            b[1] = (c[1, 2] - c[2, 1]) / (4 * b[0])
            b[2] = (c[2, 0] - c[0, 2]) / (4 * b[0])
            b[3] = (c[0, 1] - c[1, 0]) / (4 * b[0])
        elif k == 1:
            b[0] = (c[1, 2] - c[2, 1]) / (4 * b[1])
            b[2] = (c[0, 1] + c[1, 0]) / (4 * b[1])
            b[3] = (c[2, 0] + c[0, 2]) / (4 * b[1])
        elif k == 2:
            b[0] = (c[2, 0] - c[0, 2]) / (4 * b[2])
            b[1] = (c[0, 1] + c[1, 0]) / (4 * b[2])
            b[3] = (c[1, 2] + c[2, 1]) / (4 * b[2])
        else:
            b[0] = (c[0, 1] - c[1, 0]) / (4 * b[3])
            b[1] = (c[2, 0] + c[0, 2]) / (4 * b[3])
            b[2] = (c[1, 2] + c[2, 1]) / (4 * b[3])
        if b[0] < 0.0:
            b = -b
        out[i] = b[1:] / (1.0 + b[0])
    return out.reshape(C.shape[:-2] + (3,))


def mrp_rate_matrix(sigma_BI: np.ndarray) -> np.ndarray:
    """``Z(σ) = ¼ [(1 − σᵀσ) E + 2 σ~ + 2 σ σᵀ]`` so that ``σ̇ = Z(σ) ω_BI_B`` (paper eq. 3).

    Parameters
    ----------
    sigma_BI : array_like (..., 3)
        MRPs of B relative to I.

    Returns
    -------
    ndarray (..., 3, 3)
        Z, dimensionless (σ̇ in 1/s for ω in rad/s).
    """
    s = np.asarray(sigma_BI, dtype=float)
    s2 = np.einsum("...i,...i->...", s, s)[..., None, None]
    return 0.25 * ((1.0 - s2) * np.eye(3) + 2.0 * tilde(s) + 2.0 * s[..., :, None] * s[..., None, :])


def mrp_rate(sigma_BI: np.ndarray, omega_BI_B: np.ndarray) -> np.ndarray:
    """``σ̇ = Z(σ) ω = ¼ [(1 − σᵀσ) ω + 2 σ × ω + 2 σ (σᵀω)]`` without forming Z (paper eq. 3).

    Parameters
    ----------
    sigma_BI, omega_BI_B : array_like (..., 3)
        MRPs of B relative to I; ω of B relative to I, rad/s, frame B (broadcasting).

    Returns
    -------
    ndarray (..., 3)
        σ̇, 1/s.
    """
    s, w = np.broadcast_arrays(np.asarray(sigma_BI, dtype=float), np.asarray(omega_BI_B, dtype=float))
    out = np.empty(s.shape)
    _mrp_rate_rows(np.ascontiguousarray(s.reshape(-1, 3)), np.ascontiguousarray(w.reshape(-1, 3)),
                   out.reshape(-1, 3))
    return out


def mrp_shadow(sigma_BI: np.ndarray) -> np.ndarray:
    """Switch every set with σᵀσ > 1 to its shadow ``−σ / σᵀσ`` (same attitude), :func:`mrp_shadow1`.

    Parameters
    ----------
    sigma_BI : array_like (..., 3)
        MRPs of B relative to I.

    Returns
    -------
    ndarray (..., 3)
        A copy, |σ| ≤ 1.
    """
    s = np.array(sigma_BI, dtype=float)
    _mrp_shadow_rows(s.reshape(-1, 3))
    return s


def mrp_error(sigma_BI: np.ndarray, sigma_DI: np.ndarray) -> np.ndarray:
    """MRP ``σ_{B/D}`` of body B relative to target D (paper eq. 2), the short set, by
    :func:`mrp_error1`; equals σ_B (short set) when σ_D = 0.

    Parameters
    ----------
    sigma_BI, sigma_DI : array_like (..., 3)
        MRPs of B and of D relative to I (broadcasting over rows).

    Returns
    -------
    ndarray (..., 3)
        σ_{B/D}.
    """
    sb, sd = np.broadcast_arrays(np.asarray(sigma_BI, dtype=float), np.asarray(sigma_DI, dtype=float))
    out = np.empty(sb.shape)
    _mrp_error_rows(np.ascontiguousarray(sb.reshape(-1, 3)), np.ascontiguousarray(sd.reshape(-1, 3)),
                    out.reshape(-1, 3))
    return out
