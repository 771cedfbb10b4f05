"""The 3-DOF bicycle model (1), as the physical car and as the controlled system (6), and its RK4 map (11).

The car has the inputs (delta_f, F_xr) and its front force from the tire (2a), (3a); the controlled system (6) has
u = [F_yf, F_xr] (N) and recovers delta_f by the inverse tire (5). States x = [v_y, gamma, v_x] (m/s, rad/s, m/s),
v_x > 0, and inputs lie on the last axis of NumPy arrays of any leading shape, or are CasADi symbols.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ..errors import DomainError
from ._ops import ops_for
from .params import PAPER_PARAMS, VehicleParams
from .tire import (
    REAR_LIMITS,
    RearLimit,
    front_lateral_force,
    rear_lateral_force,
    slip_angles,
    steering_from_front_force,
)

__all__ = ["VehicleModel", "rk4_step", "SAMPLE_TIME"]

SAMPLE_TIME = 0.01
"""Sampling time T_s of the controlled system (11) (s)."""


def _rates(
    vy: Any, r: Any, vx: Any, Fyf: Any, delta: Any, Fxr: Any, p: VehicleParams, rear_limit: RearLimit
) -> tuple[Any, Any, Any]:
    """Right-hand side of eq. (1) given the front force and the steering angle."""
    ops = ops_for(vy, r, vx, Fyf, delta, Fxr)
    _, alpha_r = slip_angles(vy, r, vx, delta, p)
    Fyr = rear_lateral_force(alpha_r, Fxr, p, rear_limit)
    air = p.air_factor * (vx**2 + vy**2)
    cd, sd = ops.cos(delta), ops.sin(delta)
    dvy = (Fyf * cd + Fyr - p.C_y * air) / p.m - vx * r
    dr = (Fyf * p.lf * cd - Fyr * p.lr) / p.Iz
    dvx = (Fxr - Fyf * sd - p.C_x * air) / p.m + vy * r
    return dvy, dr, dvx


def _check_state(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.shape[-1:] != (3,):
        raise ValueError(f"state must have last dimension 3 [v_y, gamma, v_x], got shape {x.shape}")
    finite = np.isfinite(x)
    if not finite.all():
        bad = x[~finite.all(axis=-1)][0]
        raise DomainError(f"state is not finite: {bad}")
    vx = x[..., 2]
    if (vx <= 0).any():
        bad = vx[vx <= 0].flat[0]
        raise DomainError(f"longitudinal velocity v_x = {bad:.6g} m/s is not > 0; the model (3) needs v_x > 0")
    return x


def _check_finite(name: str, value: np.ndarray) -> np.ndarray:
    value = np.asarray(value, dtype=float)
    finite = np.isfinite(value)
    if not finite.all():
        raise DomainError(f"{name} is not finite: {value[~finite].flat[0]}")
    return value


def rk4_step(rhs: Callable[[Any, Any], Any], x: Any, u: Any, Ts: float) -> Any:
    """One classical Runge-Kutta step of length ``Ts`` (s), ``u`` held, for x' = rhs(x, u), eq. (11).

    Parameters
    ----------
    rhs : callable
        ``rhs(x, u) -> xdot``, of the shape and kind of ``x``.
    x, u : NumPy or CasADi values
    Ts : float
    """
    k1 = rhs(x, u)
    k2 = rhs(x + Ts / 2 * k1, u)
    k3 = rhs(x + Ts / 2 * k2, u)
    k4 = rhs(x + Ts * k3, u)
    return x + Ts / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


@dataclass(frozen=True)
class VehicleModel:
    """3-DOF vehicle model (1) with Magic Formula tires and air resistance.

    TypeError for a ``params`` not VehicleParams, ValueError for an unknown ``rear_limit``. The NumPy methods raise
    ValueError for a bad last dimension, :class:`~drift.errors.DomainError` for a non-finite state, input, or v_x <= 0.

    Parameters
    ----------
    params : VehicleParams
    rear_limit : {"none", "scale", "clip", "smooth_clip"}
        Reading of the rear friction circle (4c) (:mod:`drift.vehicle.tire`).
    """

    params: VehicleParams = PAPER_PARAMS
    rear_limit: RearLimit = "clip"

    def __post_init__(self) -> None:
        if not isinstance(self.params, VehicleParams):
            raise TypeError(f"params must be VehicleParams, got {type(self.params).__name__}")
        if self.rear_limit not in REAR_LIMITS:
            raise ValueError(f"rear_limit must be one of {REAR_LIMITS}, got {self.rear_limit!r}")

    # ------------------------------------------------------------------ physical car
    def front_force(self, x: np.ndarray, delta: Any) -> np.ndarray:
        """Front lateral force F_yf (N) of the car at states ``x`` and steering angle ``delta`` (rad), eqs. (2a), (3a).

        Parameters
        ----------
        x : ndarray (..., 3)
        delta : float or ndarray (...)
        """
        x = _check_state(x)
        alpha_f, _ = slip_angles(x[..., 0], x[..., 1], x[..., 2], np.asarray(delta, dtype=float), self.params)
        return front_lateral_force(alpha_f, self.params)

    def car_rates(self, x: np.ndarray, delta: Any, Fxr: Any) -> np.ndarray:
        """Derivative (..., 3) of the car, eq. (1) with the front force of the tire (2a).

        Parameters
        ----------
        x : ndarray (..., 3)
        delta, Fxr : float or ndarray (...), delta_f (rad) and F_xr (N)
        """
        x = _check_state(x)
        delta = _check_finite("delta_f", delta)
        Fxr = _check_finite("F_xr", Fxr)
        return np.stack(self._car_rates(x[..., 0], x[..., 1], x[..., 2], delta, Fxr), axis=-1)

    def _car_rates(self, vy: Any, r: Any, vx: Any, delta: Any, Fxr: Any) -> tuple[Any, Any, Any]:
        p = self.params
        alpha_f, _ = slip_angles(vy, r, vx, delta, p)
        return _rates(vy, r, vx, front_lateral_force(alpha_f, p), delta, Fxr, p, self.rear_limit)

    # ------------------------------------------------------------ controlled system
    def steering(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Steering angle delta_f (rad) that realizes u = [F_yf, F_xr] at states x, eq. (5b).

        Parameters
        ----------
        x : ndarray (..., 3)
        u : ndarray (..., 2), of which only F_yf is used
        """
        x = _check_state(x)
        u = _check_finite("input u", u)
        return steering_from_front_force(x[..., 0], x[..., 1], x[..., 2], u[..., 0], self.params)

    def rates(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Derivative F(x, u) (..., 3) of the controlled system (6).

        Parameters
        ----------
        x : ndarray (..., 3)
        u : ndarray (..., 2)
            |F_yf| > mu F_zf holds the front tire at its peak (:func:`~drift.vehicle.tire.front_slip_from_force`).
        """
        x = _check_state(x)
        u = _check_finite("input u", u)
        if u.shape[-1:] != (2,):
            raise ValueError(f"input must have last dimension 2 [F_yf, F_xr], got shape {u.shape}")
        return np.stack(self._rates(x[..., 0], x[..., 1], x[..., 2], u[..., 0], u[..., 1]), axis=-1)

    def _rates(self, vy: Any, r: Any, vx: Any, Fyf: Any, Fxr: Any) -> tuple[Any, Any, Any]:
        p = self.params
        delta = steering_from_front_force(vy, r, vx, Fyf, p)
        return _rates(vy, r, vx, Fyf, delta, Fxr, p, self.rear_limit)

    # ----------------------------------------------------------------- CasADi forms
    def casadi_rates(self) -> ca.Function:
        """CasADi SX function ``F(x[3], u[2]) -> xdot[3]`` of the controlled system (6), without domain checks."""
        x, u = ca.SX.sym("x", 3), ca.SX.sym("u", 2)
        xdot = ca.vertcat(*self._rates(x[0], x[1], x[2], u[0], u[1]))
        return ca.Function("F", [x, u], [xdot], ["x", "u"], ["xdot"])

    def casadi_car_rates(self) -> ca.Function:
        """CasADi SX function ``F_car(x[3], w[2]) -> xdot[3]`` of the car, w = [delta_f (rad), F_xr (N)]."""
        x, w = ca.SX.sym("x", 3), ca.SX.sym("w", 2)
        xdot = ca.vertcat(*self._car_rates(x[0], x[1], x[2], w[0], w[1]))
        return ca.Function("F_car", [x, w], [xdot], ["x", "w"], ["xdot"])

    def casadi_step(self, Ts: float = SAMPLE_TIME) -> ca.Function:
        """CasADi function ``f(x[3], u[2]) -> x_next[3]``, one RK4 step of (6) of length ``Ts`` (s), eq. (11).

        Parameters
        ----------
        Ts : float
        """
        F = self.casadi_rates()
        x, u = ca.SX.sym("x", 3), ca.SX.sym("u", 2)
        return ca.Function("f", [x, u], [rk4_step(lambda a, b: F(a, b), x, u, Ts)], ["x", "u"], ["x_next"])

    # ------------------------------------------------------------- discrete (NumPy)
    def step(self, x: np.ndarray, u: np.ndarray, Ts: float = SAMPLE_TIME) -> np.ndarray:
        """One RK4 step x(k+1) = f(x(k), u(k)) of (6), eq. (11); ValueError for Ts <= 0, else raises as :meth:`rates`.

        Parameters
        ----------
        x : ndarray (..., 3)
        u : ndarray (..., 2)
        Ts : float (s)
        """
        if not Ts > 0:
            raise ValueError(f"sampling time Ts must be > 0, got {Ts!r}")
        u = np.asarray(u, dtype=float)
        x = np.asarray(x, dtype=float)
        if x.shape == (3,) and u.shape == (2,):
            return self._scalar_step(x, u, float(Ts))
        return rk4_step(self.rates, x, u, Ts)

    def _scalar_step(self, x: np.ndarray, u: np.ndarray, Ts: float) -> np.ndarray:
        """:meth:`step` of one state on Python floats (``_ops.MATH``)."""
        Fyf, Fxr = (float(v) for v in _check_finite("input u", u))

        def rates(s: tuple[float, float, float]) -> tuple[float, float, float]:
            vy, r, vx = s
            if not (math.isfinite(vy) and math.isfinite(r) and math.isfinite(vx)):
                raise DomainError(f"state is not finite: {np.array(s)}")
            if not vx > 0:
                raise DomainError(f"longitudinal velocity v_x = {vx:.6g} m/s is not > 0; the model (3) needs v_x > 0")
            return self._rates(vy, r, vx, Fyf, Fxr)

        s0 = tuple(float(v) for v in x)
        k1 = rates(s0)
        k2 = rates(tuple(a + Ts / 2 * b for a, b in zip(s0, k1)))
        k3 = rates(tuple(a + Ts / 2 * b for a, b in zip(s0, k2)))
        k4 = rates(tuple(a + Ts * b for a, b in zip(s0, k3)))
        return np.array([a + Ts / 6 * (b + 2 * c + 2 * d + e) for a, b, c, d, e in zip(s0, k1, k2, k3, k4)])
