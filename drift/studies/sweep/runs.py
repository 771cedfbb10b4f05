"""One run of a sweep: the controller it uses, how it is judged, and its result (Section 4).

A sweep runs one controller on many :class:`~drift.studies.sweep.cases.RunCase` s:
the plant uses the perturbed parameters mu + d_mu, C_x + d_Cx, C_y + d_Cy,
while the controller keeps the nominal model and reference (the setting of
Figs. 9, 10, 16, 17).  :func:`run_case` simulates one case, :func:`evaluate`
judges it with a :class:`SuccessCriterion` into a :class:`RunResult`.

Controllers are described by a picklable :class:`ControllerSpec` (a factory
named by its dotted path plus options), built inside each worker process and
kept per process and thread (:func:`build_controller`), because CasADi and
cvxpy objects do not pickle.
"""

from __future__ import annotations

import importlib
import re
import threading
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ...control.base import Controller, ControlResult
from ...control.offset_free import require_tracked, tracked_outputs
from ...control.validation import finite_tuple
from ...errors import DomainError
from ...scenarios import NMPC_REFERENCE, reference_system
from ...simulation import ClosedLoopResult, Plant, perturbed_plant, simulate
from ...vehicle.constraints import state_box
from ...vehicle.model import SAMPLE_TIME, VehicleModel
from ...vehicle.params import PAPER_PARAMS
from ...vehicle.transformed import TransformedSystem
from .cases import RunCase

__all__ = [
    "ControllerSpec",
    "SuccessCriterion",
    "RunResult",
    "nominal_system",
    "build_controller",
    "evaluate",
    "run_case",
]


# --------------------------------------------------------------------------- specs
@dataclass(frozen=True)
class ControllerSpec:
    """Picklable description of a controller and its reference, built in the worker.

    Parameters
    ----------
    name : str
        Label used in results (e.g. ``"nmpc"``).
    factory : str
        Dotted path ``"module:function"`` of ``f(system: TransformedSystem, **options) -> Controller``.
    reference : (float, float)
        Reference (delta_f^ref (rad), v_x^ref (m/s)) of the controller:
        :data:`drift.scenarios.NMPC_REFERENCE` (36) or
        :data:`~drift.scenarios.KOOPMAN_REFERENCE` (43).
    rear_limit : str
        Reading of the friction circle (4c) of the nominal model and of the plant.
    options : tuple of (str, value) pairs
        Keyword arguments of the factory; values must be numbers, strings,
        booleans, tuples of them or frozen settings dataclasses (they enter
        the cache key).

    Raises
    ------
    ValueError
        ``factory`` is not ``"module:function"`` or ``reference`` is not two numbers.
    """

    name: str
    factory: str
    reference: tuple[float, float] = NMPC_REFERENCE
    rear_limit: str = "clip"
    options: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        if ":" not in self.factory:
            raise ValueError(f"factory must be 'module:function', got {self.factory!r}")
        ref = tuple(float(v) for v in self.reference)
        if len(ref) != 2 or not all(np.isfinite(ref)):
            raise ValueError(f"reference must be (delta_f (rad), v_x (m/s)), got {self.reference!r}")
        object.__setattr__(self, "reference", ref)
        object.__setattr__(self, "options", tuple(sorted((str(k), v) for k, v in dict(self.options).items())))

    def with_options(self, **options: Any) -> ControllerSpec:
        """Copy with ``options`` merged over the current ones.

        Parameters
        ----------
        **options
            Keyword arguments of the factory.

        Returns
        -------
        ControllerSpec
        """
        return replace(self, options=tuple({**dict(self.options), **options}.items()))


