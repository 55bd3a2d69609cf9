"""Figures of merit of a scenario run (the acceptance checks of :mod:`emff_system.scenarios`), from a
recording.

A run is given as arrays over samples: ``t`` (s), ``r`` (t, n, 3) m frame I, ``sigma`` (t, n, 3),
``h`` (t, n, 3) N·m·s body frames, ``L`` (t, 3) N·m·s frame I, ``mu`` (t, n) A·m² peak dipole.
"""
from __future__ import annotations

import numpy as np

from modelbase.names import element_names
from orbit_plant.attitude import dcm_from_mrp

SERIES = {"r": "plant.r", "sigma": "plant.sigma", "h": "plant.h", "L": "plant.L",
          "mu_sin": "allocator.mu_sin", "mu_cos": "allocator.mu_cos"}
RECORD = list(SERIES.values()) + ["allocator.residual", "allocator.status", "allocator.failures"]   # what runs record


def from_recording(recording, n: int = 5) -> dict[str, np.ndarray]:
    """Arrays of a :class:`~cosim.observer.recording.Recording` made with :data:`SERIES` recorded."""
    data = recording.array()
    index = {name: i for i, name in enumerate(recording.names)}
    out = {"t": data[:, 0]}
    for key, prefix in SERIES.items():
        shape = (3,) if key == "L" else (n, 3)
        names = element_names(prefix, shape)
        out[key] = data[:, [index[name] for name in names]].reshape((len(data),) + shape)
    out["mu"] = np.sqrt(out["mu_sin"] ** 2 + out["mu_cos"] ** 2).max(axis=2)
    return out


def wheel_shares(run: dict, m: int) -> np.ndarray:
    """h_j − (1/m) C^{B_j/I} L for the wheel-carrying satellites (t, m, 3), N·m·s."""
    C = dcm_from_mrp(run["sigma"][:, :m])
    return run["h"][:, :m] - np.einsum("tjkl,tl->tjk", C, run["L"]) / m


def wheel_spread(run: dict, m: int) -> np.ndarray:
    """Wheel-share deviation per sample, max_j |h_j − (1/m) C^{B_j/I} L| (Euclidean, like |L|)
    relative to max_t |L| (t,)."""
    return np.linalg.norm(wheel_shares(run, m), axis=2).max(axis=1) / np.linalg.norm(run["L"], axis=1).max()


def momentum_difference(run: dict, reference: dict) -> float:
    """max_t |L(t) − L_ref(t)| relative to max_t |L_ref| (``run`` interpolated to the reference's
    sample times)."""
    L = np.stack([np.interp(reference["t"], run["t"], run["L"][:, k]) for k in range(3)], axis=1)
    return float(np.linalg.norm(L - reference["L"], axis=1).max() / np.linalg.norm(reference["L"], axis=1).max())


def summary(run: dict, targets: np.ndarray, m: int) -> dict[str, float]:
    """The acceptance figures: wheel-share deviation (:func:`wheel_spread`), largest position-error
    and MRP components."""
    L_norm = np.linalg.norm(run["L"], axis=1)
    spread = wheel_spread(run, m)
    position = np.abs(run["r"] - targets).max(axis=(1, 2))
    sigma = np.abs(run["sigma"]).max(axis=(1, 2))
    return {
        "max_L": float(L_norm.max()),
        "final_L": float(L_norm[-1]),
        "wheel_spread_max": float(spread.max()),
        "wheel_spread_final": float(spread[-1]),
        "position_error_max": float(position.max()),
        "position_error_final": float(position[-1]),
        "sigma_max": float(sigma.max()),
        "sigma_final": float(sigma[-1]),
        "mu_peak": float(run["mu"].max()),
    }
