"""Closed loops of a controller, in the deviation coordinates of (13)-(15), on a plant: the 3-DOF model (1), perturbed
(Figs. 9, 10, 16, 17, :func:`perturbed_plant`) or disturbed by d(k) of (47), or CommonRoad's STD plant
(:class:`drift.plants.STDPlant`). The plant saturates the commanded forces at its own limits (4a), (4b)
(:func:`applied_input`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np

from .control.base import SLACK_TOL, Controller
from .control.validation import finite_tuple
from .errors import DomainError
from .vehicle.model import SAMPLE_TIME, VehicleModel
from .vehicle.pose import Pose, integrate_pose
from .vehicle.transformed import TransformedSystem

__all__ = [
    "ClosedLoopResult",
    "simulate",
    "step_disturbance",
    "DisturbanceSpec",
    "ClosedLoopPlant",
    "PlantStep",
    "PlantStopped",
    "Plant",
    "perturbed_plant",
    "applied_input",
]


@dataclass
class ClosedLoopResult:
    """Record of a closed-loop run of n steps in deviation coordinates."""

    Ts: float
    """Sampling time (s)."""
    dx: np.ndarray
    """Measured state deviations x - x_ref (n + 1, 3) (m/s, rad/s, m/s), from dx(0)."""
    du: np.ndarray
    """Input deviations u - u_ref (n, 2) commanded by the controller (N)."""
    step_success: np.ndarray
    """Whether each step's solve succeeded (n,) (False: the fallback input was applied)."""
    status: list[str]
    """Each step's solver status."""
    fallback: list[str]
    """Each step's fallback (``""`` where the solve succeeded)."""
    solve_time: np.ndarray
    """Wall time of each controller call (n,) (s)."""
    iterations: np.ndarray
    """Solver iterations of each step (n,)."""
    terminated: str = ""
    """``""`` if all steps ran, else why the plant stopped."""
    system: TransformedSystem | None = field(default=None, repr=False)
    """The nominal system (reference and sets)."""
    solver_time: np.ndarray | None = None
    """Time the solver reports for itself (n,) (s). Default: ``solve_time``."""
    reference_fallback: np.ndarray | None = None
    """Steps (n,) where a fast path failed and the reference path answered. Default: none."""
    du_applied: np.ndarray | None = None
    """Input deviations the plant received (n, 2) (N). Default: ``du``."""
    slack: np.ndarray | None = None
    """Each step's :attr:`~drift.control.base.ControlResult.slack` (n,). Default: zeros."""
    capped: np.ndarray | None = None
    """Steps (n,) answered by a solver's best iterate after a work cap
    (:attr:`~drift.control.base.ControlResult.capped`; solved steps of ``step_success``). Default: none."""
    trace: Any = field(default=None, repr=False)
    """What the plant recorded beyond dx (:meth:`ClosedLoopPlant.trace`); None for the 3-DOF plant."""

    def __repr__(self) -> str:
        return (
            f"ClosedLoopResult(steps={len(self.du)}, converged={self.converged()}, solver_failures="
            f"{self.solver_failures}, reference_fallbacks={self.reference_fallbacks}, "
            f"capped_steps={self.capped_steps}, slack_steps={self.slack_steps}, clipped_steps={self.clipped_steps}, "
            f"terminated={self.terminated!r})"
        )

    def __post_init__(self) -> None:
        n = len(self.solve_time)
        if self.solver_time is None:
            self.solver_time = np.asarray(self.solve_time, dtype=float).copy()
        if self.reference_fallback is None:
            self.reference_fallback = np.zeros(n, dtype=bool)
        if self.du_applied is None:
            self.du_applied = np.asarray(self.du, dtype=float).copy()
        if self.slack is None:
            self.slack = np.zeros(n)
        if self.capped is None:
            self.capped = np.zeros(n, dtype=bool)

    @property
    def slack_steps(self) -> int:
        """Steps whose plan used a soft constraint's slack (above :data:`~drift.control.base.SLACK_TOL`)."""
        return int(np.sum(np.asarray(self.slack) > SLACK_TOL))

    @property
    def input_clipped(self) -> np.ndarray:
        """Steps (n,) of bool whose commanded input the plant saturated."""
        return np.any(self.du_applied != self.du, axis=-1) if len(self.du) else np.zeros(0, dtype=bool)

    @property
    def clipped_steps(self) -> int:
        """Number of steps whose commanded input the plant saturated."""
        return int(np.sum(self.input_clipped))

    @property
    def u_applied(self) -> np.ndarray:
        """Absolute inputs the plant received, u_ref + du_applied (N)."""
        return self.du_applied + self.system.u_ref

    @property
    def failed_steps(self) -> int:
        """Solves that used their fallback, plus the step at which the plant stopped."""
        return self.solver_failures + (1 if self.terminated else 0)

    @property
    def reference_fallbacks(self) -> int:
        """Number of steps the reference path answered."""
        return int(np.sum(self.reference_fallback))

    @property
    def capped_steps(self) -> int:
        """Number of steps a solver's best iterate answered after a work cap."""
        return int(np.sum(self.capped))

    @property
    def t(self) -> np.ndarray:
        """Time of each state sample (s)."""
        return self.Ts * np.arange(len(self.dx))

    @property
    def x(self) -> np.ndarray:
        """Absolute states x_ref + dx (m/s, rad/s, m/s)."""
        return self.dx + self.system.x_ref

    @property
    def u(self) -> np.ndarray:
        """Absolute commanded inputs u_ref + du (N)."""
        return self.du + self.system.u_ref

    @property
    def solver_failures(self) -> int:
        """Number of steps whose solve failed and used the fallback."""
        return int(np.sum(~self.step_success))

    def pose(self, X0: float = 0.0, Y0: float = 0.0, psi0: float = 0.0) -> Pose:
        """Position and heading of the car along the run (Fig. 8), :func:`drift.vehicle.pose.integrate_pose`.

        Parameters
        ----------
        X0, Y0, psi0 : float (m, m, rad)
        """
        return integrate_pose(self.x, self.Ts, X0, Y0, psi0)

    def converged(self, tol: Sequence[float] = (0.05, 0.005, 0.05), window: int = 50) -> bool:
        """Whether the run completed and abs(dx) <= ``tol`` (m/s, rad/s, m/s; about 1 % of the reference drift state by
        default) over the last ``window`` samples.

        Parameters
        ----------
        tol, window : 3 floats, int
        """
        if self.terminated or len(self.dx) <= window:
            return False
        return bool(np.all(np.abs(self.dx[-window:]) <= np.asarray(tol)))

    def max_constraint_violation(self) -> float:
        """Largest violation of Delta X (17b) by the states or of Delta U (17a) by the commanded inputs."""
        sx = self.system.state_set.violation(self.dx)
        su = self.system.input_set.violation(self.du) if len(self.du) else np.zeros(1)
        return float(max(np.max(sx), np.max(su)))

    def summary(self, **converged_kwargs) -> dict:
        """The run's record in ``results.json`` (no solve times: they belong to :mod:`drift.bench`): :meth:`converged`,
        the final error, :meth:`max_constraint_violation` and the counts of the properties of the same names.

        ``clipped_steps`` counts the steps whose commanded force the plant saturated at its tires' friction limits
        mu F_z (4a), (4b): what the tires do with a force beyond them, not a failure. A controller that plans at the
        limits, as at a drift, is clipped often, and more so on a plant with less friction than its model.

        Parameters
        ----------
        **converged_kwargs
            Passed to :meth:`converged`.
        """
        return {
            "converged": self.converged(**converged_kwargs),
            "final_error": [float(v) for v in self.dx[-1]],
            "max_constraint_violation": self.max_constraint_violation(),
            "solver_failures": self.solver_failures,
            "reference_fallbacks": self.reference_fallbacks,
            "capped_steps": self.capped_steps,
            "failed_steps": self.failed_steps,
            "clipped_steps": self.clipped_steps,
            "slack_steps": self.slack_steps,
            "steps": int(len(self.du)),
            "terminated": self.terminated,
        }


