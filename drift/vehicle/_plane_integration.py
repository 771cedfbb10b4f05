"""Helpers of :mod:`drift.vehicle.phase_plane`: argument checks, RK4 with delta_f and F_xr held, the exit test of X."""

from __future__ import annotations

import numpy as np

from .constraints import Box
from .model import VehicleModel

__all__ = [
    "LONGITUDINAL",
    "VX_MIN",
    "check_positive",
    "check_common",
    "held_rates",
    "rk4_held",
    "outside",
    "leaves",
    "lateral_initial_states",
]

LONGITUDINAL: tuple[str, ...] = ("frozen", "free")

VX_MIN = 1.0
"""Default lowest v_x (m/s) before a free trajectory is stopped; keeps v_x > 0 in every RK4 stage."""


def check_positive(name: str, value: float) -> float:
    if not (isinstance(value, (int, float, np.floating, np.integer)) and np.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return float(value)


def check_common(delta: float, vx: float, t_final: float, dt: float, longitudinal: str) -> None:
    if not np.isfinite(delta):
        raise ValueError(f"steering angle delta_f = {delta!r} rad is not finite")
    check_positive("longitudinal velocity vx", vx)
    check_positive("t_final", t_final)
    check_positive("dt", dt)
    if dt > t_final:
        raise ValueError(f"dt = {dt!r} s is larger than t_final = {t_final!r} s")
    if longitudinal not in LONGITUDINAL:
        raise ValueError(f"longitudinal must be one of {LONGITUDINAL}, got {longitudinal!r}")


def held_rates(model: VehicleModel, x: np.ndarray, delta: float, Fxr: float, frozen: bool) -> np.ndarray:
    """Right-hand side of the car, with dv_x/dt = 0 when the plane is frozen."""
    xdot = model.car_rates(x, delta, Fxr)
    if frozen:
        xdot[..., 2] = 0.0
    return xdot


def rk4_held(model: VehicleModel, x: np.ndarray, delta: float, Fxr: float, dt: float, frozen: bool) -> np.ndarray:
    k1 = held_rates(model, x, delta, Fxr, frozen)
    k2 = held_rates(model, x + dt / 2 * k1, delta, Fxr, frozen)
    k3 = held_rates(model, x + dt / 2 * k2, delta, Fxr, frozen)
    k4 = held_rates(model, x + dt * k3, delta, Fxr, frozen)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def outside(x: np.ndarray, box: Box, vx_min: float) -> np.ndarray:
    """Index (0, 1, 2) of the first component outside X (v_x < vx_min counts), -1 inside."""
    bad = (x < box.lb) | (x > box.ub)
    bad[..., 2] |= x[..., 2] < vx_min
    return np.where(bad.any(axis=-1), np.argmax(bad, axis=-1), -1)


def leaves(x: np.ndarray, box: Box, vx_min: float) -> np.ndarray:
    """Mask of the points outside X (v_x < vx_min counts): ``outside(x, box, vx_min) >= 0`` without the index."""
    return ((x < box.lb) | (x > box.ub)).any(axis=-1) | (x[..., 2] < vx_min)


def lateral_initial_states(initial_states: np.ndarray, vx: float) -> np.ndarray:
    z = np.asarray(initial_states, dtype=float)
    if z.ndim == 1:
        z = z[None, :]
    if z.ndim != 2 or z.shape[1] != 2:
        raise ValueError(f"initial_states must have shape (n, 2) [v_y, gamma], got shape {np.shape(initial_states)}")
    if z.shape[0] == 0:
        raise ValueError("initial_states is empty")
    if not np.all(np.isfinite(z)):
        raise ValueError(f"initial_states are not finite: {z[~np.all(np.isfinite(z), axis=1)][0]}")
    return np.column_stack([z, np.full(len(z), vx)])
