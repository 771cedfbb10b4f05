"""The actuator layer: the steering servo and drive controller that turn the controller's forces u = [F_yf, F_xr] (N)
of (6) into the STD's [steering velocity, acceleration], from what a car measures.

Steering: the angle that gives F_yf by the inverse tire (5) of the controller's model at the measured state, reached
within the step, rate and angle clipped to the plant's limits. Drive ``"direct"``: a = F_xr / m. Drive ``"traction"``
(default) realizes F_xr from the measured wheel speed:

1. the target slip s* at which the STD's tire (:func:`~drift.plants.std.rear_longitudinal_force`) gives F_xr at the
   measured rear slip angle and load: the first crossing from the extreme force within
   :attr:`TractionSettings.slip_limit` towards zero slip, by Brent's method (beyond the extreme: the extreme,
   ``drive_limited``);
2. the target wheel speed omega* = (1 - s*) u_wr / R_w at the ground speed u_wr = v cos beta;
3. the torque T = R_w F_x(s*) + I_y_w (omega* - omega_r) / tau, tau = :attr:`TractionSettings.wheel_time_constant`;
4. a = T / ((1 - T_se) m R_w), T >= 0, driving; a = T / ((1 - T_sb) m R_w), T <= 0, braking;

a being the fixed point of steps 1-4 (the rear load depends on a), by Brent's method within the acceleration limits.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import scipy.optimize as so

from ..vehicle.model import SAMPLE_TIME, VehicleModel
from .std import longitudinal_forces, measured_state, rear_longitudinal_force, std_rear_tire

__all__ = ["Drive", "DRIVES", "TractionSettings", "ActuatorCommand", "ActuatorLayer"]

Drive = Literal["direct", "traction"]
"""How the layer turns F_xr into the acceleration input (module docstring)."""

DRIVES: tuple[str, ...] = ("direct", "traction")
"""The values of :data:`Drive`."""

_MIN_GROUND_SPEED = 0.1  # m/s: the floor of the ground speed in vehicle_dynamics_std's slip


@dataclass(frozen=True)
class TractionSettings:
    """Settings of the ``"traction"`` drive (module docstring); ValueError for a setting out of range."""

    slip_limit: float = 1.0
    """Largest |longitudinal slip| targeted (-), > 0 (1: a wheel speed twice the ground speed). Default: 1.0."""

    wheel_time_constant: float | None = None
    """Time constant tau of the wheel-speed feedback (s), > 0. Default: None, T_s."""

    grid: int = 40
    """Slips on each side of zero searched for the extreme force and the first crossing, >= 2. Default: 40."""

    def __post_init__(self) -> None:
        if not self.slip_limit > 0:
            raise ValueError(f"slip_limit must be > 0, got {self.slip_limit!r}")
        if self.wheel_time_constant is not None and not self.wheel_time_constant > 0:
            raise ValueError(f"wheel_time_constant must be > 0 or None, got {self.wheel_time_constant!r}")
        if int(self.grid) != self.grid or self.grid < 2:
            raise ValueError(f"grid must be an integer >= 2, got {self.grid!r}")


@dataclass(frozen=True)
class ActuatorCommand:
    """One step of the :class:`ActuatorLayer`."""

    u_std: np.ndarray
    """STD input applied (2,): steering velocity (rad/s), acceleration (m/s^2)."""
    delta_cmd: float
    """Steering angle the inverse tire (5) asked for (rad)."""
    u_realized: np.ndarray
    """Force input [F_yf, F_xr] (N) the layer aims at: F_yf of the controller's front tire at the steering angle at
    the end of the step; F_xr at the target slip (``"traction"``) or m a (``"direct"``)."""
    slip_target: float
    """Target rear slip (-); nan for ``"direct"``."""
    rate_limited: bool
    """Whether the steering-rate (or angle) limit cut the command."""
    acceleration_limited: bool
    """Whether the acceleration limit cut it."""
    drive_limited: bool
    """Whether the rear tire's extreme force cut it (``"traction"``)."""


@dataclass(frozen=True)
class _Drive:
    a: float
    force: float
    slip: float
    limited: bool
    clipped: bool


