"""The 3-DOF bicycle model, eq. (1), in its two forms, and its discretization.

* The **physical car** has the steering angle and the drive force as inputs,
  ``(x, delta_f, F_xr)``; the front force comes from the tire (2a), (3a).
  It is used for equilibria and the phase plane.
* The **controlled system** (6) has the force input ``u = [F_yf, F_xr]``; the
  steering angle that realizes F_yf is recovered from the inverse tire (5).

Both forms call one implementation of eq. (1), :func:`_rates`, which runs on
NumPy arrays (vectorized over any leading shape) or on CasADi symbols.  States
are ``x = [v_y, gamma, v_x]`` (m/s, rad/s, m/s) on the last axis; inputs are
``u = [F_yf, F_xr]`` (N).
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
    """One classical Runge-Kutta step of length Ts (s) for x' = rhs(x, u), eq. (11).

    Works on NumPy arrays and on CasADi expressions alike.

    Parameters
    ----------
    rhs : callable
        Right-hand side ``rhs(x, u) -> xdot``, of the same shape and kind as ``x``.
    x : array or CasADi expression
        State at the start of the step.
    u : any
        Input, held over the step and passed unchanged to ``rhs``.
    Ts : float
        Step length (s).

    Returns
    -------
    array or CasADi expression
        State after the step, of the same shape as ``x``.
    """
    k1 = rhs(x, u)
    k2 = rhs(x + Ts / 2 * k1, u)
    k3 = rhs(x + Ts / 2 * k2, u)
    k4 = rhs(x + Ts * k3, u)
    return x + Ts / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


@dataclass(frozen=True)
class VehicleModel:
    """3-DOF vehicle model, eq. (1), with Magic Formula tires and air resistance.

    Parameters
    ----------
    params : VehicleParams
        Vehicle parameters (Table 1 by default).
    rear_limit : {"none", "scale", "clip", "smooth_clip"}
        Reading of the rear friction circle (4c); see :mod:`drift.vehicle.tire`.
        Default ``"clip"``.

    Raises
    ------
    TypeError
        ``params`` is not a :class:`~drift.vehicle.params.VehicleParams`.
    ValueError
        ``rear_limit`` is not one of :data:`~drift.vehicle.tire.REAR_LIMITS`.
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
        """Front lateral force F_yf (N) of the car at state x and steering delta (rad), eqs. (2a), (3a).

        Parameters
        ----------
        x : array (..., 3)
            States [v_y (m/s), gamma (rad/s), v_x (m/s)]; v_x must be > 0.
        delta : float or array broadcastable to x[..., 0]
            Front steering angle delta_f (rad).

        Returns
        -------
        array (...)
            Front lateral force F_yf (N).

        Raises
        ------
        ValueError
            The last dimension of ``x`` is not 3.
        DomainError
            ``x`` is not finite or has v_x <= 0 (:class:`drift.errors.DomainError`).
        """
        x = _check_state(x)
        alpha_f, _ = slip_angles(x[..., 0], x[..., 1], x[..., 2], np.asarray(delta, dtype=float), self.params)
        return front_lateral_force(alpha_f, self.params)

    def car_rates(self, x: np.ndarray, delta: Any, Fxr: Any) -> np.ndarray:
        """State derivative of the physical car, eq. (1), steering input (NumPy).

        Parameters
        ----------
        x : array (..., 3)
            States [v_y (m/s), gamma (rad/s), v_x (m/s)]; v_x must be > 0.
        delta : float or array broadcastable to x[..., 0]
            Front steering angle delta_f (rad).
        Fxr : float or array broadcastable to x[..., 0]
            Rear drive force F_xr (N).

        Returns
        -------
        array (..., 3)
            [dv_y/dt (m/s^2), dgamma/dt (rad/s^2), dv_x/dt (m/s^2)].

        Raises
        ------
        ValueError
            The last dimension of ``x`` is not 3.
        DomainError
            ``x``, ``delta`` or ``Fxr`` is not finite, or v_x <= 0 (:class:`drift.errors.DomainError`).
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
        """Steering angle delta_f (rad) that realizes u = [F_yf, F_xr] at state x, eq. (5).

        Parameters
        ----------
        x : array (..., 3)
            States [v_y, gamma, v_x] (m/s, rad/s, m/s); v_x must be > 0.
        u : array (..., 2)
            Inputs [F_yf, F_xr] (N); only F_yf is used.

        Returns
        -------
        array (...)
            Front steering angle delta_f (rad), eq. (5b).

        Raises
        ------
        ValueError
            The last dimension of ``x`` is not 3.
        DomainError
            ``x`` or ``u`` is not finite, or v_x <= 0 (:class:`drift.errors.DomainError`).
        """
        x = _check_state(x)
        u = _check_finite("input u", u)
        return steering_from_front_force(x[..., 0], x[..., 1], x[..., 2], u[..., 0], self.params)

    def rates(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """State derivative F(x, u) of the controlled system (6) (NumPy).

        Parameters
        ----------
        x : array (..., 3)
            States [v_y, gamma, v_x] (m/s, rad/s, m/s); v_x must be > 0.
        u : array (..., 2)
            Inputs [F_yf, F_xr] (N).  F_yf beyond mu F_zf saturates the front
            tire at its peak slip angle, see :func:`drift.vehicle.tire.front_slip_from_force`.

        Returns
        -------
        array (..., 3)
            [dv_y/dt (m/s^2), dgamma/dt (rad/s^2), dv_x/dt (m/s^2)].

        Raises
        ------
        ValueError
            The last dimension of ``x`` is not 3 or that of ``u`` is not 2.
        DomainError
            ``x`` or ``u`` is not finite, or v_x <= 0 (:class:`drift.errors.DomainError`).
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
        """CasADi function ``F(x[3], u[2]) -> xdot[3]`` of the controlled system (6).

        Returns
        -------
        casadi.Function
            ``"F"`` with inputs ``"x"``, ``"u"`` and output ``"xdot"`` (SX); no domain checks.
        """
        x, u = ca.SX.sym("x", 3), ca.SX.sym("u", 2)
        xdot = ca.vertcat(*self._rates(x[0], x[1], x[2], u[0], u[1]))
        return ca.Function("F", [x, u], [xdot], ["x", "u"], ["xdot"])

    def casadi_car_rates(self) -> ca.Function:
        """CasADi function ``F_car(x[3], w[2]) -> xdot[3]`` of the physical car, w = [delta_f, F_xr].

        Returns
        -------
        casadi.Function
            ``"F_car"`` with inputs ``"x"``, ``"w"`` (delta_f in rad, F_xr in N) and output ``"xdot"`` (SX).
        """
        x, w = ca.SX.sym("x", 3), ca.SX.sym("w", 2)
        xdot = ca.vertcat(*self._car_rates(x[0], x[1], x[2], w[0], w[1]))
        return ca.Function("F_car", [x, w], [xdot], ["x", "w"], ["xdot"])

    def casadi_step(self, Ts: float = SAMPLE_TIME) -> ca.Function:
        """CasADi function ``f(x, u) -> x+`` of the controlled system (11), one RK4 step.

        Parameters
        ----------
        Ts : float
            Sampling time (s), 0.01 in the paper.

        Returns
        -------
        casadi.Function
            ``"f"`` with inputs ``"x"`` (3), ``"u"`` (2) and output ``"x_next"`` (3).
        """
        F = self.casadi_rates()
        x, u = ca.SX.sym("x", 3), ca.SX.sym("u", 2)
        return ca.Function("f", [x, u], [rk4_step(lambda a, b: F(a, b), x, u, Ts)], ["x", "u"], ["x_next"])

    # ------------------------------------------------------------- discrete (NumPy)
    def step(self, x: np.ndarray, u: np.ndarray, Ts: float = SAMPLE_TIME) -> np.ndarray:
        """One RK4 step of the controlled system, x(k+1) = F(x(k), u(k)), eq. (11).

        Parameters
        ----------
        x : array (..., 3)
            States [v_y, gamma, v_x] (m/s, rad/s, m/s); v_x must be > 0.
        u : array (..., 2)
            Inputs [F_yf, F_xr] (N), held over the step.
        Ts : float
            Sampling time (s), > 0.

        Returns
        -------
        array (..., 3)
            States after one step.

        Raises
        ------
        ValueError
            ``Ts`` is not > 0, or ``x``, ``u`` have the wrong last dimension.
        DomainError
            A state of an RK4 stage or the input is not finite or has v_x <= 0, see :meth:`rates`.
        """
        if not Ts > 0:
            raise ValueError(f"sampling time Ts must be > 0, got {Ts!r}")
        u = np.asarray(u, dtype=float)
        x = np.asarray(x, dtype=float)
        if x.shape == (3,) and u.shape == (2,):
            return self._scalar_step(x, u, float(Ts))
        return rk4_step(self.rates, x, u, Ts)

    def _scalar_step(self, x: np.ndarray, u: np.ndarray, Ts: float) -> np.ndarray:
        """:meth:`step` for one state on Python floats (the same eq. (1) through ``_ops.MATH``)."""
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

    def car_step(self, x: np.ndarray, delta: Any, Fxr: Any, Ts: float = SAMPLE_TIME) -> np.ndarray:
        """One RK4 step of the physical car with constant steering and drive force.

        Parameters
        ----------
        x : array (..., 3)
            States [v_y (m/s), gamma (rad/s), v_x (m/s)]; v_x must be > 0.
        delta : float or array broadcastable to x[..., 0]
            Front steering angle delta_f (rad).
        Fxr : float or array broadcastable to x[..., 0]
            Rear drive force F_xr (N).
        Ts : float
            Step length (s), > 0.

        Returns
        -------
        array (..., 3)
            States after one step.

        Raises
        ------
        ValueError
            ``Ts`` is not > 0, or the last dimension of ``x`` is not 3.
        DomainError
            A state of an RK4 stage, ``delta`` or ``Fxr`` is not finite, or v_x <= 0, see :meth:`car_rates`.
        """
        if not Ts > 0:
            raise ValueError(f"sampling time Ts must be > 0, got {Ts!r}")
        return rk4_step(lambda z, _: self.car_rates(z, delta, Fxr), np.asarray(x, dtype=float), None, Ts)
