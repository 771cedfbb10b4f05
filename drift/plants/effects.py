"""Effects of CommonRoad's STD model that its parameters can switch off, one at a time.

Which of them breaks a controller designed on the 3-DOF model (1) shows when the plant runs with that effect
switched off (:func:`without_effect`); the STD plant itself is never changed otherwise.
"""

from __future__ import annotations

import dataclasses
from typing import Any

__all__ = [
    "EFFECTS",
    "WHEEL_INERTIA_FACTOR",
    "UNLIMITED_RATE",
    "UNLIMITED_ACCELERATION",
    "without_effect",
]

EFFECTS: tuple[str, ...] = ("load_transfer", "combined_slip", "wheel_spin", "steering_rate_limit", "acceleration_limit")
"""Effects of the STD that :func:`without_effect` can switch off through its parameters:

``"load_transfer"``
    h_s = 0: the axle loads stay static whatever the acceleration.
``"combined_slip"``
    r_bx1 = r_by1 = r_vy1 = r_vy3 = 0: the combined-slip weights G_x_alpha, G_y_kappa are 1 and the
    slip-induced lateral shift S_vy_kappa is 0, so each tire force is its pure-slip Magic Formula.
``"wheel_spin"``
    The STD keeps the wheel speeds as states; it cannot drop them.  The closest it allows: the wheel inertia
    I_y_w divided by :data:`WHEEL_INERTIA_FACTOR`, so that the wheel speeds follow the tire forces ten
    times faster (towards the quasi-static limit); the plant then needs ten times the sub-steps.
``"steering_rate_limit"``
    The steering velocity limits become +-:data:`UNLIMITED_RATE`: the steering angle reaches the commanded
    one within a step.
``"acceleration_limit"``
    a_max becomes :data:`UNLIMITED_ACCELERATION`.
"""

WHEEL_INERTIA_FACTOR = 10.0
"""Factor by which ``without_effect(p, "wheel_spin")`` divides the wheel inertia I_y_w."""

UNLIMITED_RATE = 1e3
"""Steering velocity limit (rad/s) standing for "no limit" (10 rad per step of 10 ms)."""

UNLIMITED_ACCELERATION = 1e3
"""Acceleration limit (m/s^2) standing for "no limit"."""


def without_effect(p: Any, effect: str) -> Any:
    """A copy of the STD parameters with one of :data:`EFFECTS` switched off.

    Parameters
    ----------
    p : VehicleParameters
        CommonRoad parameters (:func:`drift.plants.std.std_parameters`).
    effect : str
        One of :data:`EFFECTS`.

    Returns
    -------
    VehicleParameters
        The modified copy; ``p`` is unchanged.

    Raises
    ------
    ValueError
        An unknown effect.
    """
    if effect == "load_transfer":
        return dataclasses.replace(p, h_s=0.0)
    if effect == "combined_slip":
        return dataclasses.replace(p, tire=dataclasses.replace(p.tire, r_bx1=0.0, r_by1=0.0, r_vy1=0.0, r_vy3=0.0))
    if effect == "wheel_spin":
        return dataclasses.replace(p, I_y_w=p.I_y_w / WHEEL_INERTIA_FACTOR)
    if effect == "steering_rate_limit":
        steering = dataclasses.replace(p.steering, v_min=-UNLIMITED_RATE, v_max=UNLIMITED_RATE)
        return dataclasses.replace(p, steering=steering)
    if effect == "acceleration_limit":
        return dataclasses.replace(p, longitudinal=dataclasses.replace(p.longitudinal, a_max=UNLIMITED_ACCELERATION))
    raise ValueError(f"effect must be one of {EFFECTS}, got {effect!r}")
