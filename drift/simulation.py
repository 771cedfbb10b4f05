"""Closed-loop simulation of a controller on the nonlinear plant (11) or (47).

Every controller in :mod:`drift` works in the deviation coordinates of the
transformed system (13)-(15) and implements :class:`Controller`: ``solve(dx)``
returns a :class:`ControlResult` with the input dU to apply, the solver status
and timing.  A failed solve is never applied silently: the controller puts its
documented fallback input in the result and marks ``success=False``;
:func:`simulate` records it and counts it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Protocol, Sequence

import numpy as np

from .model import DomainError
from .transformed import TransformedSystem

__all__ = ["ControlResult", "Controller", "ClosedLoopResult", "simulate", "step_disturbance"]


@dataclass(frozen=True)
class ControlResult:
    """Outcome of one controller call.

    Attributes
    ----------
    du : ndarray (2,)
        Input deviation dU = u - u_ref (N) to apply: the optimal one, or the
        fallback input when ``success`` is False.
    success : bool
        Whether the solver returned a solution it certifies.
    status : str
        Solver status text (e.g. ``"Solve_Succeeded"``, ``"optimal"``, ``"infeasible"``).
    solve_time : float
        Wall-clock time of the solve (s).
    iterations : int
        Solver iterations (0 for a static feedback).
    fallback : str
        What was applied instead of a solution (``""`` on success).
    dx_pred, du_pred : ndarray or None
        Predicted state (N+1, 3) and input (N, 2) trajectories, if any.
    cost : float
        Optimal cost, NaN-free (``inf`` if unknown).
    solver_time : float or None
        Time spent inside the numerical solver (s), as the solver reports it
        (IPOPT's ``t_wall_total``, DAQP's or Clarabel's ``solve_time``);
        ``None`` if the solver reports none.  ``solve_time`` is the wall time
        of the whole call, modelling layer included.
    reference_fallback : bool
        True if a fast solver path failed and this result came from the
        controller's reference path instead (see :mod:`drift.nmpc_sqp` and
        :mod:`drift.kmpc_daqp`); counted by :func:`simulate`.
    """

    du: np.ndarray
    success: bool
    status: str
    solve_time: float
    iterations: int = 0
    fallback: str = ""
    dx_pred: np.ndarray | None = None
    du_pred: np.ndarray | None = None
    cost: float = float("inf")
    solver_time: float | None = None
    reference_fallback: bool = False


class Controller(Protocol):
    """What :func:`simulate` needs of a controller (deviation coordinates)."""

    def solve(self, dx: np.ndarray) -> ControlResult:
        """Input for the measured state deviation dx (3,)."""
        ...

    def reset(self) -> None:
        """Forget warm starts and stored plans before a new run."""
        ...


@dataclass
class ClosedLoopResult:
    """Record of a closed-loop run in deviation coordinates.

    ``dx`` has one row more than ``du``.  ``terminated`` is ``""`` if all
    steps ran, or the reason the plant left its domain.  ``solve_time`` is
    the wall time of each controller call (s); ``solver_time`` the time the
    solver reports for itself (s), equal to ``solve_time`` where it reports
    none; ``reference_fallback`` marks the steps where a fast path failed and
    the reference path answered.
    """

    Ts: float
    dx: np.ndarray
    du: np.ndarray
    success: np.ndarray
    status: list[str]
    fallback: list[str]
    solve_time: np.ndarray
    iterations: np.ndarray
    terminated: str = ""
    system: TransformedSystem | None = field(default=None, repr=False)
    solver_time: np.ndarray | None = None
    reference_fallback: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = len(self.solve_time)
        if self.solver_time is None:
            self.solver_time = np.asarray(self.solve_time, dtype=float).copy()
        if self.reference_fallback is None:
            self.reference_fallback = np.zeros(n, dtype=bool)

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
        return int(np.sum(~self.success))

    def converged(self, tol: Sequence[float] = (0.05, 0.005, 0.05), window: int = 50) -> bool:
        """True if the run completed and |dx| <= tol over the last ``window`` samples.

        Default ``tol`` (0.05 m/s, 0.005 rad/s, 0.05 m/s) is about 1 % of the
        reference drift state; see the notebooks for the choice.
        """
        if self.terminated or len(self.dx) <= window:
            return False
        return bool(np.all(np.abs(self.dx[-window:]) <= np.asarray(tol)))

    def max_constraint_violation(self) -> float:
        """Largest violation of Delta X (17b) by the states or Delta U (17a) by the inputs."""
        sx = self.system.state_set.violation(self.dx)
        su = self.system.input_set.violation(self.du) if len(self.du) else np.zeros(1)
        return float(max(np.max(sx), np.max(su)))

    def summary(self, **converged_kwargs) -> dict:
        """JSON-ready summary with the keys used in ``results.json``.

        Solve times are left out on purpose: they differ from run to run, and
        ``results.json`` must not (timings belong to :mod:`drift.bench`).
        """
        return {
            "converged": self.converged(**converged_kwargs),
            "final_error": [float(v) for v in self.dx[-1]],
            "max_constraint_violation": self.max_constraint_violation(),
            "solver_failures": self.solver_failures,
            "steps": int(len(self.du)),
            "terminated": self.terminated,
        }


def step_disturbance(value: Sequence[float], k_start: int, k_end: int) -> Callable[[int], np.ndarray]:
    """Disturbance d(k) = value for k_start <= k <= k_end, else 0, as in eq. (47)."""
    v = np.asarray(value, dtype=float)
    return lambda k: v if k_start <= k <= k_end else np.zeros_like(v)


def simulate(
    system: TransformedSystem,
    controller: Controller,
    dx0: Sequence[float],
    n_steps: int,
    plant: TransformedSystem | None = None,
    disturbance: Callable[[int], np.ndarray] | None = None,
) -> ClosedLoopResult:
    """Run ``controller`` in closed loop for ``n_steps`` samples.

    Parameters
    ----------
    system : TransformedSystem
        Nominal transformed system; defines the reference and the constraints.
    controller : Controller
        Works on deviations dx from ``system.x_ref``.
    dx0 : sequence of 3 floats
        Initial deviation dx(0) (m/s, rad/s, m/s); must lie in Delta X.
    n_steps : int
        Number of control steps (each T_s long).
    plant : TransformedSystem, optional
        The plant actually simulated, e.g. with perturbed parameters.  It is
        stepped in absolute coordinates from the same state; the controller
        keeps the nominal reference.  Defaults to ``system``.
    disturbance : callable k -> ndarray (3,), optional
        Additive state disturbance d(k) of eq. (47).

    The run stops early, with ``terminated`` set, if the plant leaves its
    domain (v_x <= 0 or a non-finite state); no NaN is recorded.
    """
    if n_steps < 1:
        raise ValueError(f"n_steps must be >= 1, got {n_steps}")
    dx0 = np.asarray(dx0, dtype=float).reshape(3)
    system.state_set.require(dx0, "initial state deviation dx0")
    plant = system if plant is None else plant
    controller.reset()
    dxs, dus, ok, status, fallback, times, iters = [dx0], [], [], [], [], [], []
    inner, ref_fb = [], []
    terminated = ""
    for k in range(n_steps):
        res = controller.solve(dxs[-1])
        du = np.asarray(res.du, dtype=float).reshape(2)
        if not np.all(np.isfinite(du)):
            raise RuntimeError(f"controller returned a non-finite input {du} at step {k} (status {res.status})")
        x = system.x_ref + dxs[-1]
        u = system.u_ref + du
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
        ok.append(bool(res.success))
        status.append(res.status)
        fallback.append(res.fallback)
        times.append(res.solve_time)
        inner.append(res.solve_time if res.solver_time is None else res.solver_time)
        ref_fb.append(bool(res.reference_fallback))
        iters.append(res.iterations)
        dxs.append(x_next - system.x_ref)
    return ClosedLoopResult(
        Ts=system.Ts,
        dx=np.array(dxs),
        du=np.array(dus).reshape(-1, 2),
        success=np.array(ok, dtype=bool),
        status=status,
        fallback=fallback,
        solve_time=np.array(times),
        iterations=np.array(iters, dtype=int),
        terminated=terminated,
        system=system,
        solver_time=np.array(inner, dtype=float),
        reference_fallback=np.array(ref_fb, dtype=bool),
    )


class LinearFeedback:
    """Unconstrained linear state feedback dU = K dx (the LQR of Fig. 18).

    Never fails; ``solve_time`` is measured like any other controller's.
    """

    def __init__(self, K: np.ndarray) -> None:
        self.K = np.asarray(K, dtype=float)
        if self.K.shape != (2, 3):
            raise ValueError(f"feedback gain K must be 2x3, got shape {self.K.shape}")

    def reset(self) -> None:
        """Nothing to reset."""

    def solve(self, dx: np.ndarray) -> ControlResult:
        """dU = K dx."""
        t0 = time.perf_counter()
        du = self.K @ np.asarray(dx, dtype=float)
        return ControlResult(du=du, success=True, status="feedback", solve_time=time.perf_counter() - t0)


__all__.append("LinearFeedback")
