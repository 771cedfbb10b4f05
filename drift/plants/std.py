"""CommonRoad's single-track drift model (STD), ``vehicle_dynamics_std`` of ``commonroad-vehicle-models`` 3.0.2
(BSD; Althoff & Würsching, "CommonRoad: Vehicle Models", 2020), with a fixed-step RK4 integrator and its rear tire.
Unlike (1) it has a combined-slip Pacejka tire, load transfer, wheel spin, rear-wheel drive and steering-rate and
acceleration limits. ``x`` is an STD state (9,) (:data:`STD_STATES`), ``u`` an STD input [steering-angle velocity
(rad/s), longitudinal acceleration (m/s^2)], ``p`` a CommonRoad ``VehicleParameters`` (SI).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import vehiclemodels.utils.tire_model as tire_model
from vehiclemodels.parameters_vehicle1 import parameters_vehicle1
from vehiclemodels.parameters_vehicle2 import parameters_vehicle2
from vehiclemodels.parameters_vehicle3 import parameters_vehicle3
from vehiclemodels.vehicle_dynamics_std import vehicle_dynamics_std

from ..vehicle.model import SAMPLE_TIME

__all__ = [
    "STD_STATES",
    "STD_SUBSTEPS",
    "GRAVITY",
    "VEHICLES",
    "std_parameters",
    "std_rates",
    "std_step",
    "std_replay",
    "measured_state",
    "std_state",
    "RearTire",
    "std_rear_tire",
    "rear_longitudinal_force",
    "longitudinal_forces",
]

STD_STATES: tuple[str, ...] = ("X", "Y", "delta", "v", "psi", "psi_dot", "beta", "omega_f", "omega_r")
"""The 9 STD states: position (m, m), steering angle (rad), speed (m/s), yaw angle (rad), yaw rate (rad/s), sideslip
(rad) (both at the centre of gravity), front and rear wheel speeds (rad/s)."""

STD_SUBSTEPS = 10
"""RK4 sub-steps per sampling interval (h = 1 ms at T_s = 10 ms), enough for the stiff wheel-speed mode."""

GRAVITY = 9.81
"""Gravitational acceleration inside ``vehicle_dynamics_std`` (m/s^2)."""

_STD_V_MIN = 0.1  # m/s: vehicle_dynamics_std's v_min = v_s / 2 (slip angles 0, slip denominators floored)

VEHICLES = {
    "parameters_vehicle1": parameters_vehicle1,
    "parameters_vehicle2": parameters_vehicle2,
    "parameters_vehicle3": parameters_vehicle3,
}
"""The CommonRoad parameter sets of real cars (1: Ford Escort, 2: BMW 320i, 3: VW Vanagon), by name."""


def std_parameters(vehicle: str = "parameters_vehicle2") -> Any:
    """The CommonRoad parameters of one of :data:`VEHICLES` (BMW 320i by default); ValueError for another name.

    Parameters
    ----------
    vehicle : str
    """
    if vehicle not in VEHICLES:
        raise ValueError(f"vehicle must be one of {tuple(VEHICLES)}, got {vehicle!r}")
    return VEHICLES[vehicle]()


def std_rates(x: Sequence[float], u: Sequence[float], p: Any) -> np.ndarray:
    """dx/dt (9,) of the STD, on a copy of ``x`` (the raw function clips its argument's wheel speeds in place).

    Parameters
    ----------
    x, u, p
        Module docstring.
    """
    return np.array(vehicle_dynamics_std([float(v) for v in x], [float(u[0]), float(u[1])], p), dtype=float)


def _check_steps(Ts: float, n_sub: int) -> None:
    if not Ts > 0:
        raise ValueError(f"Ts must be > 0, got {Ts!r}")
    if isinstance(n_sub, bool) or int(n_sub) != n_sub or n_sub < 1:
        raise ValueError(f"n_sub must be an integer >= 1, got {n_sub!r}")


def std_step(x: Sequence[float], u: Sequence[float], p: Any, Ts: float = SAMPLE_TIME, n_sub: int = STD_SUBSTEPS):
    """The STD state (9,) after ``Ts`` (s, > 0) by ``n_sub`` (>= 1) RK4 sub-steps, the input held; ValueError for an
    argument out of range or of the wrong size.

    Parameters
    ----------
    x, u, p
        Module docstring.
    Ts : float
    n_sub : int
    """
    _check_steps(Ts, n_sub)
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    if x.shape != (9,) or u.shape != (2,):
        raise ValueError(f"x must have 9 components and u 2, got shapes {x.shape} and {u.shape}")
    h = Ts / int(n_sub)
    for _ in range(int(n_sub)):
        k1 = std_rates(x, u, p)
        k2 = std_rates(x + h / 2 * k1, u, p)
        k3 = std_rates(x + h / 2 * k2, u, p)
        k4 = std_rates(x + h * k3, u, p)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def std_replay(
    x0: Sequence[float], u: Sequence[Sequence[float]], p: Any, Ts: float = SAMPLE_TIME, n_sub: int = STD_SUBSTEPS
) -> np.ndarray:
    """The STD states (n + 1, 9) from ``x0`` under the inputs ``u`` (n, 2): the replay of a run in ``results.json``.

    Parameters
    ----------
    x0, u, p, Ts, n_sub
        As for :func:`std_step`; ValueError if ``u`` is not of shape (n, 2).
    """
    u = np.asarray(u, dtype=float)
    if u.ndim != 2 or u.shape[1] != 2:
        raise ValueError(f"u must have shape (n, 2), got {u.shape}")
    xs = [np.asarray(x0, dtype=float)]
    for uk in u:
        xs.append(std_step(xs[-1], uk, p, Ts, n_sub))
    return np.array(xs)


def measured_state(x: Sequence[float]) -> np.ndarray:
    """The paper's state [v_y, gamma, v_x] = [v sin(beta), psi_dot, v cos(beta)] (..., 3) of STD states (..., 9).

    Parameters
    ----------
    x : array_like (..., 9)
    """
    x = np.asarray(x, dtype=float)
    v, r, beta = x[..., 3], x[..., 5], x[..., 6]
    return np.stack([v * np.sin(beta), r, v * np.cos(beta)], axis=-1)


def std_state(
    x3: Sequence[float], delta: float, omega_f: float, omega_r: float, pose: Sequence[float] = (0.0, 0.0, 0.0)
) -> np.ndarray:
    """The STD state (9,) of a 3-DOF state, a steering angle, wheel speeds and a pose; ValueError for v_x <= 0 or a
    negative wheel speed.

    Parameters
    ----------
    x3 : 3 floats (m/s, rad/s, m/s)
    delta, omega_f, omega_r : float (rad, rad/s, rad/s)
    pose : 3 floats (m, m, rad)
    """
    vy, r, vx = (float(v) for v in x3)
    if not vx > 0 or omega_f < 0 or omega_r < 0:
        raise ValueError(f"need v_x > 0 and wheel speeds >= 0, got v_x={vx!r}, omega=({omega_f!r}, {omega_r!r})")
    X, Y, psi = (float(v) for v in pose)
    return np.array([X, Y, delta, np.hypot(vx, vy), psi, r, np.arctan2(vy, vx), omega_f, omega_r], dtype=float)


@dataclass(frozen=True)
class RearTire:
    """The STD's rear tire at a state and an acceleration input (:func:`std_rear_tire`)."""

    alpha: float
    """Slip angle (rad)."""
    ground_speed: float
    """Speed of the wheel centre u_wr = max(0, v cos beta) (m/s)."""
    load: float
    """Vertical load F_zr = m (a h_s + g l_f) / (l_f + l_r) (N)."""
    slip: float
    """Longitudinal slip s = 1 - R_w omega_r / max(u_wr, 0.1) (-, negative when the wheel spins)."""
    Fx: float
    """Combined-slip longitudinal force (N)."""
    Fy: float
    """Combined-slip lateral force (N)."""


def _rear_slip_angle(x: Sequence[float], p: Any) -> float:
    v, r, beta = float(x[3]), float(x[5]), float(x[6])
    return math.atan((v * math.sin(beta) - r * p.b) / (v * math.cos(beta))) if v > _STD_V_MIN else 0.0


def _rear_load(a: float, p: Any) -> float:
    return p.m * (a * p.h_s + GRAVITY * p.a) / (p.a + p.b)


def rear_longitudinal_force(slip: float, alpha: float, load: float, p: Any) -> float:
    """The STD's combined-slip longitudinal tire force (N) at camber 0 (``formula_longitudinal_comb``).

    Parameters
    ----------
    slip, alpha, load : float (-, rad, N)
        Longitudinal slip (negative when driven), slip angle, vertical load.
    p : VehicleParameters
    """
    f0 = tire_model.formula_longitudinal(slip, 0, load, p.tire)
    return float(tire_model.formula_longitudinal_comb(slip, alpha, f0, p.tire))


def longitudinal_forces(slips: np.ndarray, alpha: float, load: float, p: Any) -> np.ndarray:
    """:func:`rear_longitudinal_force` (n,) at many slips at once, the same formulas in numpy.

    Parameters
    ----------
    slips : array_like (n,)
    alpha, load, p
        As for :func:`rear_longitudinal_force`.
    """
    t = p.tire
    kappa = -np.asarray(slips, dtype=float) + t.p_hx1
    d = t.p_dx1 * load
    b = load * t.p_kx1 / (t.p_cx1 * d)
    bk = b * kappa
    f0 = d * np.sin(t.p_cx1 * np.arctan(bk - t.p_ex1 * (bk - np.arctan(bk))) + load * t.p_vx1)
    b_a = t.r_bx1 * np.cos(np.arctan(t.r_bx2 * np.asarray(slips, dtype=float)))
    bs = b_a * t.r_hx1
    ba = b_a * (alpha + t.r_hx1)
    shift = np.cos(t.r_cx1 * np.arctan(bs - t.r_ex1 * (bs - np.arctan(bs))))
    return f0 / shift * np.cos(t.r_cx1 * np.arctan(ba - t.r_ex1 * (ba - np.arctan(ba))))


def std_rear_tire(x: Sequence[float], a: float, p: Any) -> RearTire:
    """The STD's rear tire at ``x``.

    Parameters
    ----------
    x, p
        Module docstring.
    a : float
        Acceleration input after the STD's limits (m/s^2); it sets the load transfer.
    """
    alpha = _rear_slip_angle(x, p)
    load = _rear_load(a, p)
    ground = max(0.0, float(x[3]) * math.cos(float(x[6])))
    slip = 1.0 - p.R_w * float(x[8]) / max(ground, _STD_V_MIN)
    f0 = tire_model.formula_lateral(alpha, 0, load, p.tire)
    fy = tire_model.formula_lateral_comb(slip, alpha, 0, f0[1], load, f0[0], p.tire)
    return RearTire(alpha, ground, load, slip, rear_longitudinal_force(slip, alpha, load, p), float(fy))
