"""The stacked prediction X = S_x dx(k) + S_u U + S_d d of the DMDc model (26) over the horizon.

For dx(k+1) = A_D dx(k) + B_D du(k) + d (d = 0 in the paper), X = [dx(k+1); ...; dx(k+N)] and
U = [du(k); ...; du(k+N-1)] have the block rows S_x[i] = A_D^i, S_u[i, j] = A_D^(i-1-j) B_D (j < i) and
S_d[i] = I + A_D + ... + A_D^(i-1), i = 1..N.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["StackedPrediction", "stacked_prediction"]


@dataclass(frozen=True)
class StackedPrediction:
    """The affine map X = S_x dx + S_u U + S_d d of the module docstring (n states, m inputs)."""

    S_x: np.ndarray
    """Free response [A_D; ...; A_D^N] (N n, n)."""
    S_u: np.ndarray
    """Forced response (N n, N m), block lower triangular."""
    S_d: np.ndarray
    """Response (N n, n) to a constant disturbance d per step."""


def stacked_prediction(A: np.ndarray, B: np.ndarray, horizon: int) -> StackedPrediction:
    """S_x, S_u and S_d of (26) over ``horizon`` steps.

    Parameters
    ----------
    A, B : ndarray (n, n), (n, m)
        A_D and B_D of (26).
    horizon : int >= 1 (not checked)
    """
    n, m, N = A.shape[0], B.shape[1], int(horizon)
    powers = [np.eye(n)]
    for _ in range(N):
        powers.append(A @ powers[-1])
    S_x = np.vstack(powers[1:])
    S_u = np.zeros((N * n, N * m))
    for i in range(1, N + 1):
        for j in range(i):
            S_u[(i - 1) * n : i * n, j * m : (j + 1) * m] = powers[i - 1 - j] @ B
    S_d = np.vstack(np.cumsum(powers[:N], axis=0))
    return StackedPrediction(S_x, S_u, S_d)
