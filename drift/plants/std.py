"""CommonRoad's single-track drift model (STD): its state, its fixed-step RK4 integrator, its rear tire.

The plant is ``vehiclemodels.vehicle_dynamics_std`` of the ``commonroad-vehicle-models`` package (BSD,
version 3.0.2; Althoff & Würsching, "CommonRoad: Vehicle Models", 2020), called as it is.  Unlike the 3-DOF
model (1) it has a combined-slip Pacejka tire, load transfer from the acceleration input, wheel-spin
dynamics, rear-wheel drive, and steering-rate and acceleration limits.

State and input
    The STD state has 9 components (:data:`STD_STATES`): position X, Y (m), front steering angle delta (rad),
    speed v at the centre of gravity (m/s), yaw angle psi (rad), yaw rate (rad/s), sideslip beta at the
    centre of gravity (rad), front and rear wheel speeds (rad/s).  Its input (:data:`STD_INPUTS`) is the
    steering-angle velocity (rad/s) and the longitudinal acceleration (m/s^2).  The controllers of ``drift``
    measure the 3-DOF state of the paper at the centre of gravity, v_y = v sin(beta), gamma = psi_dot,
    v_x = v cos(beta) (:func:`measured_state`).

Integrator
    Fixed-step classical RK4 with the input held over the sampling interval T_s = 10 ms, in ``n_sub`` equal
    sub-steps (:data:`STD_SUBSTEPS` = 10, h = 1 ms; :func:`std_step`).  The stiffest mode is the wheel
    speed, with eigenvalue -R_w^2 (dF_x/ds) / (I_y_w u_w): at small slip (dF_x/ds about 1e5 N) about
    -400 1/s, so h = 1 ms keeps |h lambda| <= 0.4, well inside RK4's stability interval (2.78); at the
    spinning rear wheel of the drift the slope is about 1.5e3 N and the mode is slow, about -6 1/s.
    Anyone can replay a recorded input sequence with :func:`std_replay` (or the same loop around the raw
    function) and get the recorded final state.

Rear tire (:func:`std_rear_tire`)
    The rear tire's slip angle, longitudinal slip, vertical load and combined-slip forces as
    ``vehicle_dynamics_std`` computes them, for the actuator layer (:mod:`drift.plants.actuator`) and the
    diagnostics of the closed loop.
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
    "STD_INPUTS",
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
"""The 9 states of ``vehicle_dynamics_std`` (commonroad-vehicle-models 3.0.2), in order: position (m, m),
steering angle (rad), speed at the centre of gravity (m/s), yaw angle (rad), yaw rate (rad/s), sideslip at the
centre of gravity (rad), front and rear wheel speeds (rad/s)."""

STD_INPUTS: tuple[str, str] = ("steering_velocity", "acceleration")
"""The 2 inputs of ``vehicle_dynamics_std``: steering-angle velocity (rad/s), longitudinal acceleration (m/s^2)."""

STD_SUBSTEPS = 10
"""RK4 sub-steps per sampling interval T_s (h = T_s / 10 = 1 ms; the module docstring gives the reason)."""

GRAVITY = 9.81
"""Gravitational acceleration inside ``vehicle_dynamics_std`` (m/s^2)."""

_STD_V_MIN = 0.1
"""Speed (m/s) below which ``vehicle_dynamics_std`` sets the slip angles to 0 and floors the wheel-slip
denominators (its ``v_min = v_s / 2``)."""

VEHICLES = {
    "parameters_vehicle1": parameters_vehicle1,
    "parameters_vehicle2": parameters_vehicle2,
    "parameters_vehicle3": parameters_vehicle3,
}
"""The CommonRoad parameter sets of real cars (1: Ford Escort, 2: BMW 320i, 3: VW Vanagon), by name."""


def std_parameters(vehicle: str = "parameters_vehicle2") -> Any:
    """The CommonRoad parameters of one of :data:`VEHICLES`.

    Parameters
    ----------
    vehicle : str
        ``"parameters_vehicle1"``, ``"parameters_vehicle2"`` (BMW 320i) or ``"parameters_vehicle3"``.

    Returns
    -------
    vehiclemodels.vehicle_parameters.VehicleParameters
        A dataclass (SI units: m, kg, kg m^2, rad); variants with :func:`dataclasses.replace`.

    Raises
    ------
    ValueError
        An unknown vehicle name.
    """
    if vehicle not in VEHICLES:
        raise ValueError(f"vehicle must be one of {tuple(VEHICLES)}, got {vehicle!r}")
    return VEHICLES[vehicle]()


def std_rates(x: Sequence[float], u: Sequence[float], p: Any) -> np.ndarray:
    """Right-hand side of the STD, ``vehicle_dynamics_std(x, u, p)``, on a copy of ``x``.

    The raw function clips the wheel speeds of the list it is given in place; a copy keeps the caller's
    state untouched.

    Parameters
    ----------
    x : sequence of 9 floats
        STD state (:data:`STD_STATES`).
    u : sequence of 2 floats
        STD input (:data:`STD_INPUTS`): steering velocity (rad/s), acceleration (m/s^2).
    p : VehicleParameters
        CommonRoad parameters.

    Returns
    -------
    ndarray (9,)
        dx/dt in the units of :data:`STD_STATES` per second.
    """
    return np.array(vehicle_dynamics_std([float(v) for v in x], [float(u[0]), float(u[1])], p), dtype=float)


def _check_steps(Ts: float, n_sub: int) -> None:
    if not Ts > 0:
        raise ValueError(f"Ts must be > 0, got {Ts!r}")
    if isinstance(n_sub, bool) or int(n_sub) != n_sub or n_sub < 1:
        raise ValueError(f"n_sub must be an integer >= 1, got {n_sub!r}")


def std_step(x: Sequence[float], u: Sequence[float], p: Any, Ts: float = SAMPLE_TIME, n_sub: int = STD_SUBSTEPS):
    """One sampling interval of the STD: ``n_sub`` classical RK4 sub-steps of Ts / n_sub, input held.

    Parameters
    ----------
    x : sequence of 9 floats
        STD state at the start (:data:`STD_STATES`).
    u : sequence of 2 floats
        STD input held over the interval (:data:`STD_INPUTS`).
    p : VehicleParameters
        CommonRoad parameters.
    Ts : float
        Sampling interval (s), > 0.
    n_sub : int
        RK4 sub-steps, >= 1.

    Returns
    -------
    ndarray (9,)
        STD state at the end of the interval.

    Raises
    ------
    ValueError
        ``Ts`` not > 0, ``n_sub`` < 1, or ``x`` / ``u`` of the wrong size.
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
    """The STD trajectory from ``x0`` under an input sequence (:func:`std_step` per row of ``u``).

    Parameters
    ----------
    x0 : sequence of 9 floats
        Initial STD state.
    u : array_like (n, 2)
        STD inputs, one row per sampling interval.
    p : VehicleParameters
        CommonRoad parameters.
    Ts : float
        Sampling interval (s).
    n_sub : int
        RK4 sub-steps per interval.

    Returns
    -------
    ndarray (n + 1, 9)
        The states, from ``x0``.

    Raises
    ------
    ValueError
        ``u`` is not of shape (n, 2), or as :func:`std_step`.
    """
    u = np.asarray(u, dtype=float)
    if u.ndim != 2 or u.shape[1] != 2:
        raise ValueError(f"u must have shape (n, 2), got {u.shape}")
    xs = [np.asarray(x0, dtype=float)]
    for uk in u:
        xs.append(std_step(xs[-1], uk, p, Ts, n_sub))
    return np.array(xs)