@dataclass(frozen=True)
class SuccessCriterion:
    """When a run counts as a success.

    A run succeeds if (i) it ran all steps (the plant never left its domain),
    (ii) over the last ``window`` samples every |dx_i| <= rel_tol |x_ref_i|,
    i.e. the state settled near the reference by t = (n_steps - window) T_s,
    (iii) states stayed in Delta X (17b) and inputs in Delta U (17a) up to
    ``constraint_tol`` (N or SI state units), and (iv) no solve failed.
    A run is *stabilized* if (i)-(iii) hold: solver failures are allowed,
    their documented fallback inputs being part of the controller.  A run
    has *settled* if (i) and (iii) hold and each component varies by at most
    rel_tol |x_ref_i| over the window: it came to rest, possibly at an offset.
    The steady-state error is mean |dx| over the same window.

    Attributes
    ----------
    rel_tol : float
        Tolerance relative to |x_ref_i| of (ii) and of *settled* (-), > 0.
    window : int
        Number of last samples judged (samples of T_s), >= 1.
    constraint_tol : float
        Allowed violation of Delta X (17b) and Delta U (17a) (N or SI state units), >= 0.
    abs_tol : (float, float, float)
        Smallest tolerance of each component (m/s, rad/s, m/s), >= 0: the tolerance is
        max(rel_tol |x_ref_i|, abs_tol_i).  With the default 0, a reference component equal
        to 0 makes :meth:`tolerance` raise instead of demanding an exact 0.
    tracked : tuple of str
        Empty (the default): (ii) and *settled* are judged on the three states.  Two names of
        :data:`drift.control.offset_free.TRACKABLE_OUTPUTS` (e.g. ``("beta", "gamma")``): they are judged
        on those outputs of the absolute state instead, |y_j - y_ref,j| <= rel_tol |y_ref,j| -- the
        criterion of an offset-free controller, which holds its tracked outputs and lets the third state
        settle where the perturbed plant puts it.

    Raises
    ------
    ValueError
        ``rel_tol`` <= 0, ``window`` < 1, ``constraint_tol`` < 0, ``abs_tol`` not three numbers >= 0, or
        ``tracked`` not empty and not two distinct trackable outputs.
    """

    rel_tol: float = 0.05
    window: int = 50
    constraint_tol: float = 1e-6
    abs_tol: tuple[float, float, float] = (0.0, 0.0, 0.0)
    tracked: tuple[str, ...] = ()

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
        """Per-component tolerance rel_tol |x_ref| (m/s, rad/s, m/s).

        Parameters
        ----------
        x_ref : 3 floats
            Reference state [v_y, gamma, v_x] (m/s, rad/s, m/s).

        Returns
        -------
        ndarray (3,)
            max(rel_tol |x_ref_i|, abs_tol_i) (m/s, rad/s, m/s).

        Raises
        ------
        ValueError
            A component's tolerance is 0 (a reference component 0 and no ``abs_tol`` for it).
        """
        tol = np.maximum(self.rel_tol * np.abs(np.asarray(x_ref, dtype=float)), self.abs_tol)
        zero = [name for name, t in zip(("v_y", "gamma", "v_x"), tol) if not t > 0]
        if zero:
            raise ValueError(f"success tolerance of {zero} is 0 for x_ref = {list(x_ref)}; give abs_tol for it")
        return tol


