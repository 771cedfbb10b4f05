"""Closed-loop simulation of a controller on the nonlinear plant (11), with the disturbance (47).

:func:`simulate` runs a :class:`~drift.control.base.Controller` (deviation
coordinates of the transformed system (13)-(15)) against a plant: the nominal
system, or a :class:`Plant` with other parameters (:func:`perturbed_plant`,
the setting of Figs. 9, 10, 16, 17), optionally with an additive state
disturbance d(k) (:class:`DisturbanceSpec`, eq. (47)).  Every step's solver
status, fallback and reference fallback is recorded in the
:class:`ClosedLoopResult`; no NaN is recorded.

The plant is physical: the tires give at most their friction limits.  The
commanded forces enter the model (1) only after saturation at the plant's
own limits, |F_yf| <= mu F_zf (4a) and |F_xr| <= mu F_zr (4b)
(:func:`applied_input`); the result keeps the commanded and the applied
input of every step and counts the steps where they differ.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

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
    "Plant",
    "perturbed_plant",
    "applied_input",
]


@dataclass
class ClosedLoopResult:
    """Record of a closed-loop run in deviation coordinates.

    Attributes
    ----------
    Ts : float
        Sampling time (s).
    dx : ndarray (n + 1, 3)
        State deviations x - x_ref (m/s, rad/s, m/s), from dx(0).
    du : ndarray (n, 2)
        Input deviations u - u_ref commanded by the controller (N).
    step_success : ndarray (n,) of bool
        Whether each step's solve succeeded (False: the fallback input was applied).
    status : list of str
        Each step's solver status.
    fallback : list of str
        Each step's fallback (``""`` where the solve succeeded).
    solve_time : ndarray (n,)
        Wall time of each controller call (s).
    iterations : ndarray (n,) of int
        Solver iterations of each step.
    terminated : str
        ``""`` if all steps ran, else the reason the plant left its domain.
    system : TransformedSystem or None
        The nominal system (reference and sets).
    solver_time : ndarray (n,), optional
        Time the solver reports for itself (s); equal to ``solve_time`` where
        it reports none.
    reference_fallback : ndarray (n,) of bool, optional
        The steps where a fast path failed and the reference path answered.
    du_applied : ndarray (n, 2), optional
        Input deviations the plant received (N): ``du`` saturated at the
        plant's friction limits (4a), (4b); equal to ``du`` if not given.
    slack : ndarray (n,), optional
        Each step's :attr:`~drift.control.base.ControlResult.slack` (0 for hard constraints); zeros if not
        given.
    """

    Ts: float
    dx: np.ndarray
    du: np.ndarray
    step_success: np.ndarray
    status: list[str]
    fallback: list[str]
    solve_time: np.ndarray
    iterations: np.ndarray
    terminated: str = ""
    system: TransformedSystem | None = field(default=None, repr=False)
    solver_time: np.ndarray | None = None
    reference_fallback: np.ndarray | None = None
    du_applied: np.ndarray | None = None
    slack: np.ndarray | None = None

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

    @property
    def slack_steps(self) -> int:
        """Number of steps whose plan used a soft constraint's slack (above :data:`~drift.control.base.SLACK_TOL`)."""
        return int(np.sum(np.asarray(self.slack) > SLACK_TOL))

    @property
    def input_clipped(self) -> np.ndarray:
        """Steps (n,) of bool whose commanded input exceeded the plant's friction limits and was saturated."""
        return np.any(self.du_applied != self.du, axis=-1) if len(self.du) else np.zeros(0, dtype=bool)

    @property
    def clipped_steps(self) -> int:
        """Number of steps whose commanded input the plant saturated at its friction limits (4a), (4b)."""
        return int(np.sum(self.input_clipped))

    @property
    def u_applied(self) -> np.ndarray:
        """Absolute inputs the plant received, u_ref + du_applied (N)."""
        return self.du_applied + self.system.u_ref

    @property
    def failed_steps(self) -> int:
        """Failed steps: solves that used their fallback, plus the step at which the plant left its domain."""
        return self.solver_failures + (1 if self.terminated else 0)

    @property
    def reference_fallbacks(self) -> int:
        """Number of steps where a fast solver path failed and the reference path answered."""
        return int(np.sum(self.reference_fallback))

    @property
    def t(self) -> np.ndarray:
        """Time of each state sample (s)."""
        return self.Ts * np.arange(len(self.dx))

    @property
    def x(self) -> np.ndarray:
        """Absolute states x = x_ref + dx (m/s, rad/s, m/s)."""
        return self.dx + self.system.x_ref

    @property
    def u(self) -> np.ndarray:
        """Absolute inputs u = u_ref + du (N)."""
        return self.du + self.system.u_ref

    @property
    def solver_failures(self) -> int:
        """Number of steps whose solve failed and used the fallback."""
        return int(np.sum(~self.step_success))

    def pose(self, X0: float = 0.0, Y0: float = 0.0, psi0: float = 0.0) -> Pose:
        """Position and heading of the car along the run (Fig. 8), :func:`drift.vehicle.pose.integrate_pose`.

        Parameters
        ----------
        X0, Y0 : float
            Initial position (m).
        psi0 : float
            Initial heading (rad).

        Returns
        -------
        Pose
        """
        return integrate_pose(self.x, self.Ts, X0, Y0, psi0)

    def converged(self, tol: Sequence[float] = (0.05, 0.005, 0.05), window: int = 50) -> bool:
        """True if the run completed and |dx| <= tol over the last ``window`` samples.

        Parameters
        ----------
        tol : sequence of 3 floats
            Tolerance on |dx| (m/s, rad/s, m/s); the default is about 1 % of
            the reference drift state (see the notebooks for the choice).
        window : int
            Number of final samples checked.

        Returns
        -------
        bool
        """
        if self.terminated or len(self.dx) <= window:
            return False
        return bool(np.all(np.abs(self.dx[-window:]) <= np.asarray(tol)))

    def max_constraint_violation(self) -> float:
        """Largest violation of Delta X (17b) by the states or Delta U (17a) by the inputs (SI units)."""
        sx = self.system.state_set.violation(self.dx)
        su = self.system.input_set.violation(self.du) if len(self.du) else np.zeros(1)
        return float(max(np.max(sx), np.max(su)))

    def summary(self, **converged_kwargs) -> dict:
        """JSON-ready summary with the keys used in ``results.json``.

        Solve times are left out on purpose: they differ from run to run, and
        ``results.json`` must not (timings belong to :mod:`drift.bench`).

        Parameters
        ----------
        **converged_kwargs
            Passed to :meth:`converged` (``tol``, ``window``).

        Returns
        -------
        dict
            ``converged``, ``final_error``, ``max_constraint_violation`` (of
            the commanded inputs), ``solver_failures``, ``reference_fallbacks``,
            ``failed_steps``, ``clipped_steps``, ``slack_steps``, ``steps``, ``terminated``.
        """
        return {
            "converged": self.converged(**converged_kwargs),
            "final_error": [float(v) for v in self.dx[-1]],
            "max_constraint_violation": self.max_constraint_violation(),
            "solver_failures": self.solver_failures,
            "reference_fallbacks": self.reference_fallbacks,
            "failed_steps": self.failed_steps,
            "clipped_steps": self.clipped_steps,
            "slack_steps": self.slack_steps,
            "steps": int(len(self.du)),
            "terminated": self.terminated,
        }


