"""Position and posture of the car in the inertial frame (Fig. 8).

The 3-DOF model (1) has no position states.  They follow from the velocities
by integrating the kinematics in the inertial frame,

    psi' = gamma,
    X'   = v_x cos(psi) - v_y sin(psi),
    Y'   = v_x sin(psi) + v_y cos(psi),

with the trapezoidal rule on the sampled closed-loop states (sampling time
T_s).  :func:`car_outline` gives the body as a polygon whose acute nose shows
the heading, as in the paper's Fig. 8 (drawn by :mod:`drift.plots.vehicle_motion`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .params import PAPER_PARAMS, VehicleParams

__all__ = ["Pose", "integrate_pose", "car_outline", "CAR_LENGTH", "CAR_WIDTH"]

CAR_LENGTH = 4.9
"""Overall body length of the E-class sedan drawn (m); a drawing size only."""
CAR_WIDTH = 1.85
"""Body width drawn (m)."""


@dataclass(frozen=True)
class Pose:
    """Trajectory of the car in the inertial frame.

    Attributes
    ----------
    t : ndarray (n,)
        Time (s).
    X, Y : ndarray (n,)
        Position of the centre of mass (m).
    psi : ndarray (n,)
        Heading angle (rad), 0 along +X.
    beta : ndarray (n,)
        Side-slip angle atan2(v_y, v_x) of the velocity in the body frame (rad).
    """

    t: np.ndarray
    X: np.ndarray
    Y: np.ndarray
    psi: np.ndarray
    beta: np.ndarray


def integrate_pose(states: np.ndarray, Ts: float, X0: float = 0.0, Y0: float = 0.0, psi0: float = 0.0) -> Pose:
    """Heading and position from the velocity states (trapezoidal rule).

    Parameters
    ----------
    states : ndarray (n, 3)
        Absolute states [v_y, gamma, v_x] (m/s, rad/s, m/s) sampled every Ts,
        e.g. ``ClosedLoopResult.x`` (:meth:`drift.simulation.ClosedLoopResult.pose`
        calls this function).
    Ts : float
        Sampling time (s), > 0.
    X0, Y0 : float
        Initial position (m).
    psi0 : float
        Initial heading (rad).

    Returns
    -------
    Pose

    Raises
    ------
    ValueError
        ``states`` is not (n, 3) or not finite, or ``Ts`` is not > 0.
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
    """Body polygon (5, 2) with an acute nose pointing along the heading psi (rad).

    The centre of mass sits l_f behind the front axle and l_r ahead of the
    rear axle; the overhangs share the remaining length equally.

    Parameters
    ----------
    X, Y : float
        Position of the centre of mass (m).
    psi : float
        Heading angle (rad).
    params : VehicleParams
        Vehicle whose l_f and l_r place the axles.
    length, width : float
        Body size drawn (m).

    Returns
    -------
    ndarray (5, 2)
        Corners of the body (m), rear left first.
    """
    over = max(0.5 * (length - params.wheelbase), 0.1)
    front, rear, half = params.lf + over, -(params.lr + over), 0.5 * width
    shoulder = front - 1.2 * half  # where the nose begins; the nose angle is about 80 degrees
    body = np.array([[rear, -half], [shoulder, -half], [front, 0.0], [shoulder, half], [rear, half]])
    c, s = np.cos(psi), np.sin(psi)
    return body @ np.array([[c, s], [-s, c]]) + np.array([X, Y])
