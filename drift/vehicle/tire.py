"""Magic Formula tire, slip angles, friction limits and the inverse front tire.

Eqs. (2)-(5) of the paper.  Every function is written once against the array
back-end of :mod:`drift.vehicle._ops`; it accepts NumPy arrays (broadcast element-wise)
or CasADi symbols and returns the same kind.  Angles are in rad, forces in N.

The rear friction circle (4c)
-----------------------------
The paper states that (4c), sqrt(F_xr^2 + F_yr^2) <= mu F_zr, "is used to
calculate the maximum lateral force of the rear tire", but not how.  The
readings implemented here (``rear_limit``):

``"none"``
    (4c) is not applied; the rear force is the Magic Formula (2b), whose peak
    |D_sr| = mu F_zr already satisfies (4a)-type limits on its own.
``"scale"``
    Friction-circle derating of the peak: the Magic Formula peak factor is
    replaced by -sqrt((mu F_zr)^2 - F_xr^2), so the whole curve shrinks as the
    drive force grows (the reading of Hindiyeh & Gerdes for drifting).
``"clip"``
    The Magic Formula force (2b) is saturated at +-sqrt((mu F_zr)^2 - F_xr^2);
    the curve is unchanged below the limit.
``"smooth_clip"``
    ``"clip"`` with the two saturation corners rounded over
    :data:`SMOOTH_CLIP_WIDTH` (N): min(a, b) is replaced by
    (a + b - sqrt((a - b)^2 + w^2)) / 2 (and max alike), within w/2 of the
    exact clip everywhere and within w^2 / (4 |a - b|) away from the corner.
    Only for gradient-based solvers (the NMPC predictions), whose Newton
    steps stall on the kink of the exact clip; the plant keeps ``"clip"``.

For |F_xr| >= mu F_zr both circle readings give a rear lateral force of 0 (the
whole friction is used longitudinally); the model stays defined, and (4b)
is enforced as an input constraint by the controllers.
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
"""Rounding width w of the ``"smooth_clip"`` reading (N); 100 N is 2 % of the rear force at the drift reference;
there the rounding changes the force by 2.8 N."""


def _check_rear_limit(rear_limit: str) -> None:
    if rear_limit not in REAR_LIMITS:
        raise ValueError(f"rear_limit must be one of {REAR_LIMITS}, got {rear_limit!r}")


def magic_formula(alpha: Any, B: float, C: float, D: Any) -> Any:
    """Lateral tire force D sin(C arctan(B alpha)), eq. (2) (N).

    Parameters
    ----------
    alpha : array or CasADi expression
        Slip angle (rad).
    B, C : float
        Stiffness factor (1/rad) and shape factor (-).
    D : float, array or CasADi expression
        Peak factor (N); negative in the paper's sign convention.

    Returns
    -------
    array or CasADi expression
        Lateral force (N), broadcast over ``alpha`` and ``D``.
    """
    ops = ops_for(alpha, D)
    return D * ops.sin(C * ops.arctan(B * alpha))


def slip_angles(vy: Any, r: Any, vx: Any, delta: Any, p: VehicleParams) -> tuple[Any, Any]:
    """Front and rear slip angles alpha_f, alpha_r (rad), eq. (3).

    Parameters
    ----------
    vy, r, vx : array or CasADi expression
        Lateral velocity (m/s), yaw rate (rad/s) and longitudinal velocity
        (m/s, must be > 0).
    delta : array or CasADi expression
        Front steering angle delta_f (rad).
    p : VehicleParams
        Vehicle parameters (l_f, l_r are used).

    Returns
    -------
    alpha_f, alpha_r : array or CasADi expression
        Front slip angle, eq. (3a), and rear slip angle, eq. (3b) (rad).
    """
    ops = ops_for(vy, r, vx, delta)
    alpha_f = ops.arctan((vy + p.lf * r) / vx) - delta
    alpha_r = ops.arctan((vy - p.lr * r) / vx)
    return alpha_f, alpha_r


def front_lateral_force(alpha_f: Any, p: VehicleParams) -> Any:
    """Front lateral force F_yf (N) from the front slip angle (rad), eq. (2a).

    Parameters
    ----------
    alpha_f : array or CasADi expression
        Front slip angle alpha_f (rad), eq. (3a).
    p : VehicleParams
        Vehicle parameters (B_sf, C_sf, D_sf are used).

    Returns
    -------
    array or CasADi expression
        Front lateral force F_yf (N), same shape as ``alpha_f``.
    """
    return magic_formula(alpha_f, p.B_sf, p.C_sf, p.D_sf)


def rear_lateral_force_limit(Fxr: Any, p: VehicleParams) -> Any:
    """Friction-circle bound sqrt((mu F_zr)^2 - F_xr^2) on |F_yr| (N), eq. (4c).

    Returns 0 where |F_xr| >= mu F_zr, never NaN.

    Parameters
    ----------
    Fxr : array or CasADi expression
        Rear longitudinal (drive) force F_xr (N).
    p : VehicleParams
        Vehicle parameters (mu F_zr is used).

    Returns
    -------
    array or CasADi expression
        Bound on |F_yr| (N), >= 0, same shape as ``Fxr``.
    """
    ops = ops_for(Fxr)
    return ops.sqrt(ops.fmax(p.Fxr_max**2 - Fxr**2, 0.0))


def rear_lateral_force(alpha_r: Any, Fxr: Any, p: VehicleParams, rear_limit: RearLimit = "clip") -> Any:
    """Rear lateral force F_yr (N), eq. (2b) with the friction circle (4c).

    Parameters
    ----------
    alpha_r : array or CasADi expression
        Rear slip angle (rad), eq. (3b).
    Fxr : array or CasADi expression
        Rear longitudinal (drive) force F_xr (N).
    p : VehicleParams
        Vehicle parameters (B_sr, C_sr, D_sr, mu F_zr are used).
    rear_limit : {"none", "scale", "clip", "smooth_clip"}
        Reading of (4c); see the module docstring.  Default ``"clip"``.

    Returns
    -------
    array or CasADi expression
        Rear lateral force F_yr (N), broadcast over ``alpha_r`` and ``Fxr``.

    Raises
    ------
    ValueError
        ``rear_limit`` is not one of :data:`REAR_LIMITS`.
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
    B, C : float
        Stiffness factor (1/rad) and shape factor (-) of eq. (2).

    Returns
    -------
    float
        Peak slip angle (rad), > 0 for B > 0 and C > 1.
    """
    return float(np.tan(np.pi / (2.0 * C)) / B)


def front_slip_from_force(Fyf: Any, p: VehicleParams) -> Any:
    """Inverse front tire: slip angle alpha_f (rad) producing F_yf (N), eq. (5a).

    The inverse is taken on the rising branch of the Magic Formula, where
    |C_sf arctan(B_sf alpha_f)| <= pi/2, so it undoes :func:`front_lateral_force`
    for |alpha_f| <= :func:`peak_slip_angle`.

    Domain.  For |F_yf| < mu F_zf the first case of (5a) applies.  At and past
    the friction limit (|F_yf| >= mu F_zf) the force is saturated: the tire is
    held at its peak slip angle, -sgn(F_yf) tan(pi/(2 C_sf))/B_sf, which is
    the continuous limit of the first case.  (The paper prints the second case
    as tan(-2 pi/C_sf)/B_sf sgn(F_yf), which is discontinuous with the first
    case and is read here as a misprint of this limit.)

    Parameters
    ----------
    Fyf : array or CasADi expression
        Front lateral force F_yf (N); values beyond +-mu F_zf are saturated.
    p : VehicleParams
        Vehicle parameters (B_sf, C_sf, mu F_zf are used).

    Returns
    -------
    array or CasADi expression
        Front slip angle alpha_f (rad), same shape as ``Fyf``, with
        |alpha_f| <= :func:`peak_slip_angle`.
    """
    ops = ops_for(Fyf)
    ratio = ops.fmin(ops.fmax(-Fyf / p.Fyf_max, -1.0), 1.0)
    return ops.tan(ops.arcsin(ratio) / p.C_sf) / p.B_sf


def steering_from_front_force(vy: Any, r: Any, vx: Any, Fyf: Any, p: VehicleParams) -> Any:
    """Front steering angle delta_f (rad) that produces F_yf (N), eq. (5b).

    Parameters
    ----------
    vy, r, vx : array or CasADi expression
        Lateral velocity (m/s), yaw rate (rad/s) and longitudinal velocity
        (m/s, must be > 0).
    Fyf : array or CasADi expression
        Front lateral force F_yf (N); inverted by :func:`front_slip_from_force`, eq. (5a).
    p : VehicleParams
        Vehicle parameters.

    Returns
    -------
    array or CasADi expression
        Front steering angle delta_f (rad), broadcast over the arguments.
    """
    ops = ops_for(vy, r, vx, Fyf)
    return ops.arctan((vy + p.lf * r) / vx) - front_slip_from_force(Fyf, p)
