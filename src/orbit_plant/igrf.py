"""The International Geomagnetic Reference Field (IGRF-14) by spherical-harmonic synthesis, compiled.

Geocentric spherical coordinates of the Earth-fixed frame (ECEF): radius r, colatitude θ, east
longitude φ. With the reference radius a = 6371.2 km and the Schmidt semi-normalised associated
Legendre functions P_n^m,

    V(r, θ, φ) = a Σ_{n=1}^{13} (a/r)^{n+1} Σ_{m=0}^{n} (g_n^m cos mφ + h_n^m sin mφ) P_n^m(cos θ)
    B = −∇V:  B_r = −∂V/∂r,  B_θ = −(1/r) ∂V/∂θ (south),  B_φ = −(1/(r sin θ)) ∂V/∂φ (east)

B_φ is summed with P_n^m / sin θ from its own recursion, so the poles (sin θ = 0) need no division.
The Gauss coefficients g, h (nT) are those of the maintained package ``ppigrf`` (IGRF-14, models
1900–2030), interpolated to the epoch exactly as ``ppigrf.igrf_gc`` interpolates them (pandas'
time interpolation); it and pandas are imported only when coefficients are asked for.
"""
from __future__ import annotations

import functools
import math

import numpy as np

from modelbase.compiled import jit
from modelbase.errors import ModelInputError

IGRF_RADIUS = 6371.2e3         # m, the IGRF's reference radius a (not R_EARTH)
IGRF_DEGREE = 13               # highest degree of IGRF-14
IGRF_EPOCHS = (1900.0, 2030.0)  # decimal years covered by the IGRF-14 coefficient file
NANOTESLA = 1e-9               # T per nT


def check_epoch(epoch: float) -> None:
    """Raise :class:`ModelInputError` unless the epoch lies in IGRF_EPOCHS.

    Parameters
    ----------
    epoch : float
        Decimal year.
    """
    first, last = IGRF_EPOCHS
    if not first <= epoch <= last:
        raise ModelInputError(f"igrf_epoch = {epoch!r} must lie in {first:g}..{last:g} (the IGRF-14 coefficients)")


@functools.lru_cache(maxsize=16)
def igrf_coefficients(epoch: float) -> tuple[np.ndarray, np.ndarray]:
    """Gauss coefficients at an epoch, interpolated as ``ppigrf.igrf_gc`` does. Raises
    :class:`ModelInputError` naming ``igrf_epoch`` outside IGRF_EPOCHS, or ``earth_field_model`` if
    ppigrf is not installed.

    Parameters
    ----------
    epoch : float
        Decimal year.

    Returns
    -------
    g, h : ndarray (14, 14)
        nT, indexed [n, m] (zero outside 1 ≤ n ≤ 13, m ≤ n); read-only.
    """
    check_epoch(epoch)
    try:   # pandas: slow to import, only for the IGRF
        from ppigrf.ppigrf import read_shc, yearfrac_to_datetime
    except ImportError as error:
        raise ModelInputError(f"earth_field_model = 1 (IGRF) needs the package ppigrf>=2.1 (and pandas) in this "
                              f"Python: {error}") from None

    g_table, h_table = read_shc()
    date = np.array(yearfrac_to_datetime([float(epoch)]))
    index = g_table.index.union(date)
    arrays = []
    for table in (g_table, h_table):
        row = table.reindex(index).groupby(index).first().interpolate(method="time").loc[date, :].iloc[0]
        a = np.zeros((IGRF_DEGREE + 1, IGRF_DEGREE + 1))
        for (n, m), value in row.items():
            a[n, m] = value
        a.flags.writeable = False
        arrays.append(a)
    return arrays[0], arrays[1]


