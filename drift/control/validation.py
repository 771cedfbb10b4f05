"""Argument checks shared by the controllers: matrices, weights, horizons, state deviations.

Each check returns the value as a float array (or int) and raises
:class:`ValueError` naming the argument and the bad value.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["require_matrix", "require_spd", "require_horizon", "deviation_vector", "finite_tuple"]


def require_matrix(name: str, M: Any, shape: tuple[int, int]) -> np.ndarray:
    """``M`` as a finite float array of ``shape``.

    Parameters
    ----------
    name : str
        Name used in the error message.
    M : array_like
        The matrix.
    shape : (int, int)
        Required shape.

    Returns
    -------
    ndarray

    Raises
    ------
    ValueError
        Wrong shape or non-finite entries.
    """
    M = np.asarray(M, dtype=float)
    if M.shape != tuple(shape):
        raise ValueError(f"{name} must have shape {tuple(shape)}, got {M.shape}")
    if not np.all(np.isfinite(M)):
        raise ValueError(f"{name} has non-finite entries: {M}")
    return M


def require_spd(name: str, M: Any, n: int) -> np.ndarray:
    """``M`` as a symmetric positive-definite n x n float array.

    Parameters
    ----------
    name : str
        Name used in the error message.
    M : array_like
        The matrix.
    n : int
        Required size.

    Returns
    -------
    ndarray (n, n)

    Raises
    ------
    ValueError
        Wrong shape, non-finite entries, not symmetric (relative 1e-10), or an
        eigenvalue <= 0.
    """
    M = require_matrix(name, M, (n, n))
    if not np.allclose(M, M.T, rtol=1e-10, atol=1e-12 * max(1.0, np.abs(M).max())):
        raise ValueError(f"{name} must be symmetric, got {M}")
    lam = np.linalg.eigvalsh(M)
    if lam[0] <= 0:
        raise ValueError(f"{name} must be positive definite; its smallest eigenvalue is {lam[0]:.6g}")
    return M


def require_horizon(horizon: Any) -> int:
    """The prediction horizon N as an int >= 1.

    Parameters
    ----------
    horizon : int
        Horizon N (samples).

    Returns
    -------
    int

    Raises
    ------
    ValueError
        Not an integer (a bool or a float with a fractional part included) or < 1.
    """
    if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or horizon < 1:
        raise ValueError(f"horizon must be an integer >= 1, got {horizon!r}")
    return int(horizon)


def deviation_vector(dx: Any) -> np.ndarray:
    """dx as a float 3-vector (m/s, rad/s, m/s).

    Parameters
    ----------
    dx : array_like (3,)
        State deviation x - x_ref.

    Returns
    -------
    ndarray (3,)

    Raises
    ------
    ValueError
        ``dx`` is not a finite 3-vector.
    """
    dx = np.asarray(dx, dtype=float)
    if dx.shape != (3,) or not np.isfinite(dx).all():
        raise ValueError(f"state deviation dx must be a finite 3-vector, got {dx!r}")
    return dx


def finite_tuple(values: Any, n: int, what: str) -> tuple[float, ...]:
    """``values`` as a tuple of n finite floats (hashable, for frozen descriptions of runs).

    Parameters
    ----------
    values : array_like
        n numbers.
    n : int
        Required length.
    what : str
        What the values are, used in the error message.

    Returns
    -------
    tuple of float

    Raises
    ------
    ValueError
        Not n numbers, or a non-finite one.
    """
    arr = np.asarray(values, dtype=float).reshape(-1)
    if arr.shape != (n,) or not np.isfinite(arr).all():
        raise ValueError(f"{what} must be {n} finite numbers, got {values!r}")
    return tuple(arr.tolist())