def step_disturbance(value: Sequence[float], k_start: int, k_end: int) -> Callable[[int], np.ndarray]:
    """Disturbance d(k) = value for k_start <= k <= k_end, else 0, as in eq. (47).

    Parameters
    ----------
    value : sequence of 3 floats
        d during the pulse (m/s, rad/s, m/s per step).
    k_start, k_end : int
        First and last step of the pulse.

    Returns
    -------
    callable k -> ndarray (3,)
    """
    v = np.asarray(value, dtype=float)
    return lambda k: v if k_start <= k <= k_end else np.zeros_like(v)


@dataclass(frozen=True)
class DisturbanceSpec:
    """Additive state disturbance d(k) of eq. (47), described by numbers (picklable, hashable).

    ``value`` for k_start <= k <= k_end, plus optional white noise of standard
    deviation ``noise_std`` drawn from the run's seed.

    Parameters
    ----------
    value : 3 floats
        Pulse (m/s, rad/s, m/s per step).
    k_start, k_end : int
        First and last step of the pulse (``k_end < k_start``: no pulse).
    noise_std : 3 floats
        Standard deviation of the noise (m/s, rad/s, m/s per step), >= 0.

    Raises
    ------
    ValueError
        Non-finite values or a negative ``noise_std``.
    """

    value: tuple[float, float, float] = (0.0, 0.0, 0.0)
    k_start: int = 0
    k_end: int = -1
    noise_std: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", finite_tuple(self.value, 3, "disturbance value"))
        object.__setattr__(self, "noise_std", finite_tuple(self.noise_std, 3, "disturbance noise_std"))
        if min(self.noise_std) < 0:
            raise ValueError(f"disturbance noise_std must be >= 0, got {self.noise_std}")

    def function(self, seed: int, n_steps: int) -> Callable[[int], np.ndarray]:
        """The callable k -> d(k) used by :func:`simulate`.

        Parameters
        ----------
        seed : int
            Seed of the noise (unused without noise).
        n_steps : int
            Steps of the run (length of the noise sequence).

        Returns
        -------
        callable k -> ndarray (3,)
        """
        pulse = step_disturbance(self.value, self.k_start, self.k_end)
        if not any(self.noise_std):
            return pulse
        noise = np.random.default_rng(seed).normal(size=(n_steps, 3)) * np.asarray(self.noise_std)
        return lambda k: pulse(k) + noise[k]