def step_disturbance(value: Sequence[float], k_start: int, k_end: int) -> Callable[[int], np.ndarray]:
    """The disturbance d(k) = ``value`` (m/s, rad/s, m/s per step) for k_start <= k <= k_end, else 0, as in eq. (47).

    Parameters
    ----------
    value : sequence of 3 floats
    k_start, k_end : int
    """
    v = np.asarray(value, dtype=float)
    return lambda k: v if k_start <= k <= k_end else np.zeros_like(v)


@dataclass(frozen=True)
class DisturbanceSpec:
    """The additive state disturbance d(k) of eq. (47) by numbers (picklable, hashable), in m/s, rad/s, m/s per step;
    ValueError for non-finite values or a negative ``noise_std``."""

    value: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """The pulse, added for k_start <= k <= k_end."""
    k_start: int = 0
    """First step of the pulse."""
    k_end: int = -1
    """Last step of the pulse (before ``k_start``: no pulse)."""
    noise_std: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Standard deviation of white noise added every step, drawn from the run's seed, >= 0."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", finite_tuple(self.value, 3, "disturbance value"))
        object.__setattr__(self, "noise_std", finite_tuple(self.noise_std, 3, "disturbance noise_std"))
        if min(self.noise_std) < 0:
            raise ValueError(f"disturbance noise_std must be >= 0, got {self.noise_std}")

    def function(self, seed: int, n_steps: int) -> Callable[[int], np.ndarray]:
        """The callable k -> d(k) (3,) of a run of ``n_steps`` steps whose noise is drawn with ``seed``.

        Parameters
        ----------
        seed, n_steps : int
        """
        pulse = step_disturbance(self.value, self.k_start, self.k_end)
        if not any(self.noise_std):
            return pulse
        noise = np.random.default_rng(seed).normal(size=(n_steps, 3)) * np.asarray(self.noise_std)
        return lambda k: pulse(k) + noise[k]


