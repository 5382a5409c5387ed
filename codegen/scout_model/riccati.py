"""The exact SDRE: a fresh algebraic Riccati solve at each state. The reference for every law."""
from __future__ import annotations

import numpy as np
from scipy.linalg import solve_continuous_are


def riccati(A, B, Q, R) -> np.ndarray:
    """K solving A^T K + K A - K B R^-1 B^T K + Q = 0 (eq. 54), symmetrised."""
    K = solve_continuous_are(np.asarray(A, float), np.asarray(B, float),
                             np.asarray(Q, float), np.asarray(R, float))
    return (K + K.T) / 2


def exact_sdre_gain(A, B, Q, R) -> np.ndarray:
    """G = R^-1 B^T K: u = -G x (+ u_add)."""
    K = riccati(A, B, Q, R)
    return np.linalg.solve(np.asarray(R, float), np.asarray(B, float).T @ K)