@dataclass(frozen=True)
class ActuatorLayer:
    """The actuator layer (module docstring); ValueError for ``Ts`` not > 0, an unknown drive, or ``"traction"`` on a
    car without rear drive (T_se = 1)."""

    model: VehicleModel
    """The controller's 3-DOF model (its inverse tire (5) and mass)."""
    params: Any
    """The plant's CommonRoad parameters (limits, wheel, drive split, tire)."""
    Ts: float = SAMPLE_TIME
    """Sampling interval (s), > 0."""
    drive: Drive = "traction"
    """One of ("traction", "direct"). Default: ``"traction"``."""
    traction: TractionSettings = field(default_factory=TractionSettings)
    """Settings of the ``"traction"`` drive."""

    def __post_init__(self) -> None:
        if not self.Ts > 0:
            raise ValueError(f"Ts must be > 0, got {self.Ts!r}")
        if self.drive not in DRIVES:
            raise ValueError(f"drive must be one of {DRIVES}, got {self.drive!r}")
        if self.drive == "traction" and not self.params.T_se < 1:
            raise ValueError(f"the traction drive needs rear drive (T_se < 1), got T_se = {self.params.T_se!r}")

    def acceleration_limits(self, v: float) -> tuple[float, float]:
        """The STD's acceleration bounds (m/s^2) at the speed ``v`` (m/s): [-a_max, a_max min(1, v_switch / v)].

        Parameters
        ----------
        v : float
        """
        lon = self.params.longitudinal
        upper = lon.a_max * lon.v_switch / v if v > lon.v_switch else lon.a_max
        return -lon.a_max, upper

    def target_slip(self, force: float, alpha: float, load: float) -> tuple[float, float, bool]:
        """Step 1 of the module docstring: s* (-), the force at s* (N) and whether the command was cut.

        Parameters
        ----------
        force, alpha, load : float
            Commanded F_xr (N), rear slip angle (rad), rear vertical load (N).
        """
        p = self.params

        def fx(s: float) -> float:
            return rear_longitudinal_force(s, alpha, load, p)

        grow = 1.0 if force >= 0 else -1.0  # the force grows along the driving branch, falls along the braking one
        slips = -grow * self.traction.slip_limit * np.arange(self.traction.grid + 1) / self.traction.grid
        forces = longitudinal_forces(slips, alpha, load, p)
        k = int(np.argmax(grow * forces))  # the extreme force within the slip limit
        if grow * (force - forces[k]) >= 0:
            return float(slips[k]), float(forces[k]), True
        for j in range(k, 0, -1):  # from the extreme towards zero slip: the first crossing is on its branch
            if grow * (forces[j - 1] - force) <= 0:
                lo, hi = sorted((float(slips[j - 1]), float(slips[j])))
                return float(so.brentq(lambda z: fx(z) - force, lo, hi, xtol=1e-10)), float(force), False
        return 0.0, float(forces[0]), True

    def _wheel_torque_drive(self, x: np.ndarray, force: float, a: float) -> _Drive:
        """Steps 1-4 of the module docstring with the rear load of the acceleration input ``a``."""
        p = self.params
        tau = self.Ts if self.traction.wheel_time_constant is None else self.traction.wheel_time_constant
        tire = std_rear_tire(x, a, p)
        slip, target, cut = self.target_slip(force, tire.alpha, tire.load)
        omega = (1.0 - slip) * max(tire.ground_speed, _MIN_GROUND_SPEED) / p.R_w
        torque = p.R_w * target + p.I_y_w * (omega - float(x[8])) / tau
        if force >= 0:  # driving: the engine torque is cut down to zero, never the brake applied
            a_free = max(torque, 0.0) / ((1.0 - p.T_se) * p.m * p.R_w)
        else:
            a_free = min(torque, 0.0) / ((1.0 - p.T_sb) * p.m * p.R_w)
        return _Drive(a_free, target, slip, cut, False)

    def _traction(self, x: np.ndarray, force: float, limits: tuple[float, float]) -> _Drive:
        lo, hi = limits

        def gap(a: float) -> float:
            return a - float(np.clip(self._wheel_torque_drive(x, force, a).a, lo, hi))

        # the load grows with a, so the target slip, the target wheel speed and the torque fall: gap rises
        a = lo if gap(lo) >= 0 else hi if gap(hi) <= 0 else float(so.brentq(gap, lo, hi, xtol=1e-6))
        drive = self._wheel_torque_drive(x, force, a)
        return _Drive(a, drive.force, drive.slip, drive.limited, not lo < drive.a < hi)

    def command(self, x: Sequence[float], u: Sequence[float]) -> ActuatorCommand:
        """The STD input for the commanded [F_yf, F_xr] ``u`` (N) at the measured STD state ``x``; ValueError if either
        is not finite or the measured v_x is not > 0.

        Parameters
        ----------
        x, u : sequence of float
        """
        x = np.asarray(x, dtype=float)
        u = np.asarray(u, dtype=float)
        if x.shape != (9,) or u.shape != (2,) or not (np.all(np.isfinite(x)) and np.all(np.isfinite(u))):
            raise ValueError(f"x must be 9 and u 2 finite numbers, got {x.tolist()!r} and {u.tolist()!r}")
        y = measured_state(x)
        if not y[2] > 0:
            raise ValueError(f"the measured v_x = {y[2]!r} m/s is not > 0; the inverse tire (5) needs v_x > 0")
        st = self.params.steering
        delta_cmd = float(self.model.steering(y, u))
        target = float(np.clip(delta_cmd, st.min, st.max))
        rate = (target - x[2]) / self.Ts
        rate_applied = float(np.clip(rate, st.v_min, st.v_max))
        limits = self.acceleration_limits(float(x[3]))
        if self.drive == "traction":
            drive = self._traction(x, float(u[1]), limits)
        else:
            a_free = float(u[1]) / self.model.params.m
            a = float(np.clip(a_free, *limits))
            drive = _Drive(a, self.model.params.m * a, float("nan"), False, a != a_free)
        delta_end = float(x[2] + rate_applied * self.Ts)
        return ActuatorCommand(
            u_std=np.array([rate_applied, drive.a]),
            delta_cmd=delta_cmd,
            u_realized=np.array([float(self.model.front_force(y, delta_end)), drive.force]),
            slip_target=drive.slip,
            rate_limited=bool(rate_applied != rate or target != delta_cmd),
            acceleration_limited=bool(drive.clipped),
            drive_limited=bool(drive.limited),
        )
