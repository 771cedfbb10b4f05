"""The stacked prediction of the DMDc model (26) over the horizon, with an additive disturbance.

With dx(k+1) = A_D dx(k) + B_D du(k) + d (d = 0 in the paper), the predicted states
X = [dx(k+1); ...; dx(k+N)] are affine in the stacked inputs U = [du(k); ...; du(k+N-1)]:

    X = S_x dx(k) + S_u U + S_d d,

with block rows S_x[i] = A_D^i, S_u[i, j] = A_D^(i-1-j) B_D (j < i) and S_d[i] = I + A_D + ... + A_D^(i-1)
(i = 1..N).  :func:`stacked_prediction` builds the three matrices once; the condensed QP (35)
(:func:`drift.koopman.qp.condensed_qp`) and the DAQP path's cheap prediction use them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["StackedPrediction", "stacked_prediction"]


@dataclass(frozen=True)
class StackedPrediction:
    """X = S_x dx + S_u U + S_d d: the N predicted states of (26) as an affine map.

    With n states, m inputs and horizon N.

    Attributes
    ----------
    S_x : ndarray (N n, n)
        Free response [A_D; A_D^2; ...; A_D^N].
    S_u : ndarray (N n, N m)
        Forced response, block lower triangular with blocks A_D^(i-1-j) B_D (per N).
    S_d : ndarray (N n, n)
        Response to a constant disturbance d per step: blocks I + A_D + ... + A_D^(i-1).
    """

    S_x: np.ndarray
    S_u: np.ndarray
    S_d: np.ndarray


def stacked_prediction(A: np.ndarray, B: np.ndarray, horizon: int) -> StackedPrediction:
    """S_x, S_u, S_d of the prediction X = S_x dx + S_u U + S_d d of (26) over ``horizon`` steps.

    Parameters
    ----------
    A : ndarray (n, n)
        State matrix A_D of (26).
    B : ndarray (n, m)
        Input matrix B_D of (26) (per N).
    horizon : int
        N >= 1 (checked by the caller).

    Returns
    -------
    StackedPrediction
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