def measured_state(x: Sequence[float]) -> np.ndarray:
    """The 3-DOF state [v_y, gamma, v_x] of the paper measured on an STD state, at the centre of gravity.

    Parameters
    ----------
    x : array_like (..., 9)
        STD states (:data:`STD_STATES`).

    Returns
    -------
    ndarray (..., 3)
        v_y = v sin(beta) (m/s), gamma = psi_dot (rad/s), v_x = v cos(beta) (m/s).
    """
    x = np.asarray(x, dtype=float)
    v, r, beta = x[..., 3], x[..., 5], x[..., 6]
    return np.stack([v * np.sin(beta), r, v * np.cos(beta)], axis=-1)


def std_state(
    x3: Sequence[float], delta: float, omega_f: float, omega_r: float, pose: Sequence[float] = (0.0, 0.0, 0.0)
) -> np.ndarray:
    """The STD state of a 3-DOF state [v_y, gamma, v_x], a steering angle and wheel speeds.

    Parameters
    ----------
    x3 : sequence of 3 floats
        [v_y (m/s), gamma (rad/s), v_x (m/s)], v_x > 0.
    delta : float
        Front steering angle (rad).
    omega_f, omega_r : float
        Front and rear wheel speeds (rad/s), >= 0.
    pose : 3 floats
        X (m), Y (m), psi (rad).

    Returns
    -------
    ndarray (9,)
        The STD state (:data:`STD_STATES`).

    Raises
    ------
    ValueError
        v_x <= 0 or a negative wheel speed.
    """
    vy, r, vx = (float(v) for v in x3)
    if not vx > 0 or omega_f < 0 or omega_r < 0:
        raise ValueError(f"need v_x > 0 and wheel speeds >= 0, got v_x={vx!r}, omega=({omega_f!r}, {omega_r!r})")
    X, Y, psi = (float(v) for v in pose)
    return np.array([X, Y, delta, np.hypot(vx, vy), psi, r, np.arctan2(vy, vx), omega_f, omega_r], dtype=float)


