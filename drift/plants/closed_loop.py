"""The closed loop of a ``drift`` controller on CommonRoad's STD plant.

:class:`STDPlant` holds the plant (a CommonRoad car, effects switched off, T_s, RK4 sub-steps);
:func:`simulate_std` runs a controller designed on the 3-DOF model through the actuator layer
(:mod:`drift.plants.actuator`) on it and returns an :class:`STDRun`, whose ``run`` is the
:class:`~drift.simulation.ClosedLoopResult` of the other closed loops of ``drift``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..control.base import Controller
from ..simulation import ClosedLoopResult
from ..vehicle.model import SAMPLE_TIME, VehicleModel
from ..vehicle.transformed import TransformedSystem
from .actuator import ActuatorCommand, ActuatorLayer, Drive, TractionSettings
from .effects import WHEEL_INERTIA_FACTOR, without_effect
from .std import STD_SUBSTEPS, _check_steps, measured_state, std_parameters, std_rear_tire, std_step

__all__ = ["STDPlant", "STDRun", "simulate_std"]


@dataclass(frozen=True)
class STDPlant:
    """The STD plant: CommonRoad parameters, the vehicle's name, T_s, the RK4 sub-steps, effects off.

    Parameters
    ----------
    vehicle : str
        One of :data:`~drift.plants.std.VEHICLES`.
    effects_off : tuple of str
        Effects of :data:`~drift.plants.effects.EFFECTS` switched off (:func:`~drift.plants.effects.without_effect`),
        in order.
    Ts : float
        Sampling interval (s), > 0.
    n_sub : int, optional
        RK4 sub-steps per interval; :data:`~drift.plants.std.STD_SUBSTEPS` by default, times
        :data:`~drift.plants.effects.WHEEL_INERTIA_FACTOR` with ``"wheel_spin"`` off.

    Raises
    ------
    ValueError
        An unknown vehicle or effect, ``Ts`` not > 0, or ``n_sub`` < 1.
    """

    vehicle: str = "parameters_vehicle2"
    effects_off: tuple[str, ...] = ()
    Ts: float = SAMPLE_TIME
    n_sub: int | None = None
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

    def step(self, x: Sequence[float], u: Sequence[float]) -> np.ndarray:
        """One sampling interval, :func:`~drift.plants.std.std_step` with this plant's parameters.

        Parameters
        ----------
        x : sequence of 9 floats
            STD state.
        u : sequence of 2 floats
            STD input (steering velocity (rad/s), acceleration (m/s^2)).

        Returns
        -------
        ndarray (9,)
        """
        return std_step(x, u, self.params, self.Ts, self.n_sub)

    def actuator(
        self, model: VehicleModel, drive: Drive = "traction", traction: TractionSettings | None = None
    ) -> ActuatorLayer:
        """The :class:`~drift.plants.actuator.ActuatorLayer` of a controller's model on this plant.

        Parameters
        ----------
        model : VehicleModel
            The controller's 3-DOF model.
        drive : {"traction", "direct"}
            The drive rule (:mod:`drift.plants.actuator`).
        traction : TractionSettings, optional
            Settings of the ``"traction"`` drive; the defaults if omitted.

        Returns
        -------
        ActuatorLayer
        """
        return ActuatorLayer(model, self.params, self.Ts, drive, TractionSettings() if traction is None else traction)


@dataclass(frozen=True)
class STDRun:
    """A closed loop on the STD plant (:func:`simulate_std`).

    Attributes
    ----------
    run : ClosedLoopResult
        In the controller's coordinates: the measured deviations dx = [v_y, gamma, v_x] - x_ref, the commanded
        du and, as ``du_applied``, the force input the actuator layer aimed at
        (:class:`~drift.plants.actuator.ActuatorCommand`); every step's status, fallback, reference fallback
        and slack.
    x_std : ndarray (n + 1, 9)
        The STD states (:data:`~drift.plants.std.STD_STATES`), from x0.
    u_std : ndarray (n, 2)
        The STD inputs applied (:data:`~drift.plants.std.STD_INPUTS`); :func:`~drift.plants.std.std_replay`
        of ``x_std[0]`` and ``u_std`` gives ``x_std``.
    delta_cmd : ndarray (n,)
        Steering angle the inverse tire asked for at each step (rad).
    rear_force : ndarray (n,)
        The STD's rear longitudinal tire force at the start of each step under its input (N).
    rate_limited, acceleration_limited, drive_limited : ndarray (n,) of bool
        Steps whose command the steering-rate (or angle) limit, the acceleration limit or the rear tire
        (``"traction"`` drive) cut.
    plant : STDPlant
        The plant.
    drive : str
        The actuator layer's drive rule.
    """

    run: ClosedLoopResult
    x_std: np.ndarray
    u_std: np.ndarray
    delta_cmd: np.ndarray
    rear_force: np.ndarray
    rate_limited: np.ndarray
    acceleration_limited: np.ndarray
    drive_limited: np.ndarray
    plant: STDPlant
    drive: str

    @property
    def beta(self) -> np.ndarray:
        """Sideslip at the centre of gravity (rad), (n + 1,)."""
        return self.x_std[:, 6]

    @property
    def t(self) -> np.ndarray:
        """Time of each state sample (s), (n + 1,)."""
        return self.plant.Ts * np.arange(len(self.x_std))

    @property
    def rear_force_command(self) -> np.ndarray:
        """The rear force F_xr the controller commanded at each step (N), (n,)."""
        return self.run.u[:, 1]


def _flags(cmds: list[ActuatorCommand], name: str) -> np.ndarray:
    return np.array([getattr(c, name) for c in cmds], dtype=bool).reshape(len(cmds))


def simulate_std(
    system: TransformedSystem,
    controller: Controller,
    x0: Sequence[float],
    n_steps: int,
    plant: STDPlant | None = None,
    drive: Drive = "traction",
    traction: TractionSettings | None = None,
) -> STDRun:
    """Run ``controller`` in closed loop on the STD plant for ``n_steps`` samples.

    Each step measures dx = :func:`~drift.plants.std.measured_state` (x) - x_ref, asks the controller for
    du, turns u_ref + du into STD inputs with the actuator layer of ``system.model`` and integrates the STD
    over T_s (:meth:`STDPlant.step`).  The run stops early, with ``terminated`` set, if the STD state stops
    being finite, the measured v_x drops to 0 or the raw model raises; no NaN is recorded.

    Parameters
    ----------
    system : TransformedSystem
        The controller's model (the fitted car) and its reference; defines dx and du.
    controller : Controller
        Works on deviations dx from ``system.x_ref``.
    x0 : sequence of 9 floats
        Initial STD state (:data:`~drift.plants.std.STD_STATES`); its measured deviation must lie in Delta X
        (17b).
    n_steps : int
        Number of control steps, >= 1.
    plant : STDPlant, optional
        ``STDPlant()`` (parameters_vehicle2, every effect on) by default; its Ts must equal ``system.Ts``.
    drive : {"traction", "direct"}
        The actuator layer's drive rule (:mod:`drift.plants.actuator`).
    traction : TractionSettings, optional
        Settings of the ``"traction"`` drive.

    Returns
    -------
    STDRun

    Raises
    ------
    ValueError
        ``n_steps`` < 1, a plant whose Ts differs from the system's, ``x0`` not 9 finite numbers, or its
        measured deviation outside Delta X.
    RuntimeError
        The controller returned a non-finite input.
    """
    if isinstance(n_steps, bool) or int(n_steps) != n_steps or n_steps < 1:
        raise ValueError(f"n_steps must be an integer >= 1, got {n_steps!r}")
    plant = STDPlant() if plant is None else plant
    if plant.Ts != system.Ts:
        raise ValueError(f"the plant's Ts = {plant.Ts!r} s differs from the controller's {system.Ts!r} s")
    x = np.asarray(x0, dtype=float)
    if x.shape != (9,) or not np.all(np.isfinite(x)):
        raise ValueError(f"x0 must be 9 finite numbers (the STD state), got {np.asarray(x0).tolist()!r}")
    dx = measured_state(x) - system.x_ref
    system.state_set.require(dx, "measured initial deviation dx0")
    actuator = plant.actuator(system.model, drive, traction)
    controller.reset()
    xs, dxs, rows, cmds = [x], [dx], [], []
    terminated = ""
    for k in range(int(n_steps)):
        res = controller.solve(dxs[-1])
        du = np.asarray(res.du, dtype=float).reshape(2)
        if not np.all(np.isfinite(du)):
            raise RuntimeError(f"controller returned a non-finite input {du} at step {k} (status {res.status})")
        cmd = actuator.command(xs[-1], system.u_ref + du)
        try:
            x_next = plant.step(xs[-1], cmd.u_std)
        except (ArithmeticError, ValueError) as exc:
            terminated = f"plant failed at step {k}: {exc}"
            break
        y = measured_state(x_next)
        if not np.all(np.isfinite(x_next)) or not y[2] > 0:
            terminated = f"plant left its domain at step {k}: x = {x_next.tolist()}"
            break
        rows.append(res)
        cmds.append(cmd)
        xs.append(x_next)
        dxs.append(y - system.x_ref)
    n = len(rows)
    run = ClosedLoopResult(
        Ts=system.Ts,
        dx=np.array(dxs),
        du=np.array([np.asarray(r.du, dtype=float).reshape(2) for r in rows]).reshape(-1, 2),
        step_success=np.array([bool(r.success) for r in rows], dtype=bool),
        status=[r.status for r in rows],
        fallback=[r.fallback for r in rows],
        solve_time=np.array([r.solve_time for r in rows], dtype=float),
        iterations=np.array([r.iterations for r in rows], dtype=int),
        terminated=terminated,
        system=system,
        solver_time=np.array([r.solve_time if r.solver_time is None else r.solver_time for r in rows], dtype=float),
        reference_fallback=np.array([bool(r.reference_fallback) for r in rows], dtype=bool),
        du_applied=np.array([c.u_realized - system.u_ref for c in cmds]).reshape(-1, 2),
        slack=np.array([float(r.slack) for r in rows], dtype=float),
    )
    rear = [std_rear_tire(xs[k], cmds[k].u_std[1], plant.params).Fx for k in range(n)]
    return STDRun(
        run=run,
        x_std=np.array(xs),
        u_std=np.array([c.u_std for c in cmds]).reshape(-1, 2),
        delta_cmd=np.array([c.delta_cmd for c in cmds], dtype=float).reshape(n),
        rear_force=np.array(rear, dtype=float).reshape(n),
        rate_limited=_flags(cmds, "rate_limited"),
        acceleration_limited=_flags(cmds, "acceleration_limited"),
        drive_limited=_flags(cmds, "drive_limited"),
        plant=plant,
        drive=drive,
    )