@dataclass(frozen=True)
class RunResult:
    """Summary of one run; ``==`` compares the deterministic fields only (not timings).

    ``dx``, ``du``, ``step_success`` and ``solve_time`` hold the trajectory; use
    :meth:`closed_loop` for the plotting functions.

    Attributes
    ----------
    controller : str
        Name of the controller (``ControllerSpec.name``).
    case : RunCase
        The case run.
    success : bool
        (i)-(iv) of :class:`SuccessCriterion` hold: converged, constraints respected, no solver failure.
    stabilized : bool
        (i)-(iii) hold: converged and constraints respected (solver failures allowed).
    settled : bool
        (i) and (iii) hold and each component varied by at most rel_tol |x_ref_i| over the window.
    converged : bool
        (i) and (ii) hold: all steps ran, the trajectory is longer than the window, and every
        |dx_i| <= rel_tol |x_ref_i| over the window.
    constraints_ok : bool
        ``max_constraint_violation`` <= ``constraint_tol``.
    solver_failures : int
        Steps whose solve failed (the controller's fallback input was applied).
    reference_fallbacks : int
        Steps where a fast path failed and its reference path answered.
    failed_steps : int
        ``solver_failures`` plus the step at which the plant left its domain (if it did).
    clipped_steps : int
        Steps whose commanded input the plant saturated at its friction limits (4a), (4b).
    slack_steps : int
        Steps whose plan used a soft constraint's slack (:attr:`~drift.simulation.ClosedLoopResult.slack_steps`).
    fallbacks : tuple of (str, int)
        How often each fallback input was applied (name, count), sorted by name.
    statuses : tuple of (str, int)
        How often each solver status occurred (status, count), sorted by status.
    terminated : str
        ``""`` if all steps ran, else why the run stopped (plant domain, stop rule of the case, or
        controller error).
    steady_state_error : (float, float, float)
        Mean |dx| over the last ``window`` samples (m/s, rad/s, m/s).
    max_constraint_violation : float
        Largest violation of Delta X (17b) by the states or of Delta U (17a) by the inputs (SI units).
    reason : str
        Why the run is not a success, ``"; "``-joined (``""`` for a success).
    dx : ndarray (n + 1, 3)
        State deviations x - x_ref (m/s, rad/s, m/s), from dx(0); n <= ``case.n_steps``.
    du : ndarray (n, 2)
        Commanded input deviations u - u_ref (N).
    du_applied : ndarray (n, 2)
        Input deviations the plant received, saturated at its friction limits (N).
    step_success : ndarray (n,) of bool
        Whether each step's solve succeeded.
    reference_fallback : ndarray (n,) of bool
        Steps answered by the reference path.
    solve_time : ndarray (n,)
        Wall time of each controller call (s).
    from_cache : bool
        The result was read from the cache (:func:`~drift.studies.sweep.run_sweep`).
    """

    controller: str
    case: RunCase
    success: bool
    stabilized: bool
    settled: bool
    converged: bool
    constraints_ok: bool
    solver_failures: int
    reference_fallbacks: int
    failed_steps: int
    clipped_steps: int
    slack_steps: int
    fallbacks: tuple[tuple[str, int], ...]
    statuses: tuple[tuple[str, int], ...]
    terminated: str
    steady_state_error: tuple[float, float, float]
    max_constraint_violation: float
    reason: str
    dx: np.ndarray = field(compare=False, repr=False)
    du: np.ndarray = field(compare=False, repr=False)
    du_applied: np.ndarray = field(compare=False, repr=False)
    step_success: np.ndarray = field(compare=False, repr=False)
    reference_fallback: np.ndarray = field(compare=False, repr=False)
    solve_time: np.ndarray = field(compare=False, repr=False)
    from_cache: bool = field(default=False, compare=False)

    @property
    def solve_time_mean(self) -> float:
        """Mean solve time per step (s)."""
        return float(np.mean(self.solve_time)) if len(self.solve_time) else 0.0

    @property
    def solve_time_max(self) -> float:
        """Largest solve time of a step (s)."""
        return float(np.max(self.solve_time)) if len(self.solve_time) else 0.0

    def same_trajectory(self, other: RunResult) -> bool:
        """Whether ``other`` has the identical states, inputs and step successes.

        Parameters
        ----------
        other : RunResult
            The run to compare with.

        Returns
        -------
        bool
            ``dx``, ``du`` and ``step_success`` are equal element by element (solve times are not compared).
        """
        return (
            np.array_equal(self.dx, other.dx)
            and np.array_equal(self.du, other.du)
            and np.array_equal(self.step_success, other.step_success)
        )

    def closed_loop(self, system: TransformedSystem, Ts: float = SAMPLE_TIME) -> ClosedLoopResult:
        """The run as a :class:`~drift.simulation.ClosedLoopResult` around ``system`` (for the plots).

        Parameters
        ----------
        system : TransformedSystem
            The nominal system of the run (:func:`nominal_system`).
        Ts : float
            Sampling time (s).

        Returns
        -------
        ClosedLoopResult
            Per-step statuses, fallback names and iterations are not kept by a run (their counts are,
            in :attr:`statuses` and :attr:`fallbacks`) and are blank.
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
        )

    def summary(self) -> dict:
        """JSON-ready dict (the keys of ``robustness.*.cases``).

        Solve times (:attr:`solve_time_mean`, :attr:`solve_time_max`) are left
        out: they differ between reruns, and ``results.json`` must not.

        Returns
        -------
        dict
            ``steady_state_error`` (list of 3 floats), ``success``, ``stabilized``, ``settled``,
            ``converged``, ``constraints_ok``, ``solver_failures``, ``reference_fallbacks``,
            ``failed_steps``, ``clipped_steps``, ``slack_steps``, ``fallbacks`` (name -> count), ``terminated``,
            ``max_constraint_violation`` and ``reason``.
        """
        return {
            "steady_state_error": list(self.steady_state_error),
            "success": self.success,
            "stabilized": self.stabilized,
            "settled": self.settled,
            "converged": self.converged,
            "constraints_ok": self.constraints_ok,
            "solver_failures": self.solver_failures,
            "reference_fallbacks": self.reference_fallbacks,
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
                "stabilized",
                "settled",
                "converged",
                "constraints_ok",
                "solver_failures",
                "reference_fallbacks",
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
        The controller's description.

    Returns
    -------
    TransformedSystem
        :func:`drift.scenarios.reference_system` (cached).
    """
    return reference_system(spec.reference, VehicleModel(PAPER_PARAMS, rear_limit=spec.rear_limit))


