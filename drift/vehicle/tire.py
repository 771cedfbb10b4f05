"""Magic Formula tire (2), slip angles (3), friction limits (4) and the inverse front tire (5).

Written once on :mod:`drift.vehicle._ops` (NumPy arrays or CasADi symbols); angles in rad, forces in N; ``vy``, ``r``,
``vx`` are v_y (m/s), gamma (rad/s) and v_x (m/s, > 0), ``delta`` is delta_f, ``Fxr`` the rear drive force. The paper
leaves open how the rear friction circle (4c), sqrt(F_xr^2 + F_yr^2) <= mu F_zr, applies. With s = sqrt((mu F_zr)^2 -
F_xr^2) (0 for |F_xr| >= mu F_zr), the readings ``rear_limit`` are ``"none"`` ((2b) alone), ``"scale"`` (the peak factor
derated to -s, as Hindiyeh and Gerdes), ``"clip"`` ((2b) saturated at +-s) and ``"smooth_clip"`` (the clip with min(a,
b) -> (a + b - sqrt((a - b)^2 + w^2)) / 2, w = :data:`SMOOTH_CLIP_WIDTH`, for the NMPC's predictions).
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np

from ._ops import ops_for
from .params import VehicleParams

__all__ = [
    "REAR_LIMITS",
    "RearLimit",
    "SMOOTH_CLIP_WIDTH",
    "magic_formula",
    "slip_angles",
    "front_lateral_force",
    "rear_lateral_force",
    "rear_lateral_force_limit",
    "front_slip_from_force",
    "steering_from_front_force",
    "peak_slip_angle",
]

RearLimit = Literal["none", "scale", "clip", "smooth_clip"]
REAR_LIMITS: tuple[str, ...] = ("none", "scale", "clip", "smooth_clip")

SMOOTH_CLIP_WIDTH = 100.0
"""Rounding width w of the ``"smooth_clip"`` reading (N); the rounded clip is within w/2 of the exact one."""


def _check_rear_limit(rear_limit: str) -> None:
    if rear_limit not in REAR_LIMITS:
        raise ValueError(f"rear_limit must be one of {REAR_LIMITS}, got {rear_limit!r}")


def magic_formula(alpha: Any, B: float, C: float, D: Any) -> Any:
    """Lateral tire force D sin(C arctan(B alpha)) (N) at slip angle alpha (rad), eq. (2).

    Parameters
    ----------
    alpha : array or CasADi expression
    B, C : float, stiffness (1/rad) and shape (-) factors
    D : float, array or CasADi expression, peak factor (N), < 0 in the paper's sign convention
    """
    ops = ops_for(alpha, D)
    return D * ops.sin(C * ops.arctan(B * alpha))


def slip_angles(vy: Any, r: Any, vx: Any, delta: Any, p: VehicleParams) -> tuple[Any, Any]:
    """Front and rear slip angles (alpha_f, alpha_r) (rad), eq. (3).

    Parameters
    ----------
    vy, r, vx, delta : array or CasADi expression
    p : VehicleParams
    """
    ops = ops_for(vy, r, vx, delta)
    alpha_f = ops.arctan((vy + p.lf * r) / vx) - delta
    alpha_r = ops.arctan((vy - p.lr * r) / vx)
    return alpha_f, alpha_r


def front_lateral_force(alpha_f: Any, p: VehicleParams) -> Any:
    """Front lateral force F_yf (N) at front slip angle ``alpha_f`` (rad), eq. (2a).

    Parameters
    ----------
    alpha_f : array or CasADi expression
    p : VehicleParams
    """
    return magic_formula(alpha_f, p.B_sf, p.C_sf, p.D_sf)


def rear_lateral_force_limit(Fxr: Any, p: VehicleParams) -> Any:
    """Friction-circle bound sqrt((mu F_zr)^2 - F_xr^2) on |F_yr| (N), eq. (4c); 0 where |F_xr| >= mu F_zr.

    Parameters
    ----------
    Fxr : array or CasADi expression
    p : VehicleParams
    """
    ops = ops_for(Fxr)
    return ops.sqrt(ops.fmax(p.Fxr_max**2 - Fxr**2, 0.0))


def rear_lateral_force(alpha_r: Any, Fxr: Any, p: VehicleParams, rear_limit: RearLimit = "clip") -> Any:
    """Rear lateral force F_yr (N) at rear slip angle ``alpha_r`` (rad), eq. (2b) with (4c) read as ``rear_limit``.

    Parameters
    ----------
    alpha_r, Fxr : array or CasADi expression
    p : VehicleParams
    rear_limit : {"none", "scale", "clip", "smooth_clip"}
        Reading of (4c) (module docstring); another value raises ValueError.
    """
    _check_rear_limit(rear_limit)
    if rear_limit == "none":
        return magic_formula(alpha_r, p.B_sr, p.C_sr, p.D_sr)
    limit = rear_lateral_force_limit(Fxr, p)
    if rear_limit == "scale":
        return magic_formula(alpha_r, p.B_sr, p.C_sr, -limit)
    ops = ops_for(alpha_r, Fxr)
    force = magic_formula(alpha_r, p.B_sr, p.C_sr, p.D_sr)
    if rear_limit == "smooth_clip":
        w2 = SMOOTH_CLIP_WIDTH**2
        lower = 0.5 * (force - limit + ops.sqrt((force + limit) ** 2 + w2))  # smooth max(force, -limit)
        return 0.5 * (lower + limit - ops.sqrt((lower - limit) ** 2 + w2))  # smooth min(., limit)
    return ops.fmin(ops.fmax(force, -limit), limit)


def peak_slip_angle(B: float, C: float) -> float:
    """Slip angle tan(pi / (2 C)) / B (rad) at which |F| of eq. (2) peaks.

    Parameters
    ----------
    B, C : float, stiffness (1/rad, > 0) and shape (-, > 1) factors
    """
    return float(np.tan(np.pi / (2.0 * C)) / B)


def front_slip_from_force(Fyf: Any, p: VehicleParams) -> Any:
    """Inverse front tire (5a): the slip angle alpha_f (rad) on the rising branch that gives ``Fyf`` (N).

    |F_yf| >= mu F_zf holds the tire at its peak slip angle, -sgn(F_yf) tan(pi / (2 C_sf)) / B_sf, the continuous limit
    of the first case of (5a); the paper's second case, tan(-2 pi / C_sf) / B_sf sgn(F_yf), is read as a misprint of it.

    Parameters
    ----------
    Fyf : array or CasADi expression
    p : VehicleParams
    """
    ops = ops_for(Fyf)
    ratio = ops.fmin(ops.fmax(-Fyf / p.Fyf_max, -1.0), 1.0)
    return ops.tan(ops.arcsin(ratio) / p.C_sf) / p.B_sf


def steering_from_front_force(vy: Any, r: Any, vx: Any, Fyf: Any, p: VehicleParams) -> Any:
    """Front steering angle delta_f (rad) that produces ``Fyf`` (N), eq. (5b).

    Parameters
    ----------
    vy, r, vx, Fyf : array or CasADi expression
    p : VehicleParams
    """
    ops = ops_for(vy, r, vx, Fyf)
    return ops.arctan((vy + p.lf * r) / vx) - front_slip_from_force(Fyf, p)