class PlantStopped(Exception):
    """Raised by :meth:`ClosedLoopPlant.step` when the plant cannot go on; the run ends with ``terminated`` =
    ``f"{reason} at step {k}: {detail}"``.

    Parameters
    ----------
    reason, detail : str
        What happened (e.g. ``"plant left its domain"``), and the state or the error that shows it.
    """

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason
        self.detail = detail


@dataclass(frozen=True)
class PlantStep:
    """One sampling interval of a plant (:meth:`ClosedLoopPlant.step`)."""

    state: np.ndarray
    """The plant's state at the end of the interval, in its own coordinates."""
    u_applied: np.ndarray | None
    """The input [F_yf, F_xr] (N) the plant received; None: the commanded input."""
    record: Any = None
    """What the plant keeps of the step for :meth:`ClosedLoopPlant.trace`."""


class ClosedLoopPlant(Protocol):
    """What :func:`simulate` needs of a plant; each method gets the controller's ``system``, and the plant keeps its
    state in coordinates of its own."""

    Ts: float
    """Sampling time (s)."""

    def initial_state(self, system: TransformedSystem, start: Sequence[float]) -> np.ndarray:
        """The plant's state at k = 0 from ``start`` as the plant reads it; ValueError if it does not fit the plant.

        Parameters
        ----------
        system, start : TransformedSystem, sequence of float
        """
        ...

    def measure(self, system: TransformedSystem, state: np.ndarray) -> np.ndarray:
        """The controller's measurement dx = [v_y, gamma, v_x] - x_ref (3,) of the plant's ``state``.

        Parameters
        ----------
        system, state : TransformedSystem, ndarray
        """
        ...

    def step(self, system: TransformedSystem, state: np.ndarray, u: np.ndarray, d: np.ndarray | None) -> PlantStep:
        """One sampling interval from ``state`` under the commanded input ``u`` [F_yf, F_xr] (N), of which the plant
        applies what its tires give, plus d(k) (3,) of (47) if not None; :class:`PlantStopped` if the plant failed.

        Parameters
        ----------
        system : TransformedSystem
        state : ndarray
        u : ndarray (2,)
        d : ndarray or None
        """
        ...

    def trace(self, states: list[np.ndarray], records: list[Any]) -> Any:
        """What the run keeps of the plant (:attr:`ClosedLoopResult.trace`), or None.

        Parameters
        ----------
        states, records : list
            The plant's states from k = 0 (n + 1), and each step's :attr:`PlantStep.record` (n).
        """
        ...


