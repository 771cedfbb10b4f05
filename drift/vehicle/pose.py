"""Position and heading of the car in the inertial frame (Fig. 8): psi' = gamma, X' = v_x cos psi - v_y sin psi and
Y' = v_x sin psi + v_y cos psi, integrated by the trapezoidal rule."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..reprs import short_repr
from .params import PAPER_PARAMS, VehicleParams

__all__ = ["Pose", "integrate_pose", "car_outline", "CAR_LENGTH", "CAR_WIDTH"]

CAR_LENGTH = 4.9
"""Body length drawn (m); a drawing size only."""
CAR_WIDTH = 1.85
"""Body width drawn (m)."""


@dataclass(frozen=True)
class Pose:
    """Path of the car in the inertial frame."""

    __repr__ = short_repr

    t: np.ndarray
    """Time (s), shape (n,)."""
    X: np.ndarray
    """Position of the centre of mass along X (m)."""
    Y: np.ndarray
    """Position of the centre of mass along Y (m)."""
    psi: np.ndarray
    """Heading (rad), 0 along +X."""
    beta: np.ndarray
    """Side-slip angle atan2(v_y, v_x) (rad)."""


def integrate_pose(states: np.ndarray, Ts: float, X0: float = 0.0, Y0: float = 0.0, psi0: float = 0.0) -> Pose:
    """Heading and position from the velocity states; ValueError for a non-finite or non-(n, 3) ``states`` or Ts <= 0.

    Parameters
    ----------
    states : ndarray (n, 3)
        [v_y, gamma, v_x] (m/s, rad/s, m/s) sampled every ``Ts``, e.g. ``ClosedLoopResult.x``.
    Ts : float (s)
    X0, Y0, psi0 : float, initial position (m) and heading (rad), default 0
    """
    x = np.asarray(states, dtype=float)
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"states must have shape (n, 3), got {x.shape}")
    if Ts is None or not Ts > 0:
        raise ValueError(f"sampling time Ts must be > 0, got {Ts!r}")
    if not np.all(np.isfinite(x)):
        raise ValueError("states contain non-finite values")
    vy, r, vx = x[:, 0], x[:, 1], x[:, 2]
    psi = psi0 + np.concatenate([[0.0], np.cumsum(0.5 * Ts * (r[1:] + r[:-1]))])
    dX = vx * np.cos(psi) - vy * np.sin(psi)
    dY = vx * np.sin(psi) + vy * np.cos(psi)
    X = X0 + np.concatenate([[0.0], np.cumsum(0.5 * Ts * (dX[1:] + dX[:-1]))])
    Y = Y0 + np.concatenate([[0.0], np.cumsum(0.5 * Ts * (dY[1:] + dY[:-1]))])
    return Pose(t=Ts * np.arange(len(x)), X=X, Y=Y, psi=psi, beta=np.arctan2(vy, vx))


def car_outline(
    X: float,
    Y: float,
    psi: float,
    params: VehicleParams = PAPER_PARAMS,
    length: float = CAR_LENGTH,
    width: float = CAR_WIDTH,
) -> np.ndarray:
    """Body polygon (5, 2) (m), rear left corner first, nose along psi (rad), axles l_f and l_r from (X, Y) (m).

    Parameters
    ----------
    X, Y, psi : float
    params : VehicleParams
    length, width : float (m), default :data:`CAR_LENGTH`, :data:`CAR_WIDTH`
    """
    over = max(0.5 * (length - params.wheelbase), 0.1)
    front, rear, half = params.lf + over, -(params.lr + over), 0.5 * width
    shoulder = front - 1.2 * half  # where the nose begins; the nose angle is about 80 degrees
    body = np.array([[rear, -half], [shoulder, -half], [front, 0.0], [shoulder, half], [rear, half]])
    c, s = np.cos(psi), np.sin(psi)
    return body @ np.array([[c, s], [-s, c]]) + np.array([X, Y])
