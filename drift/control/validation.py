"""Argument checks shared by the controllers: each returns the checked value and raises ValueError naming it."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["require_matrix", "require_spd", "require_horizon", "deviation_vector", "finite_tuple"]


def require_matrix(name: str, M: Any, shape: tuple[int, int]) -> np.ndarray:
    """``M`` as a finite float array of ``shape``; ``name`` names it in the message.

    Parameters
    ----------
    name, M, shape : str, array_like, (int, int)
    """
    M = np.asarray(M, dtype=float)
    if M.shape != tuple(shape):
        raise ValueError(f"{name} must have shape {tuple(shape)}, got {M.shape}")
    if not np.all(np.isfinite(M)):
        raise ValueError(f"{name} has non-finite entries: {M}")
    return M


def require_spd(name: str, M: Any, n: int) -> np.ndarray:
    """``M`` as a symmetric (relative 1e-10) positive-definite n x n float array; ``name`` names it in the message.

    Parameters
    ----------
    name, M, n : str, array_like, int
    """
    M = require_matrix(name, M, (n, n))
    if not np.allclose(M, M.T, rtol=1e-10, atol=1e-12 * max(1.0, np.abs(M).max())):
        raise ValueError(f"{name} must be symmetric, got {M}")
    lam = np.linalg.eigvalsh(M)
    if lam[0] <= 0:
        raise ValueError(f"{name} must be positive definite; its smallest eigenvalue is {lam[0]:.6g}")
    return M


def require_horizon(horizon: Any) -> int:
    """The prediction horizon N (samples) as an int >= 1 (a bool or a float refused).

    Parameters
    ----------
    horizon : int
    """
    if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or horizon < 1:
        raise ValueError(f"horizon must be an integer >= 1, got {horizon!r}")
    return int(horizon)


def deviation_vector(dx: Any) -> np.ndarray:
    """``dx`` as a finite float 3-vector.

    Parameters
    ----------
    dx : array_like (3,)
    """
    dx = np.asarray(dx, dtype=float)
    if dx.shape != (3,) or not np.isfinite(dx).all():
        raise ValueError(f"state deviation dx must be a finite 3-vector, got {dx!r}")
    return dx


def finite_tuple(values: Any, n: int, what: str) -> tuple[float, ...]:
    """``values`` as a tuple of n finite floats (hashable, for frozen descriptions of runs); ``what`` names them.

    Parameters
    ----------
    values, n, what : array_like, int, str
    """
    arr = np.asarray(values, dtype=float).reshape(-1)
    if arr.shape != (n,) or not np.isfinite(arr).all():
        raise ValueError(f"{what} must be {n} finite numbers, got {values!r}")
    return tuple(arr.tolist())