# -- compiled loops ------------------------------------------------------------------------------
@jit
def legendre1(ct, st, P, dP, Q):
    """Schmidt semi-normalised Legendre functions: Wertz's recursion on the unnormalised functions
    (as ``ppigrf.get_legendre``), then scaled.

    Parameters
    ----------
    ct, st : float
        cos θ and sin θ ≥ 0 of the colatitude θ.
    P, dP, Q : ndarray (N+1, N+1)
        Receive P_n^m(cos θ), dP_n^m/dθ and P_n^m / sin θ (m ≥ 1, the limit at the poles), indexed [n, m].
    """
    N = P.shape[0] - 1
    P[:, :], dP[:, :], Q[:, :] = 0.0, 0.0, 0.0
    P[0, 0] = 1.0
    for n in range(1, N + 1):
        for m in range(n + 1):
            if n == m:
                P[n, n] = st * P[n - 1, n - 1]
                dP[n, n] = st * dP[n - 1, n - 1] + ct * P[n - 1, n - 1]
                Q[n, n] = P[n - 1, n - 1]
            else:
                k = ((n - 1) ** 2 - m * m) / ((2 * n - 1) * (2 * n - 3)) if n > 1 else 0.0
                P[n, m] = ct * P[n - 1, m] - k * P[n - 2, m]
                dP[n, m] = ct * dP[n - 1, m] - st * P[n - 1, m] - k * dP[n - 2, m]
                Q[n, m] = ct * Q[n - 1, m] - k * Q[n - 2, m]
    s0 = 1.0
    for n in range(1, N + 1):
        s0 *= (2.0 * n - 1.0) / n
        s = s0
        for m in range(n + 1):
            if m > 0:
                s *= math.sqrt((n - m + 1) * (2.0 if m == 1 else 1.0) / (n + m))
            P[n, m] *= s
            dP[n, m] *= s
            Q[n, m] *= s


@jit
def igrf_spherical1(r, ct, st, phi, g, h, P, dP, Q, out):
    """The field's spherical components.

    Parameters
    ----------
    r : float
        Radius, m.
    ct, st, phi : float
        cos θ, sin θ ≥ 0 of the colatitude, east longitude φ (rad).
    g, h : ndarray (N+1, N+1)
        Gauss coefficients, nT.
    P, dP, Q : ndarray (N+1, N+1)
        Work arrays of :func:`legendre1`.
    out : ndarray (3,)
        Receives (B_r, B_θ, B_φ), nT.
    """
    legendre1(ct, st, P, dP, Q)
    N = g.shape[0] - 1
    cm, sm = np.empty(N + 1), np.empty(N + 1)    # cos mφ, sin mφ
    for m in range(N + 1):
        cm[m], sm[m] = math.cos(m * phi), math.sin(m * phi)
    ratio = IGRF_RADIUS / r
    power = ratio * ratio
    b_r = b_t = b_p = 0.0
    for n in range(1, N + 1):
        power *= ratio             # (a/r)^(n+2)
        s_r = s_t = s_p = 0.0
        for m in range(n + 1):
            c = g[n, m] * cm[m] + h[n, m] * sm[m]
            s_r += c * P[n, m]
            s_t += c * dP[n, m]
            s_p += m * (h[n, m] * cm[m] - g[n, m] * sm[m]) * Q[n, m]
        b_r += (n + 1) * power * s_r
        b_t -= power * s_t
        b_p -= power * s_p
    out[0], out[1], out[2] = b_r, b_t, b_p


@jit
def igrf_ecef1(x, g, h, P, dP, Q, out):
    """The field at an Earth-fixed position.

    Parameters
    ----------
    x : ndarray (3,)
        Position, m, ECEF.
    g, h, P, dP, Q : ndarray (N+1, N+1)
        As in :func:`igrf_spherical1`.
    out : ndarray (3,)
        Receives B, T, ECEF.
    """
    rho = math.hypot(x[0], x[1])
    r = math.hypot(rho, x[2])
    ct, st, phi = x[2] / r, rho / r, math.atan2(x[1], x[0])
    igrf_spherical1(r, ct, st, phi, g, h, P, dP, Q, out)
    b_r, b_t, b_p = out[0] * NANOTESLA, out[1] * NANOTESLA, out[2] * NANOTESLA
    b_h = b_r * st + b_t * ct     # in the equatorial plane, along the meridian
    cp, sp = math.cos(phi), math.sin(phi)
    out[0], out[1], out[2] = b_h * cp - b_p * sp, b_h * sp + b_p * cp, b_r * ct - b_t * st

