"""Second-order checks on the null space of the constraint Jacobian (the reduced Hessian ZᵀHZ)."""
from __future__ import annotations

import numpy as np


def null_space(J: np.ndarray) -> np.ndarray:
    """Orthonormal basis Z of null(J) for a full-row-rank J (rows < columns)."""
    Q, _ = np.linalg.qr(J.T, mode="complete")
    return Q[:, J.shape[0]:]


def reduced_min_eigenvalue(H: np.ndarray, J: np.ndarray) -> float:
    """Smallest eigenvalue of the reduced Hessian ZᵀHZ on null(J)."""
    Z = null_space(J)
    return float(np.linalg.eigvalsh(Z.T @ H @ Z)[0])


def lowest_curvature_direction(H: np.ndarray, J: np.ndarray) -> np.ndarray:
    """Unit vector in null(J) along the reduced Hessian's lowest eigenvalue."""
    Z = null_space(J)
    return Z @ np.linalg.eigh(Z.T @ H @ Z)[1][:, 0]


def is_local_minimum(H: np.ndarray, J: np.ndarray, tol: float = 1e-8, atol: float = 0.0) -> bool:
    """Second-order condition: the Lagrangian Hessian is positive semi-definite on null(J), to
    ``tol·max(1, |H|) + atol``."""
    Z = null_space(J)
    try:
        np.linalg.cholesky(Z.T @ H @ Z + (tol * max(1.0, np.abs(H).max()) + atol) * np.eye(Z.shape[1]))
    except np.linalg.LinAlgError:
        return False
    return True
