"""The actuator layer: from the controller's forces [F_yf, F_xr] to the STD's [steering velocity, acceleration].

The controllers of ``drift`` command the forces u = [F_yf, F_xr] (N) of system (6); CommonRoad's STD model
(:mod:`drift.plants.std`) takes a steering-angle velocity and a longitudinal acceleration.  The layer
(:class:`ActuatorLayer`) stands for what sits between a controller and the car: a steering servo and a drive
controller.  It uses only what a car measures (steering angle, speed, sideslip, yaw rate, wheel speed); the
STD plant is not changed.

Steering
    The steering angle that gives F_yf is the inverse tire (5) of the controller's own (fitted) 3-DOF model
    at the measured state; the steering velocity that reaches it at the end of the step,
    (delta_cmd - delta) / T_s, is clipped to the plant's steering-rate limits, and the steering angle to its
    angle limits.

Drive, ``"direct"``
    a = F_xr / m: the STD drives the rear wheel with the torque m R_w a (rear-wheel drive), so the rear tire
    gives F_xr = m a once the wheel speed has settled.  At the spinning rear wheel of a drift the force
    grows slowly with the slip (about 1.5 kN per unit slip), so the wheel speed settles with a time
    constant of about 150 ms: the commanded force arrives late, and a command above what the tire can give
    spins the wheel up without bound.  A negative F_xr brakes; the STD splits brake torque between the axles
    (``T_sb`` to the front).

Drive, ``"traction"`` (default)
    A drive controller that realizes the commanded rear force from the measured wheel speed, as a traction
    controller does:

    1. the target slip s* for which the STD's combined-slip longitudinal tire
       (:func:`~drift.plants.std.rear_longitudinal_force`) gives F_xr at the measured rear slip angle and the
       rear load of the acceleration input (load transfer): on a grid of slips from 0 to the slip limit
       (:attr:`TractionSettings.slip_limit`; negative slips for F_xr >= 0, positive for braking), the
       extreme force, then the first crossing of F_xr from that extreme towards zero slip (so that the
       force grows with the slip at s*, the branch on which the wheel speed is stable; at large slip
       angles the STD's combined-slip force has a dip near zero slip), refined by Brent's method; a command
       beyond the extreme gets the extreme (``drive_limited``);
    2. the target wheel speed omega* = (1 - s*) u_wr / R_w at the measured ground speed u_wr = v cos beta;
    3. the rear-wheel torque T = R_w F_x(s*) + I_y_w (omega* - omega_r) / tau: the torque that balances the
       target force (feed-forward of the wheel's torque balance) plus wheel-speed feedback with time constant
       tau (:attr:`TractionSettings.wheel_time_constant`, T_s by default);
    4. the acceleration input of that torque, a = T / ((1 - T_se) m R_w); while driving (F_xr >= 0) the
       torque is not allowed below 0 (the layer cuts the engine torque but does not brake, since the STD's
       brake acts on both axles); while braking a = T / ((1 - T_sb) m R_w), T <= 0.

    The STD computes the axle loads from its acceleration input (its load transfer), so the rear load of
    step 1 depends on the a of step 4: a is the fixed point of steps 1-4, found by Brent's method within the
    STD's acceleration limits [-a_max, a_max min(1, v_switch / v)] (a larger a loads the rear tire more,
    lowers the target slip and the torque, so the fixed point is unique).  The layer uses the
    plant's tire parameters: a drive controller calibrated for its car.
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
"""How the actuator layer turns F_xr into the acceleration input (module docstring)."""

DRIVES: tuple[str, ...] = ("direct", "traction")
"""The values of :data:`Drive`."""

_MIN_GROUND_SPEED = 0.1
"""Floor of the ground speed in the STD's slip definition (m/s), as in ``vehicle_dynamics_std``."""


@dataclass(frozen=True)
class TractionSettings:
    """Settings of the ``"traction"`` drive (module docstring).

    Raises
    ------
    ValueError
        A setting out of its range.
    """

    slip_limit: float = 1.0
    """Largest |longitudinal slip| the drive controller targets (-), > 0: at most a wheel speed twice the
    ground speed; beyond it the combined-slip tire keeps little lateral force."""

    wheel_time_constant: float | None = None
    """Time constant tau of the wheel-speed feedback (s), > 0; ``None``: the sampling interval T_s."""

    grid: int = 40
    """Slips on each side of zero searched for the first root and the extreme force, >= 2."""

    def __post_init__(self) -> None:
        if not self.slip_limit > 0:
            raise ValueError(f"slip_limit must be > 0, got {self.slip_limit!r}")
        if self.wheel_time_constant is not None and not self.wheel_time_constant > 0:
            raise ValueError(f"wheel_time_constant must be > 0 or None, got {self.wheel_time_constant!r}")
        if int(self.grid) != self.grid or self.grid < 2:
            raise ValueError(f"grid must be an integer >= 2, got {self.grid!r}")