_LOCAL = threading.local()


def build_controller(spec: ControllerSpec) -> tuple[TransformedSystem, Controller]:
    """(nominal system, controller) of ``spec``, built once per process and thread.

    Parameters
    ----------
    spec : ControllerSpec
        The controller's description; its factory is imported and called with the nominal system
        and ``spec.options``.

    Returns
    -------
    system : TransformedSystem
        :func:`nominal_system` of ``spec``.
    controller : Controller
        The factory's controller (the same object on later calls with an equal ``spec`` in this thread).

    Raises
    ------
    ImportError
        The module of ``spec.factory`` cannot be imported.
    AttributeError
        The module has no such function.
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
    """Judge a closed loop with ``criterion`` (see :class:`SuccessCriterion`).

    Parameters
    ----------
    result : ClosedLoopResult
        The closed loop, with its nominal ``system`` (reference and sets).
    case : RunCase
        The case that was run (recorded).
    controller : str
        Name of the controller (recorded).
    criterion : SuccessCriterion
        The success test.

    Returns
    -------
    RunResult
        The verdicts, ``reason`` and the trajectory of ``result``; a ``terminated`` message
        ``"plant left its domain at step <k>: stopped ..."`` is shortened to ``"stopped at step <k>: ..."``.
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
    failures = result.solver_failures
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
    return RunResult(
        controller=controller,
        case=case,
        success=converged and constraints_ok and failures == 0,
        stabilized=converged and constraints_ok,
        settled=settled and constraints_ok,
        converged=converged,
        constraints_ok=constraints_ok,
        solver_failures=failures,
        reference_fallbacks=result.reference_fallbacks,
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
    """Plant model that ends a run (by :class:`DomainError`, which :func:`simulate` records
    as ``terminated``) after too many failures in a row or when the state leaves X (12b)."""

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
    """Simulate ``case`` with the controller of ``spec`` on the perturbed plant and judge it.

    A controller that raises ``RuntimeError`` (e.g. a non-finite input) ends
    the run as a failure with the message in ``reason``; nothing is silent.

    Parameters
    ----------
    spec : ControllerSpec
        Controller and reference (:func:`build_controller`).
    case : RunCase
        Plant perturbation, initial deviation, disturbance, length and stop rules.
    criterion : SuccessCriterion
        Success test (:func:`evaluate`).

    Returns
    -------
    RunResult

    Raises
    ------
    ValueError
        The perturbed parameters are not physical (:func:`drift.simulation.perturbed_plant`) or
        ``case.dx0`` lies outside Delta X (17b).
    ImportError, AttributeError
        The factory of ``spec`` cannot be found (:func:`build_controller`).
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
