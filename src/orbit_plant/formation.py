"""The paper's satellites, formations and coil frequencies (Sec. V), as named constants.

The parameter defaults use them (:class:`~orbit_plant.parameters.PlantParams`) and the docs and
the scenarios quote them.
"""
from __future__ import annotations

import numpy as np

PAPER_SATELLITES = 5                                 # the paper's formation: chief 5 and four around it
PAPER_MASS = 200.0                                   # kg: 30 wheels + 70 payload + 100 coils
PAPER_INERTIA = np.diag([107.0, 107.0, 134.0])       # kg·m², body frame
PAPER_AC_FREQUENCY = {"maintenance": 8.0 * np.pi,     # ω_f of each case, rad/s
                      "reconfiguration": 16.0 * np.pi,
                      "unloading": 16.0 * np.pi}
DEFAULT_COIL_RADIUS = 1.0                            # m, the near-field model's coils (the paper's are far-field dipoles)


def paper_targets(case: str = "maintenance") -> np.ndarray:
    """The paper's target positions; the unloading case swaps the z targets of satellites 2 and 3.
    The centre of mass is the origin.

    Parameters
    ----------
    case : str
        "maintenance" or "unloading".

    Returns
    -------
    r_d : ndarray (5, 3)
        m, frame I.
    """
    a = np.radians([105.0, 165.0, 285.0, -15.0])
    z = {"maintenance": [-2.0, 2.0, -2.0, 2.0], "unloading": [-2.0, -2.0, 2.0, 2.0]}[case]
    r = np.zeros((5, 3))
    r[:4] = np.column_stack((10.0 * np.cos(a), 10.0 * np.sin(a), z))
    return r


def default_positions(n: int) -> np.ndarray:
    """Default formation: the paper's for n = PAPER_SATELLITES, else a 10 m ring, centred.

    Parameters
    ----------
    n : int
        Number of satellites.

    Returns
    -------
    ndarray (n, 3)
        m, frame I.
    """
    if n == PAPER_SATELLITES:
        return paper_targets()
    r = np.zeros((n, 3))
    a = 2.0 * np.pi * np.arange(n - 1) / (n - 1)
    r[:-1] = np.column_stack((10.0 * np.cos(a), 10.0 * np.sin(a), 2.0 * (-1.0) ** np.arange(n - 1)))
    return r - r.mean(axis=0)