@dataclass(frozen=True)
class Plant:
    """The simulated plant: a vehicle model and T_s.

    Unlike a :class:`~drift.vehicle.transformed.TransformedSystem` it need not
    have the controller's reference as an equilibrium (:func:`simulate` only
    uses ``model.step`` and ``Ts``).

    Parameters
    ----------
    model : VehicleModel
        The plant's model (any object with ``step(x, u, Ts)``).
    Ts : float
        Sampling time (s).
    """

    model: VehicleModel
    Ts: float = SAMPLE_TIME


def perturbed_plant(system: TransformedSystem, d_mu: float = 0.0, d_Cx: float = 0.0, d_Cy: float = 0.0) -> Plant:
    """Plant with mu + d_mu, C_x + d_Cx, C_y + d_Cy and the nominal reading of (4c) (Section 4).

    Parameters
    ----------
    system : TransformedSystem
        The nominal system whose model is perturbed.
    d_mu, d_Cx, d_Cy : float
        Parameter deviations (-).

    Returns
    -------
    Plant

    Raises
    ------
    ValueError
        The perturbed parameters are not physical (e.g. mu + d_mu <= 0).
    """
    p = system.model.params
    params = replace(p, mu=p.mu + d_mu, C_x=p.C_x + d_Cx, C_y=p.C_y + d_Cy)
    return Plant(VehicleModel(params, rear_limit=system.model.rear_limit), system.Ts)


def applied_input(u: np.ndarray, params) -> np.ndarray:
    """The input the plant's tires can give: u = [F_yf, F_xr] saturated at (4a), (4b).

    Parameters
    ----------
    u : ndarray (..., 2)
        Commanded absolute input [F_yf, F_xr] (N).
    params : VehicleParams
        The plant's parameters (its mu and axle loads set the limits mu F_zf, mu F_zr).

    Returns
    -------
    ndarray (..., 2)
        The applied input (N); equal to ``u`` wherever ``u`` lies in U (12a).
    """
    limit = np.array([params.Fyf_max, params.Fxr_max])
    return np.clip(np.asarray(u, dtype=float), -limit, limit)


