"""One run of a sweep (Section 4): the controller keeps the nominal model and reference while the plant is perturbed
as in Figs. 9, 10, 16, 17; a picklable :class:`~drift.scenarios.ControllerSpec` names the controller, built once per
process and thread (:func:`build_controller`) because CasADi and cvxpy objects do not pickle.
"""

from __future__ import annotations

import importlib
import re
import threading
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ...control.base import Controller, ControlResult
from ...control.offset_free.outputs import require_tracked, tracked_outputs
from ...control.validation import finite_tuple
from ...errors import DomainError
from ...scenarios import ControllerSpec, reference_system
from ...simulation import ClosedLoopResult, Plant, perturbed_plant, simulate
from ...vehicle.constraints import state_box
from ...vehicle.model import SAMPLE_TIME, VehicleModel
from ...vehicle.params import PAPER_PARAMS
from ...vehicle.transformed import TransformedSystem
from .cases import RunCase

__all__ = [
    "SuccessCriterion",
    "RunResult",
    "nominal_system",
    "build_controller",
    "evaluate",
    "run_case",
]


@dataclass(frozen=True)
class SuccessCriterion:
    """When a run counts as a success; ValueError for a field out of range.

    A run succeeds if (i) it ran all steps, (ii) over the last ``window`` samples every |dx_i| <= max(rel_tol
    |x_ref_i|, abs_tol_i), (iii) states stayed in Delta X (17b) and inputs in Delta U (17a) up to ``constraint_tol``,
    and (iv) no solve failed; a step answered by the reference path or by a solver's best iterate after a work cap
    (:attr:`~drift.control.base.ControlResult.capped`) is a solved step. It is *strict* if it succeeds and (v) no step
    was answered by the reference path and none by a capped solver, *stabilized* if (i)-(iii) hold (the fallback
    inputs are part of the controller), and *settled* if (i) and (iii) hold and each component varies by at most its
    tolerance over the window.
    """

    rel_tol: float = 0.05
    """Tolerance of (ii) and of *settled*, relative to |x_ref_i| (-), > 0."""
    window: int = 50
    """Last samples judged, >= 1."""
    constraint_tol: float = 1e-6
    """Allowed violation of (17a), (17b) (N or state units), >= 0."""
    abs_tol: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Smallest tolerance of each component (m/s, rad/s, m/s), >= 0; 0 makes a zero x_ref_i an error."""
    tracked: tuple[str, ...] = ()
    """Two of :data:`drift.control.offset_free.outputs.TRACKABLE_OUTPUTS` to judge instead of the states (for an
    offset-free controller); empty: the three states."""

    def __post_init__(self) -> None:
        if not self.rel_tol > 0:
            raise ValueError(f"rel_tol must be > 0, got {self.rel_tol!r}")
        if self.window < 1:
            raise ValueError(f"window must be >= 1, got {self.window!r}")
        if not self.constraint_tol >= 0:
            raise ValueError(f"constraint_tol must be >= 0, got {self.constraint_tol!r}")
        abs_tol = finite_tuple(self.abs_tol, 3, "SuccessCriterion.abs_tol")
        if min(abs_tol) < 0:
            raise ValueError(f"SuccessCriterion.abs_tol must be >= 0, got {self.abs_tol!r}")
        object.__setattr__(self, "abs_tol", abs_tol)
        if self.tracked:
            object.__setattr__(self, "tracked", tuple(require_tracked(self.tracked)))

    def tolerance(self, x_ref: Sequence[float]) -> np.ndarray:
        """Tolerance max(rel_tol |x_ref_i|, abs_tol_i) of each component, ndarray (3,); ``ValueError`` if one is 0.

        Parameters
        ----------
        x_ref : 3 floats
            Reference state [v_y, gamma, v_x] (m/s, rad/s, m/s).
        """
        tol = np.maximum(self.rel_tol * np.abs(np.asarray(x_ref, dtype=float)), self.abs_tol)
        zero = [name for name, t in zip(("v_y", "gamma", "v_x"), tol) if not t > 0]
        if zero:
            raise ValueError(f"success tolerance of {zero} is 0 for x_ref = {list(x_ref)}; give abs_tol for it")
        return tol


@dataclass(frozen=True)
class RunResult:
    """The verdicts (:class:`SuccessCriterion`) and trajectory of n <= ``case.n_steps`` steps; ``==`` compares the
    deterministic fields."""

    controller: str
    """Name of the controller (``ControllerSpec.name``)."""
    case: RunCase
    """The case run."""
    success: bool
    """(i)-(iv) hold."""
    strict: bool
    """(i)-(v) hold: a success without reference fallbacks and capped steps."""
    stabilized: bool
    """(i)-(iii) hold: solver failures allowed."""
    settled: bool
    """(i) and (iii) hold and each component came to rest over the window."""
    converged: bool
    """(i) and (ii) hold, with more samples than the window."""
    constraints_ok: bool
    """``max_constraint_violation`` <= ``constraint_tol``."""
    solver_failures: int
    """Steps whose solve failed (the controller's fallback input was applied)."""
    reference_fallbacks: int
    """Steps where a fast path failed and its reference path answered."""
    capped_steps: int
    """Steps a solver's best iterate answered after a work cap (solved steps of (iv))."""
    failed_steps: int
    """``solver_failures`` plus the step at which the plant left its domain, if it did."""
    clipped_steps: int
    """Steps whose input the plant saturated at its friction limits (4a), (4b)."""
    slack_steps: int
    """Steps whose plan used a soft constraint's slack."""
    fallbacks: tuple[tuple[str, int], ...]
    """(name, count) of each fallback input applied, sorted by name."""
    statuses: tuple[tuple[str, int], ...]
    """(status, count) of each solver status, sorted by status."""
    terminated: str
    """``""`` if all steps ran, else why the run stopped."""
    steady_state_error: tuple[float, float, float]
    """Mean |dx| over the window (m/s, rad/s, m/s)."""
    max_constraint_violation: float
    """Largest violation of Delta X (17b) or Delta U (17a) (SI units)."""
    reason: str
    """Why the run is not a success, ``"; "``-joined (``""`` for a success)."""
    dx: np.ndarray = field(compare=False, repr=False)
    """State deviations x - x_ref from dx(0), (n + 1, 3) (m/s, rad/s, m/s)."""
    du: np.ndarray = field(compare=False, repr=False)
    """Commanded input deviations u - u_ref, (n, 2) (N)."""
    du_applied: np.ndarray = field(compare=False, repr=False)
    """Input deviations the plant received, saturated at its friction limits, (n, 2) (N)."""
    step_success: np.ndarray = field(compare=False, repr=False)
    """Whether each step's solve succeeded, (n,)."""
    reference_fallback: np.ndarray = field(compare=False, repr=False)
    """Steps answered by the reference path, (n,)."""
    capped: np.ndarray = field(compare=False, repr=False)
    """Steps answered by a solver's best iterate after a work cap, (n,)."""
    solve_time: np.ndarray = field(compare=False, repr=False)
    """Wall time of each controller call, (n,) (s)."""
    from_cache: bool = field(default=False, compare=False)
    """The result was read from the cache."""

    def __repr__(self) -> str:
        case = self.case.label or f"dx0={self.case.dx0}"
        return (
            f"RunResult(controller={self.controller!r}, case={case!r}, steps={len(self.du)}, success={self.success}, "
            f"strict={self.strict}, solver_failures={self.solver_failures}, reference_fallbacks="
            f"{self.reference_fallbacks}, capped_steps={self.capped_steps}, clipped_steps={self.clipped_steps}, "
            f"slack_steps={self.slack_steps}, reason={self.reason!r})"
        )

    def closed_loop(self, system: TransformedSystem, Ts: float = SAMPLE_TIME) -> ClosedLoopResult:
        """The run as a :class:`~drift.simulation.ClosedLoopResult` for the plots, with blank per-step ``status``,
        ``fallback`` and ``iterations``.

        Parameters
        ----------
        system : TransformedSystem
            The run's nominal system (:func:`nominal_system`).
        Ts : float (s)
        """
        n = len(self.du)
        return ClosedLoopResult(
            Ts=Ts,
            dx=self.dx,
            du=self.du,
            step_success=self.step_success,
            status=[""] * n,
            fallback=[""] * n,
            solve_time=self.solve_time,
            iterations=np.zeros(n, dtype=int),
            terminated=self.terminated,
            system=system,
            reference_fallback=self.reference_fallback,
            du_applied=self.du_applied,
            capped=self.capped,
        )

    def summary(self) -> dict:
        """The JSON-ready row of ``robustness.*.cases``: every verdict and count, no trajectory or solve time."""
        return {
            "steady_state_error": list(self.steady_state_error),
            "success": self.success,
            "strict": self.strict,
            "stabilized": self.stabilized,
            "settled": self.settled,
            "converged": self.converged,
            "constraints_ok": self.constraints_ok,
            "solver_failures": self.solver_failures,
            "reference_fallbacks": self.reference_fallbacks,
            "capped_steps": self.capped_steps,
            "failed_steps": self.failed_steps,
            "clipped_steps": self.clipped_steps,
            "slack_steps": self.slack_steps,
            "fallbacks": dict(self.fallbacks),
            "terminated": self.terminated,
            "max_constraint_violation": self.max_constraint_violation,
            "reason": self.reason,
        }

    # cache round trip
    def _header(self) -> dict:
        return {
            k: getattr(self, k)
            for k in (
                "controller",
                "success",
                "strict",
                "stabilized",
                "settled",
                "converged",
                "constraints_ok",
                "solver_failures",
                "reference_fallbacks",
                "capped_steps",
                "failed_steps",
                "clipped_steps",
                "slack_steps",
                "terminated",
                "max_constraint_violation",
                "reason",
            )
        } | {
            "steady_state_error": list(self.steady_state_error),
            "fallbacks": [list(p) for p in self.fallbacks],
            "statuses": [list(p) for p in self.statuses],
        }

    def _arrays(self) -> dict[str, np.ndarray]:
        return {
            "dx": self.dx,
            "du": self.du,
            "du_applied": self.du_applied,
            "step_success": self.step_success,
            "reference_fallback": self.reference_fallback,
            "capped": self.capped,
            "solve_time": self.solve_time,
        }

    @classmethod
    def _from_cache(cls, case: RunCase, header: dict, arrays: dict[str, np.ndarray]) -> RunResult:
        h = dict(header)
        h["steady_state_error"] = tuple(h["steady_state_error"])
        h["fallbacks"] = tuple((str(k), int(v)) for k, v in h["fallbacks"])
        h["statuses"] = tuple((str(k), int(v)) for k, v in h["statuses"])
        return cls(case=case, **h, **arrays, from_cache=True)


# ------------------------------------------------------------------- systems
def nominal_system(spec: ControllerSpec) -> TransformedSystem:
    """The nominal transformed system (15) of ``spec``: Table 1, its reading of (4c), its reference.

    Parameters
    ----------
    spec : ControllerSpec
    """
    return reference_system(spec.reference, VehicleModel(PAPER_PARAMS, rear_limit=spec.rear_limit))


_LOCAL = threading.local()


def build_controller(spec: ControllerSpec) -> tuple[TransformedSystem, Controller]:
    """(nominal system, controller) of ``spec``, built once per process and thread and then reused.

    Parameters
    ----------
    spec : ControllerSpec
        Its factory is imported (ImportError, AttributeError if missing) and called with the system and options.
    """
    cache = getattr(_LOCAL, "controllers", None)
    if cache is None:
        cache = _LOCAL.controllers = {}
    if spec not in cache:
        module, _, func = spec.factory.partition(":")
        factory = getattr(importlib.import_module(module), func)
        system = nominal_system(spec)
        cache[spec] = (system, factory(system, **dict(spec.options)))
    return cache[spec]


# --------------------------------------------------------------------- runs
def evaluate(result: ClosedLoopResult, case: RunCase, controller: str, criterion: SuccessCriterion) -> RunResult:
    """Judge a closed loop with ``criterion`` into a :class:`RunResult` (a stop rule's ``terminated`` message
    shortened to ``"stopped at step <k>: ..."``).

    Parameters
    ----------
    result : ClosedLoopResult
    case : RunCase
    controller : str
        Name recorded.
    criterion : SuccessCriterion
    """
    dx = result.dx
    tail = np.abs(dx[-criterion.window :])
    sse = tuple(float(v) for v in tail.mean(axis=0))
    complete = not result.terminated and len(dx) > criterion.window
    x_ref = result.system.x_ref
    if criterion.tracked:  # judged on the tracked outputs of the absolute state
        y = tracked_outputs(x_ref + dx[-criterion.window :], criterion.tracked)
        y_ref = tracked_outputs(x_ref, criterion.tracked)
        tol_y = criterion.rel_tol * np.abs(y_ref)
        converged = complete and bool(np.all(np.abs(y - y_ref).max(axis=0) <= tol_y))
        settled = complete and bool(np.all(np.ptp(y, axis=0) <= tol_y))
        what = f"the tracked outputs {list(criterion.tracked)}"
    else:
        tol = criterion.tolerance(x_ref)
        converged = complete and bool(np.all(tail.max(axis=0) <= tol))
        settled = complete and bool(np.all(np.ptp(dx[-criterion.window :], axis=0) <= tol))
        what = "|x_ref|"
    violation = result.max_constraint_violation()
    constraints_ok = violation <= criterion.constraint_tol
    failures, fallbacks, capped = result.solver_failures, result.reference_fallbacks, result.capped_steps
    terminated = re.sub(r"^plant left its domain at step (\d+): stopped", r"stopped at step \1:", result.terminated)
    reasons = []
    if terminated:
        reasons.append(terminated)
    elif not converged:
        reasons.append(f"not within {criterion.rel_tol:.0%} of {what} over the last {criterion.window} samples")
    if not constraints_ok:
        reasons.append(f"constraint violation {violation:.4g}")
    if failures:
        reasons.append(f"{failures} solver failures")
    success = converged and constraints_ok and failures == 0
    return RunResult(
        controller=controller,
        case=case,
        success=success,
        strict=success and fallbacks == 0 and capped == 0,
        stabilized=converged and constraints_ok,
        settled=settled and constraints_ok,
        converged=converged,
        constraints_ok=constraints_ok,
        solver_failures=failures,
        reference_fallbacks=fallbacks,
        capped_steps=capped,
        failed_steps=result.failed_steps,
        clipped_steps=result.clipped_steps,
        slack_steps=result.slack_steps,
        fallbacks=_counts(result.fallback),
        statuses=_counts(result.status),
        terminated=terminated,
        steady_state_error=sse,
        max_constraint_violation=violation,
        reason="; ".join(reasons),
        dx=result.dx,
        du=result.du,
        du_applied=result.du_applied,
        step_success=result.step_success,
        reference_fallback=result.reference_fallback,
        capped=result.capped,
        solve_time=result.solve_time,
    )


def _counts(names) -> tuple[tuple[str, int], ...]:
    """(name, count) of the non-empty names, sorted by name."""
    return tuple(sorted(Counter(n for n in names if n).items()))


class _Watched:
    """Controller wrapper counting solver failures in a row."""

    def __init__(self, controller: Controller) -> None:
        self.controller, self.failures_in_a_row = controller, 0

    def reset(self) -> None:
        self.failures_in_a_row = 0
        self.controller.reset()

    def solve(self, dx: np.ndarray) -> ControlResult:
        res = self.controller.solve(dx)
        self.failures_in_a_row = 0 if res.success else self.failures_in_a_row + 1
        return res


class _StopRule:
    """Plant model that stops a run after too many solver failures in a row or when the state leaves X (12b)."""

    def __init__(self, model: VehicleModel, watched: _Watched, max_failures: int, stop_outside: bool) -> None:
        self.model, self.watched, self.max_failures, self.stop_outside = model, watched, max_failures, stop_outside
        self.params, self.rear_limit = model.params, model.rear_limit
        self._state_box = state_box()

    def step(self, x: np.ndarray, u: np.ndarray, Ts: float) -> np.ndarray:
        if self.max_failures and self.watched.failures_in_a_row >= self.max_failures:
            raise DomainError(f"stopped after {self.max_failures} solver failures in a row")
        x_next = self.model.step(x, u, Ts)
        if self.stop_outside and not bool(self._state_box.contains(x_next)):
            raise DomainError(f"stopped: the state {np.round(x_next, 4)} left X (12b)")
        return x_next


def run_case(spec: ControllerSpec, case: RunCase, criterion: SuccessCriterion = SuccessCriterion()) -> RunResult:
    """Simulate ``case`` with the controller of ``spec`` on the perturbed plant and judge it; a controller's
    RuntimeError ends the run as a failure. ValueError for unphysical parameters or ``case.dx0`` outside Delta X.

    Parameters
    ----------
    spec : ControllerSpec
    case : RunCase
    criterion : SuccessCriterion
    """
    system, controller = build_controller(spec)
    plant = perturbed_plant(system, case.d_mu, case.d_Cx, case.d_Cy)
    dist = None if case.disturbance is None else case.disturbance.function(case.seed, case.n_steps)
    if case.max_consecutive_failures or case.stop_outside_state_set:
        controller = _Watched(controller)
        plant = Plant(
            _StopRule(plant.model, controller, case.max_consecutive_failures, case.stop_outside_state_set), plant.Ts
        )
    try:
        res = simulate(system, controller, case.dx0, case.n_steps, plant=plant, disturbance=dist)
    except RuntimeError as exc:
        res = ClosedLoopResult(
            Ts=system.Ts,
            dx=np.asarray(case.dx0, float).reshape(1, 3),
            du=np.zeros((0, 2)),
            step_success=np.zeros(0, bool),
            status=[],
            fallback=[],
            solve_time=np.zeros(0),
            iterations=np.zeros(0, int),
            terminated=f"controller error: {exc}",
            system=system,
        )
    return evaluate(res, case, spec.name, criterion)