@dataclass(frozen=True)
class RearTire:
    """The STD's rear tire at a state and an acceleration input (:func:`std_rear_tire`).

    Attributes
    ----------
    alpha : float
        Slip angle (rad).
    ground_speed : float
        Longitudinal speed of the wheel centre u_wr = max(0, v cos beta) (m/s).
    load : float
        Vertical load F_zr = m (a h_s + g l_f) / (l_f + l_r) (N).
    slip : float
        Longitudinal slip s = 1 - R_w omega_r / max(u_wr, 0.1) (-, negative when the wheel spins).
    Fx, Fy : float
        Combined-slip longitudinal and lateral forces (N).
    """

    alpha: float
    ground_speed: float
    load: float
    slip: float
    Fx: float
    Fy: float


def _rear_slip_angle(x: Sequence[float], p: Any) -> float:
    v, r, beta = float(x[3]), float(x[5]), float(x[6])
    return math.atan((v * math.sin(beta) - r * p.b) / (v * math.cos(beta))) if v > _STD_V_MIN else 0.0


def _rear_load(a: float, p: Any) -> float:
    return p.m * (a * p.h_s + GRAVITY * p.a) / (p.a + p.b)


def rear_longitudinal_force(slip: float, alpha: float, load: float, p: Any) -> float:
    """The STD's combined-slip longitudinal force of a tire (N), camber 0.

    Parameters
    ----------
    slip : float
        Longitudinal slip s (-), CommonRoad's sign: negative when driven.
    alpha : float
        Slip angle (rad).
    load : float
        Vertical load (N).
    p : VehicleParameters
        CommonRoad parameters (their ``tire``).

    Returns
    -------
    float
        ``formula_longitudinal_comb`` of ``formula_longitudinal`` (N).
    """
    f0 = tire_model.formula_longitudinal(slip, 0, load, p.tire)
    return float(tire_model.formula_longitudinal_comb(slip, alpha, f0, p.tire))


def longitudinal_forces(slips: np.ndarray, alpha: float, load: float, p: Any) -> np.ndarray:
    """:func:`rear_longitudinal_force` at many slips at once (N), the same formulas in numpy.

    ``formula_longitudinal`` and ``formula_longitudinal_comb`` of ``vehiclemodels.utils.tire_model`` at
    camber 0 (pure slip, then the combined-slip weight); the test suite checks them against the package.

    Parameters
    ----------
    slips : array_like (n,)
        Longitudinal slips (-), CommonRoad's sign.
    alpha : float
        Slip angle (rad).
    load : float
        Vertical load (N).
    p : VehicleParameters
        CommonRoad parameters (their ``tire``).

    Returns
    -------
    ndarray (n,)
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
    """The rear tire of ``vehicle_dynamics_std`` at the STD state ``x`` under the acceleration input ``a``.

    Parameters
    ----------
    x : sequence of 9 floats
        STD state (:data:`STD_STATES`).
    a : float
        Acceleration input after the STD's own limits (m/s^2): it sets the load transfer.
    p : VehicleParameters
        CommonRoad parameters.

    Returns
    -------
    RearTire
    """
    alpha = _rear_slip_angle(x, p)
    load = _rear_load(a, p)
    ground = max(0.0, float(x[3]) * math.cos(float(x[6])))
    slip = 1.0 - p.R_w * float(x[8]) / max(ground, _STD_V_MIN)
    f0 = tire_model.formula_lateral(alpha, 0, load, p.tire)
    fy = tire_model.formula_lateral_comb(slip, alpha, 0, f0[1], load, f0[0], p.tire)
    return RearTire(alpha, ground, load, slip, rear_longitudinal_force(slip, alpha, load, p), float(fy))