@dataclass(frozen=True)
class ActuatorCommand:
    """One step of the :class:`ActuatorLayer`.

    Attributes
    ----------
    u_std : ndarray (2,)
        STD input applied: steering velocity (rad/s), acceleration (m/s^2).
    delta_cmd : float
        Steering angle (rad) the inverse tire (5) asked for.
    u_realized : ndarray (2,)
        The force input [F_yf, F_xr] (N) the layer aims at, in the controller's model for F_yf (the fitted
        front tire at the steering angle reached at the end of the step) and in the plant's tire for F_xr
        (``"traction"``: F_x at the target slip; ``"direct"``: m a).
    slip_target : float
        Target longitudinal slip of the rear tire (-); nan for ``"direct"``.
    rate_limited, acceleration_limited, drive_limited : bool
        Whether the steering-rate (or angle) limit, the acceleration limit, or the tire (the extreme force
        within the slip limit, ``"traction"`` only) cut the command.
    """

    u_std: np.ndarray
    delta_cmd: float
    u_realized: np.ndarray
    slip_target: float
    rate_limited: bool
    acceleration_limited: bool
    drive_limited: bool


@dataclass(frozen=True)
class _Drive:
    a: float
    force: float
    slip: float
    limited: bool
    clipped: bool


@dataclass(frozen=True)
class ActuatorLayer:
    """Turns the force input [F_yf, F_xr] of system (6) into the STD's [steering velocity, acceleration].

    The rules are in the module docstring.

    Parameters
    ----------
    model : VehicleModel
        The controller's 3-DOF model (the fitted car); its inverse tire (5) and its mass are used.
    params : VehicleParameters
        The plant's CommonRoad parameters (limits, wheel, drive split, tire).
    Ts : float
        Sampling interval (s), > 0.
    drive : {"traction", "direct"}
        The drive rule (module docstring); ``"traction"`` by default.
    traction : TractionSettings
        Settings of the ``"traction"`` drive.

    Raises
    ------
    ValueError
        ``Ts`` not > 0, an unknown drive, or ``"traction"`` on a car without rear drive (T_se = 1).
    """

    model: VehicleModel
    params: Any
    Ts: float = SAMPLE_TIME
    drive: Drive = "traction"
    traction: TractionSettings = field(default_factory=TractionSettings)

    def __post_init__(self) -> None:
        if not self.Ts > 0:
            raise ValueError(f"Ts must be > 0, got {self.Ts!r}")
        if self.drive not in DRIVES:
            raise ValueError(f"drive must be one of {DRIVES}, got {self.drive!r}")
        if self.drive == "traction" and not self.params.T_se < 1:
            raise ValueError(f"the traction drive needs rear drive (T_se < 1), got T_se = {self.params.T_se!r}")

    def acceleration_limits(self, v: float) -> tuple[float, float]:
        """The STD's acceleration bounds (m/s^2) at speed v (m/s): [-a_max, a_max min(1, v_switch / v)].

        Parameters
        ----------
        v : float
            Speed at the centre of gravity (m/s).

        Returns
        -------
        (float, float)
            Lower and upper bound (m/s^2).
        """
        lon = self.params.longitudinal
        upper = lon.a_max * lon.v_switch / v if v > lon.v_switch else lon.a_max
        return -lon.a_max, upper

    def target_slip(self, force: float, alpha: float, load: float) -> tuple[float, float, bool]:
        """The rear slip at which the STD's tire gives ``force`` (step 1 of the module docstring).

        Parameters
        ----------
        force : float
            Commanded longitudinal force F_xr (N).
        alpha : float
            Rear slip angle (rad).
        load : float
            Rear vertical load (N).

        Returns
        -------
        (float, float, bool)
            The slip s* (-), the force at s* (N, ``force`` unless cut) and whether the command was cut.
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
        """The STD input for the force input ``u`` at the STD state ``x``.

        Parameters
        ----------
        x : sequence of 9 floats
            Current STD state (:data:`~drift.plants.std.STD_STATES`), as measured.
        u : sequence of 2 floats
            Commanded [F_yf, F_xr] (N).

        Returns
        -------
        ActuatorCommand

        Raises
        ------
        ValueError
            ``x`` or ``u`` is not finite, or the measured v_x is not > 0.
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