@dataclass(frozen=True)
class Plant:
    """The 3-DOF plant, its state dx = x - x_ref, x_ref the controller's (need not be an equilibrium of ``model``)."""

    model: VehicleModel
    """The plant's model (any object with ``step(x, u, Ts)`` and ``params``)."""
    Ts: float = SAMPLE_TIME
    """Sampling time (s)."""

    def initial_state(self, system: TransformedSystem, start: Sequence[float]) -> np.ndarray:
        """dx(0) (3,) = ``start`` (m/s, rad/s, m/s).

        Parameters
        ----------
        system, start
            As for :meth:`ClosedLoopPlant.initial_state`.
        """
        return np.asarray(start, dtype=float).reshape(3)

    def measure(self, system: TransformedSystem, state: np.ndarray) -> np.ndarray:
        """``state`` itself: dx, measured exactly.

        Parameters
        ----------
        system, state
            As for :meth:`ClosedLoopPlant.measure`.
        """
        return state

    def step(self, system: TransformedSystem, state: np.ndarray, u: np.ndarray, d: np.ndarray | None) -> PlantStep:
        """The model (1) over T_s under ``u`` saturated by :func:`applied_input`, plus d(k) (47); PlantStopped on a
        :class:`~drift.errors.DomainError`, a non-finite state or v_x <= 0.

        Parameters
        ----------
        system, state, u, d
            As for :meth:`ClosedLoopPlant.step`.
        """
        applied = applied_input(u, self.model.params)
        clipped = bool(np.any(applied != u))
        try:
            x_next = self.model.step(system.x_ref + state, applied, self.Ts)
        except DomainError as exc:
            raise PlantStopped("plant left its domain", str(exc)) from exc
        if d is not None:
            x_next = x_next + d
        if not np.all(np.isfinite(x_next)) or x_next[2] <= 0:
            raise PlantStopped("plant left its domain", f"x = {x_next}")
        return PlantStep(x_next - system.x_ref, applied if clipped else None)

    def trace(self, states: list[np.ndarray], records: list[Any]) -> None:
        """None: the result's dx is the whole state of the 3-DOF plant.

        Parameters
        ----------
        states, records
            Ignored.
        """
        return None


def perturbed_plant(system: TransformedSystem, d_mu: float = 0.0, d_Cx: float = 0.0, d_Cy: float = 0.0) -> Plant:
    """The plant of ``system`` with mu + d_mu, C_x + d_Cx, C_y + d_Cy (-) and the nominal reading of (4c) (Section 4);
    ValueError if the perturbed parameters are not physical.

    Parameters
    ----------
    system : TransformedSystem
    d_mu, d_Cx, d_Cy : float
    """
    p = system.model.params
    params = replace(p, mu=p.mu + d_mu, C_x=p.C_x + d_Cx, C_y=p.C_y + d_Cy)
    return Plant(VehicleModel(params, rear_limit=system.model.rear_limit), system.Ts)


def applied_input(u: np.ndarray, params) -> np.ndarray:
    """The input (..., 2) the plant's tires can give: the commanded absolute ``u`` = [F_yf, F_xr] (N) saturated at mu
    F_zf (4a) and mu F_zr (4b) of the plant's ``params``.

    Parameters
    ----------
    u : ndarray (..., 2)
    params : VehicleParams
    """
    limit = np.array([params.Fyf_max, params.Fxr_max])
    return np.clip(np.asarray(u, dtype=float), -limit, limit)