def simulate(
    system: TransformedSystem,
    controller: Controller,
    dx0: Sequence[float],
    n_steps: int,
    plant: TransformedSystem | Plant | None = None,
    disturbance: Callable[[int], np.ndarray] | None = None,
) -> ClosedLoopResult:
    """Run ``controller`` in closed loop for ``n_steps`` samples.

    The run stops early, with ``terminated`` set, if the plant leaves its
    domain (v_x <= 0 or a non-finite state); no NaN is recorded.  The controller
    is reset, and if it has an ``initialize(dx0)`` method (the real-time
    iteration's :meth:`~drift.control.rti.RTINMPC.initialize`) that is called
    with dx(0) before the first sample, outside the timed steps.  The plant
    receives the commanded input saturated at its own friction limits
    (:func:`applied_input`); both are recorded.

    Parameters
    ----------
    system : TransformedSystem
        Nominal transformed system; defines the reference and the constraints.
    controller : Controller
        Works on deviations dx from ``system.x_ref``.
    dx0 : sequence of 3 floats
        Initial deviation dx(0) (m/s, rad/s, m/s); must lie in Delta X.
    n_steps : int
        Number of control steps (each T_s long), >= 1.
    plant : TransformedSystem or Plant, optional
        The plant actually simulated, e.g. with perturbed parameters.  It is
        stepped in absolute coordinates from the same state; the controller
        keeps the nominal reference.  Defaults to ``system``.
    disturbance : callable k -> ndarray (3,), optional
        Additive state disturbance d(k) of eq. (47).

    Returns
    -------
    ClosedLoopResult

    Raises
    ------
    ValueError
        ``n_steps`` < 1 or ``dx0`` outside Delta X.
    RuntimeError
        The controller returned a non-finite input.
    """
    if n_steps < 1:
        raise ValueError(f"n_steps must be >= 1, got {n_steps}")
    dx0 = np.asarray(dx0, dtype=float).reshape(3)
    system.state_set.require(dx0, "initial state deviation dx0")
    plant = system if plant is None else plant
    controller.reset()
    initialize = getattr(controller, "initialize", None)
    if callable(initialize):  # a controller prepared before the first sample (the RTI's initialization)
        initialize(dx0)
    dxs, dus, ok, status, fallback, times, iters = [dx0], [], [], [], [], [], []
    inner, ref_fb, applied, slack = [], [], [], []
    terminated = ""
    for k in range(n_steps):
        res = controller.solve(dxs[-1])
        du = np.asarray(res.du, dtype=float).reshape(2)
        if not np.all(np.isfinite(du)):
            raise RuntimeError(f"controller returned a non-finite input {du} at step {k} (status {res.status})")
        x = system.x_ref + dxs[-1]
        u_commanded = system.u_ref + du
        u = applied_input(u_commanded, plant.model.params)
        clipped = bool(np.any(u != u_commanded))
        try:
            x_next = plant.model.step(x, u, plant.Ts)
        except DomainError as exc:
            terminated = f"plant left its domain at step {k}: {exc}"
            break
        if disturbance is not None:
            x_next = x_next + np.asarray(disturbance(k), dtype=float)
        if not np.all(np.isfinite(x_next)) or x_next[2] <= 0:
            terminated = f"plant left its domain at step {k}: x = {x_next}"
            break
        dus.append(du)
        applied.append(u - system.u_ref if clipped else du)
        ok.append(bool(res.success))
        status.append(res.status)
        fallback.append(res.fallback)
        times.append(res.solve_time)
        inner.append(res.solve_time if res.solver_time is None else res.solver_time)
        ref_fb.append(bool(res.reference_fallback))
        slack.append(float(res.slack))
        iters.append(res.iterations)
        dxs.append(x_next - system.x_ref)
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
    )
