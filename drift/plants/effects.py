"""Effects of CommonRoad's STD model that its parameters can switch off, one at a time (:func:`without_effect`),
to show which of them breaks a controller designed on the model (1)."""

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
"""Effects :func:`without_effect` switches off: ``"load_transfer"`` (h_s = 0), ``"combined_slip"`` (pure-slip tire
forces), ``"wheel_spin"`` (I_y_w divided by :data:`WHEEL_INERTIA_FACTOR`, towards the quasi-static limit, the wheel
speeds staying states), ``"steering_rate_limit"`` and ``"acceleration_limit"``."""

WHEEL_INERTIA_FACTOR = 10.0
"""Factor by which ``without_effect(p, "wheel_spin")`` divides the wheel inertia I_y_w."""

UNLIMITED_RATE = 1e3
"""Steering velocity limit standing for "no limit" (rad/s): 10 rad in a 10 ms step."""

UNLIMITED_ACCELERATION = 1e3
"""Acceleration limit (m/s^2) standing for "no limit"."""


def without_effect(p: Any, effect: str) -> Any:
    """A copy of the STD parameters ``p`` with one of :data:`EFFECTS` switched off; ValueError for an unknown effect.

    Parameters
    ----------
    p : VehicleParameters
    effect : str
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