def simulate(
    system: TransformedSystem,
    controller: Controller,
    dx0: Sequence[float],
    n_steps: int,
    plant: TransformedSystem | ClosedLoopPlant | None = None,
    disturbance: Callable[[int], np.ndarray] | None = None,
) -> ClosedLoopResult:
    """Run ``controller`` in closed loop for ``n_steps`` samples, or until the plant stops (``terminated``).

    The controller is reset first, and one with an ``initialize(dx0)`` method
    (:meth:`~drift.realtime.rti.RTINMPC.initialize`) is initialized outside the timed steps.

    Parameters
    ----------
    system : TransformedSystem
        Nominal system: the controller's reference and constraints.
    controller : Controller
    dx0 : sequence of float
        The initial state as the plant reads it: dx(0) (m/s, rad/s, m/s) in Delta X for the 3-DOF plant, the 9 STD
        states for :class:`drift.plants.STDPlant`.
    n_steps : int
        >= 1.
    plant : TransformedSystem or ClosedLoopPlant, optional
        Default: ``system``.
    disturbance : callable k -> ndarray (3,), optional
        d(k) of eq. (47), for 3-DOF plants.

    Raises
    ------
    ValueError
        For an argument out of range or a start the plant rejects.
    RuntimeError
        For a non-finite input from the controller.
    """
    if isinstance(n_steps, bool) or int(n_steps) != n_steps or n_steps < 1:
        raise ValueError(f"n_steps must be an integer >= 1, got {n_steps!r}")
    plant = system if plant is None else plant
    if isinstance(plant, TransformedSystem):
        plant = Plant(plant.model, plant.Ts)
    state = plant.initial_state(system, dx0)
    dx0 = plant.measure(system, state)
    system.state_set.require(dx0, "initial state deviation dx0")
    controller.reset()
    initialize = getattr(controller, "initialize", None)
    if callable(initialize):  # a controller prepared before the first sample (the RTI's initialization)
        initialize(dx0)
    states, dxs, dus, ok, status, fallback, times, iters = [state], [dx0], [], [], [], [], [], []
    inner, ref_fb, capped, applied, slack, records = [], [], [], [], [], []
    terminated = ""
    for k in range(int(n_steps)):
        res = controller.solve(dxs[-1])
        du = np.asarray(res.du, dtype=float).reshape(2)
        if not np.all(np.isfinite(du)):
            raise RuntimeError(f"controller returned a non-finite input {du} at step {k} (status {res.status})")
        d = None if disturbance is None else np.asarray(disturbance(k), dtype=float)
        try:
            out = plant.step(system, states[-1], system.u_ref + du, d)
        except PlantStopped as exc:
            terminated = f"{exc.reason} at step {k}: {exc.detail}"
            break
        dus.append(du)
        applied.append(du if out.u_applied is None else out.u_applied - system.u_ref)
        ok.append(bool(res.success))
        status.append(res.status)
        fallback.append(res.fallback)
        times.append(res.solve_time)
        inner.append(res.solve_time if res.solver_time is None else res.solver_time)
        ref_fb.append(bool(res.reference_fallback))
        capped.append(bool(res.capped))
        slack.append(float(res.slack))
        iters.append(res.iterations)
        records.append(out.record)
        states.append(out.state)
        dxs.append(plant.measure(system, out.state))
    return ClosedLoopResult(
        Ts=system.Ts,
        dx=np.array(dxs),
        du=np.array(dus).reshape(-1, 2),
        step_success=np.array(ok, dtype=bool),
        status=status,
        fallback=fallback,
        solve_time=np.array(times),
        iterations=np.array(iters, dtype=int),
        terminated=terminated,
        system=system,
        solver_time=np.array(inner, dtype=float),
        reference_fallback=np.array(ref_fb, dtype=bool),
        du_applied=np.array(applied).reshape(-1, 2),
        slack=np.array(slack, dtype=float),
        capped=np.array(capped, dtype=bool),
        trace=plant.trace(states, records),
    )
