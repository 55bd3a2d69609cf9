"""Figures of merit of a scenario run (scenarios.md, issue acceptance numbers), from a recording.

A run is given as arrays over samples: ``t`` (s), ``r`` (t, n, 3) m frame I, ``sigma`` (t, n, 3),
``h`` (t, n, 3) N·m·s body frames, ``L`` (t, 3) N·m·s frame I, ``mu`` (t, n) A·m² peak dipole.
"""
from __future__ import annotations

import numpy as np

from orbit_plant.attitude import dcm_from_mrp

SERIES = {"r": "plant.r", "sigma": "plant.sigma", "h": "plant.h", "L": "plant.L",
          "mu_sin": "allocator.mu_sin", "mu_cos": "allocator.mu_cos"}


def from_recording(recording, n: int = 5) -> dict[str, np.ndarray]:
    """Arrays of a :class:`~emff_system.master.Recording` made with :data:`SERIES` recorded."""
    data = recording.array()
    index = {name: i for i, name in enumerate(recording.names)}
    out = {"t": data[:, 0]}
    for key, prefix in SERIES.items():
        shape = (3,) if key == "L" else (n, 3)
        names = [f"{prefix}[{','.join(str(i + 1) for i in idx)}]" for idx in np.ndindex(shape)]
        out[key] = data[:, [index[name] for name in names]].reshape((len(data),) + shape)
    out["mu"] = np.sqrt(out["mu_sin"] ** 2 + out["mu_cos"] ** 2).max(axis=2)
    return out


def wheel_shares(run: dict, m: int) -> np.ndarray:
    """h_j − (1/m) C^{B_j/I} L for the wheel-carrying satellites (t, m, 3), N·m·s."""
    C = dcm_from_mrp(run["sigma"][:, :m])
    return run["h"][:, :m] - np.einsum("tjkl,tl->tjk", C, run["L"]) / m


def summary(run: dict, targets: np.ndarray, m: int) -> dict[str, float]:
    """The acceptance figures: wheel-share deviation max_j |h_j − (1/m) C^{B_j/I} L| (Euclidean, like
    |L|) relative to max_t |L|, largest position-error and MRP components."""
    L_norm = np.linalg.norm(run["L"], axis=1)
    deviation = np.linalg.norm(wheel_shares(run, m), axis=2).max(axis=1)
    position = np.abs(run["r"] - targets).max(axis=(1, 2))
    sigma = np.abs(run["sigma"]).max(axis=(1, 2))
    return {
        "max_L": float(L_norm.max()),
        "final_L": float(L_norm[-1]),
        "wheel_spread_max": float(deviation.max() / L_norm.max()),
        "wheel_spread_final": float(deviation[-1] / L_norm.max()),
        "position_error_max": float(position.max()),
        "position_error_final": float(position[-1]),
        "sigma_max": float(sigma.max()),
        "sigma_final": float(sigma[-1]),
        "mu_peak": float(run["mu"].max()),
    }
