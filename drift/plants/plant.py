"""CommonRoad's STD model behind its actuator layer (:mod:`drift.plants.actuator`), as a plant of
:func:`drift.simulation.simulate`: the controller measures :func:`~drift.plants.std.measured_state` of the STD
state, and a run's :attr:`~drift.simulation.ClosedLoopResult.trace` is an :class:`STDTrace`."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..reprs import short_repr
from ..simulation import PlantStep, PlantStopped
from ..vehicle.model import SAMPLE_TIME, VehicleModel
from ..vehicle.transformed import TransformedSystem
from .actuator import DRIVES, ActuatorCommand, ActuatorLayer, Drive, TractionSettings
from .effects import WHEEL_INERTIA_FACTOR, without_effect
from .std import STD_SUBSTEPS, _check_steps, measured_state, std_parameters, std_rear_tire, std_step

__all__ = ["STDPlant", "STDTrace"]


@dataclass(frozen=True)
class STDPlant:
    """The STD plant (a :class:`~drift.simulation.ClosedLoopPlant`, its state the STD's (9,)); ValueError for an
    unknown vehicle, effect or drive, ``Ts`` not > 0, or ``n_sub`` < 1."""

    vehicle: str = "parameters_vehicle2"
    """One of :data:`~drift.plants.std.VEHICLES`. Default: ``"parameters_vehicle2"``."""
    effects_off: tuple[str, ...] = ()
    """Effects of :data:`~drift.plants.effects.EFFECTS` switched off, in order. Default: none."""
    Ts: float = SAMPLE_TIME
    """Sampling interval (s), > 0; it must equal the controller's."""
    n_sub: int | None = None
    """RK4 sub-steps per interval. Default: :data:`~drift.plants.std.STD_SUBSTEPS`, times
    :data:`~drift.plants.effects.WHEEL_INERTIA_FACTOR` with ``"wheel_spin"`` off."""
    drive: Drive = "traction"
    """The actuator layer's drive, one of ("traction", "direct"). Default: ``"traction"``."""
    traction: TractionSettings | None = None
    """Settings of the ``"traction"`` drive. Default: ``TractionSettings()``."""
    params: Any = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        p = std_parameters(self.vehicle)
        for effect in self.effects_off:
            p = without_effect(p, effect)
        object.__setattr__(self, "effects_off", tuple(self.effects_off))
        object.__setattr__(self, "params", p)
        if self.n_sub is None:
            n = STD_SUBSTEPS * (int(WHEEL_INERTIA_FACTOR) if "wheel_spin" in self.effects_off else 1)
            object.__setattr__(self, "n_sub", n)
        _check_steps(self.Ts, self.n_sub)
        if self.drive not in DRIVES:
            raise ValueError(f"drive must be one of {DRIVES}, got {self.drive!r}")

    def actuator(self, model: VehicleModel) -> ActuatorLayer:
        """The :class:`~drift.plants.actuator.ActuatorLayer` of the controller's 3-DOF ``model`` on this plant.

        Parameters
        ----------
        model : VehicleModel
        """
        traction = TractionSettings() if self.traction is None else self.traction
        return ActuatorLayer(model, self.params, self.Ts, self.drive, traction)

    def initial_state(self, system: TransformedSystem, start: Sequence[float]) -> np.ndarray:
        """``start``, the 9 STD states; ValueError if they are not finite or the controller's Ts differs.

        Parameters
        ----------
        system, start
            As for :meth:`~drift.simulation.ClosedLoopPlant.initial_state`.
        """
        if self.Ts != system.Ts:
            raise ValueError(f"the plant's Ts = {self.Ts!r} s differs from the controller's {system.Ts!r} s")
        x = np.asarray(start, dtype=float)
        if x.shape != (9,) or not np.all(np.isfinite(x)):
            raise ValueError(f"x0 must be 9 finite numbers (the STD state), got {np.asarray(start).tolist()!r}")
        self.actuator(system.model)
        return x

    def measure(self, system: TransformedSystem, state: np.ndarray) -> np.ndarray:
        """dx = :func:`~drift.plants.std.measured_state` (state) - x_ref.

        Parameters
        ----------
        system, state
            As for :meth:`~drift.simulation.ClosedLoopPlant.measure`.
        """
        return measured_state(state) - system.x_ref

    def step(self, system: TransformedSystem, state: np.ndarray, u: np.ndarray, d: np.ndarray | None) -> PlantStep:
        """The actuator layer's STD input for ``u``, then :func:`~drift.plants.std.std_step` over T_s; the applied input
        is :attr:`~drift.plants.actuator.ActuatorCommand.u_realized`. ValueError for a disturbance ``d``.

        Parameters
        ----------
        system, state, u, d
            As for :meth:`~drift.simulation.ClosedLoopPlant.step`.
        """
        if d is not None:
            raise ValueError("the STD plant takes no additive state disturbance (47)")
        cmd = self.actuator(system.model).command(state, u)
        try:
            x_next = std_step(state, cmd.u_std, self.params, self.Ts, self.n_sub)
        except (ArithmeticError, ValueError) as exc:
            raise PlantStopped("plant failed", str(exc)) from exc
        y = measured_state(x_next)
        if not np.all(np.isfinite(x_next)) or not y[2] > 0:
            raise PlantStopped("plant left its domain", f"x = {x_next.tolist()}")
        rear = std_rear_tire(state, cmd.u_std[1], self.params).Fx
        return PlantStep(x_next, cmd.u_realized, (cmd, rear))

    def trace(self, states: list[np.ndarray], records: list[tuple[ActuatorCommand, float]]) -> STDTrace:
        """The :class:`STDTrace` of a run.

        Parameters
        ----------
        states, records
            As for :meth:`~drift.simulation.ClosedLoopPlant.trace`.
        """
        cmds = [c for c, _ in records]
        n = len(cmds)
        return STDTrace(
            x_std=np.array(states),
            u_std=np.array([c.u_std for c in cmds]).reshape(-1, 2),
            delta_cmd=np.array([c.delta_cmd for c in cmds], dtype=float).reshape(n),
            rear_force=np.array([f for _, f in records], dtype=float).reshape(n),
            rate_limited=_flags(cmds, "rate_limited"),
            acceleration_limited=_flags(cmds, "acceleration_limited"),
            drive_limited=_flags(cmds, "drive_limited"),
            plant=self,
        )


def _flags(cmds: list[ActuatorCommand], name: str) -> np.ndarray:
    return np.array([getattr(c, name) for c in cmds], dtype=bool).reshape(len(cmds))


@dataclass(frozen=True)
class STDTrace:
    """What a closed loop on the STD plant keeps beyond the controller's coordinates; n is the number of steps."""

    __repr__ = short_repr

    x_std: np.ndarray
    """The STD states (n + 1, 9), from x0."""
    u_std: np.ndarray
    """The STD inputs applied (n, 2), from which :func:`~drift.plants.std.std_replay` gives ``x_std``."""
    delta_cmd: np.ndarray
    """Steering angle the inverse tire asked for at each step (n,) (rad)."""
    rear_force: np.ndarray
    """The STD's rear longitudinal tire force at the start of each step (n,) (N)."""
    rate_limited: np.ndarray
    """Steps (n,) whose command the steering-rate (or angle) limit cut."""
    acceleration_limited: np.ndarray
    """Steps (n,) whose command the acceleration limit cut."""
    drive_limited: np.ndarray
    """Steps (n,) whose command the rear tire's extreme force cut."""
    plant: STDPlant
    """The plant."""

    @property
    def beta(self) -> np.ndarray:
        """Sideslip at the centre of gravity (rad), (n + 1,)."""
        return self.x_std[:, 6]
