"""Closed-loop sweeps over plant uncertainty, initial states and disturbances (Section 4).

A sweep runs one controller on many :class:`RunCase` s: the plant uses the
perturbed parameters mu + d_mu, C_x + d_Cx, C_y + d_Cy, while the controller
keeps the nominal model and reference (the setting of Figs. 9, 10, 16, 17).
Each run is judged by a :class:`SuccessCriterion` and summarized in a
:class:`RunResult`.

Controllers are described by a picklable :class:`ControllerSpec` (a factory
named by its dotted path plus options), built inside each worker process and
kept per process and thread, because CasADi and cvxpy objects do not pickle.
:func:`run_sweep` runs the cases through joblib processes (``backend="loky"``)
or on a Dask cluster (``backend="dask"``, a ``dask.distributed.Client`` must be
running) and caches every run on disk (:mod:`drift.cache`), keyed by all inputs.
Runs are deterministic: serial, parallel and cached sweeps give equal
:class:`RunResult` s (timings excepted).
"""

from __future__ import annotations

import importlib
import re
import threading
from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import Any, Iterable, Literal, Sequence

import numpy as np

from .cache import RunCache, input_key
from . import scenarios
from .constraints import state_box
from .model import SAMPLE_TIME, DomainError, VehicleModel
from .params import PAPER_PARAMS
from .simulation import ClosedLoopResult, ControlResult, Controller, simulate
from .sweep_cases import PAPER_DISTURBANCE, DisturbanceSpec, RunCase
from .transformed import TransformedSystem

__all__ = [
    "ControllerSpec", "DisturbanceSpec", "RunCase", "SuccessCriterion", "RunResult", "SweepResult", "Plant",
    "reference_system", "perturbed_plant", "build_controller", "evaluate", "run_case", "run_sweep",
    "PAPER_DISTURBANCE",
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
    vx_ref : float
        Reference longitudinal velocity v_x^ref (m/s); 20 for (36), 30 for (43).
    delta_ref : float
        Reference steering angle delta_f^ref (rad).
    rear_limit : str
        Reading of the friction circle (4c) of the nominal model and of the plant.
    options : tuple of (str, value) pairs
        Keyword arguments of the factory; values must be numbers, strings,
        booleans or tuples of them (they enter the cache key).
    """

    name: str
    factory: str
    vx_ref: float = 20.0
    delta_ref: float = float(np.deg2rad(-10.0))
    rear_limit: str = "clip"
    options: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        if ":" not in self.factory:
            raise ValueError(f"factory must be 'module:function', got {self.factory!r}")
        object.__setattr__(self, "options", tuple(sorted((str(k), v) for k, v in dict(self.options).items())))

    def with_options(self, **options: Any) -> "ControllerSpec":
        """Copy with ``options`` merged over the current ones."""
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
    """

    rel_tol: float = 0.05
    window: int = 50
    constraint_tol: float = 1e-6

    def __post_init__(self) -> None:
        if not self.rel_tol > 0:
            raise ValueError(f"rel_tol must be > 0, got {self.rel_tol!r}")
        if self.window < 1:
            raise ValueError(f"window must be >= 1, got {self.window!r}")
        if not self.constraint_tol >= 0:
            raise ValueError(f"constraint_tol must be >= 0, got {self.constraint_tol!r}")

    def tolerance(self, x_ref: Sequence[float]) -> np.ndarray:
        """Per-component tolerance rel_tol |x_ref| (m/s, rad/s, m/s)."""
        return self.rel_tol * np.abs(np.asarray(x_ref, dtype=float))


@dataclass(frozen=True)
class RunResult:
    """Summary of one run; ``==`` compares the deterministic fields only (not timings).

    ``dx``, ``du``, ``step_success`` and ``solve_time`` hold the trajectory; use
    :meth:`closed_loop` for the plotting functions.
    """

    controller: str
    case: RunCase
    success: bool
    stabilized: bool
    settled: bool
    converged: bool
    constraints_ok: bool
    solver_failures: int
    terminated: str
    steady_state_error: tuple[float, float, float]
    max_constraint_violation: float
    reason: str
    dx: np.ndarray = field(compare=False, repr=False)
    du: np.ndarray = field(compare=False, repr=False)
    step_success: np.ndarray = field(compare=False, repr=False)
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

    def same_trajectory(self, other: "RunResult") -> bool:
        """Whether ``other`` has the identical states, inputs and step successes."""
        return (np.array_equal(self.dx, other.dx) and np.array_equal(self.du, other.du)
                and np.array_equal(self.step_success, other.step_success))

    def closed_loop(self, system: TransformedSystem, Ts: float = SAMPLE_TIME) -> ClosedLoopResult:
        """The run as a :class:`~drift.simulation.ClosedLoopResult` around ``system``."""
        n = len(self.du)
        return ClosedLoopResult(Ts=Ts, dx=self.dx, du=self.du, success=self.step_success,
                                status=[""] * n, fallback=[""] * n, solve_time=self.solve_time,
                                iterations=np.zeros(n, dtype=int), terminated=self.terminated, system=system)

    def summary(self) -> dict:
        """JSON-ready dict (the keys of ``robustness.*.cases``).

        Solve times (:attr:`solve_time_mean`, :attr:`solve_time_max`) are left
        out: they differ between reruns, and ``results.json`` must not.
        """
        return {"steady_state_error": list(self.steady_state_error), "success": self.success,
                "stabilized": self.stabilized, "settled": self.settled,
                "converged": self.converged, "constraints_ok": self.constraints_ok,
                "solver_failures": self.solver_failures, "terminated": self.terminated,
                "max_constraint_violation": self.max_constraint_violation, "reason": self.reason}

    # cache round trip
    def _header(self) -> dict:
        return {k: getattr(self, k) for k in ("controller", "success", "stabilized", "settled", "converged", "constraints_ok",
                                               "solver_failures", "terminated", "max_constraint_violation",
                                               "reason")} | {"steady_state_error": list(self.steady_state_error)}

    def _arrays(self) -> dict[str, np.ndarray]:
        return {"dx": self.dx, "du": self.du, "step_success": self.step_success, "solve_time": self.solve_time}

    @classmethod
    def _from_cache(cls, case: RunCase, header: dict, arrays: dict[str, np.ndarray]) -> "RunResult":
        h = dict(header)
        h["steady_state_error"] = tuple(h["steady_state_error"])
        return cls(case=case, **h, **arrays, from_cache=True)


# ------------------------------------------------------------------- systems
@lru_cache(maxsize=16)
def reference_system(vx_ref: float, delta_ref: float, rear_limit: str = "clip") -> TransformedSystem:
    """Nominal transformed system (15) around the equilibrium at (delta_f^ref (rad), v_x^ref (m/s))."""
    return scenarios.reference_system((delta_ref, vx_ref), VehicleModel(PAPER_PARAMS, rear_limit=rear_limit))


@dataclass(frozen=True)
class Plant:
    """The simulated plant: a vehicle model and T_s (s).  Unlike a
    :class:`TransformedSystem` it need not have the reference as an equilibrium
    (:func:`simulate` only uses ``model.step`` and ``Ts``)."""

    model: VehicleModel
    Ts: float = SAMPLE_TIME


def perturbed_plant(system: TransformedSystem, d_mu: float = 0.0, d_Cx: float = 0.0, d_Cy: float = 0.0) -> Plant:
    """Plant with mu + d_mu, C_x + d_Cx, C_y + d_Cy and the nominal reading of (4c) (Section 4)."""
    p = system.model.params
    params = replace(p, mu=p.mu + d_mu, C_x=p.C_x + d_Cx, C_y=p.C_y + d_Cy)
    return Plant(VehicleModel(params, rear_limit=system.model.rear_limit), system.Ts)


_LOCAL = threading.local()


def build_controller(spec: ControllerSpec) -> tuple[TransformedSystem, Controller]:
    """(nominal system, controller) of ``spec``, built once per process and thread."""
    cache = getattr(_LOCAL, "controllers", None)
    if cache is None:
        cache = _LOCAL.controllers = {}
    if spec not in cache:
        module, _, func = spec.factory.partition(":")
        factory = getattr(importlib.import_module(module), func)
        system = reference_system(spec.vx_ref, spec.delta_ref, spec.rear_limit)
        cache[spec] = (system, factory(system, **dict(spec.options)))
    return cache[spec]


# --------------------------------------------------------------------- runs
def evaluate(result: ClosedLoopResult, case: RunCase, controller: str, criterion: SuccessCriterion) -> RunResult:
    """Judge a closed loop with ``criterion`` (see :class:`SuccessCriterion`)."""
    dx = result.dx
    tail = np.abs(dx[-criterion.window:])
    sse = tuple(float(v) for v in tail.mean(axis=0))
    tol = criterion.tolerance(result.system.x_ref)
    complete = not result.terminated and len(dx) > criterion.window
    converged = complete and bool(np.all(tail.max(axis=0) <= tol))
    settled = complete and bool(np.all(np.ptp(dx[-criterion.window:], axis=0) <= tol))
    violation = result.max_constraint_violation()
    constraints_ok = violation <= criterion.constraint_tol
    failures = result.solver_failures
    terminated = re.sub(r"^plant left its domain at step (\d+): stopped", r"stopped at step \1:", result.terminated)
    reasons = []
    if terminated:
        reasons.append(terminated)
    elif not converged:
        reasons.append(f"not within {criterion.rel_tol:.0%} of |x_ref| over the last {criterion.window} samples")
    if not constraints_ok:
        reasons.append(f"constraint violation {violation:.4g}")
    if failures:
        reasons.append(f"{failures} solver failures")
    return RunResult(controller=controller, case=case, success=converged and constraints_ok and failures == 0,
                     stabilized=converged and constraints_ok, settled=settled and constraints_ok,
                     converged=converged, constraints_ok=constraints_ok, solver_failures=failures,
                     terminated=terminated, steady_state_error=sse, max_constraint_violation=violation,
                     reason="; ".join(reasons), dx=result.dx, du=result.du, step_success=result.success,
                     solve_time=result.solve_time)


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

    def step(self, x: np.ndarray, u: np.ndarray, Ts: float) -> np.ndarray:
        if self.max_failures and self.watched.failures_in_a_row >= self.max_failures:
            raise DomainError(f"stopped after {self.max_failures} solver failures in a row")
        x_next = self.model.step(x, u, Ts)
        if self.stop_outside and not bool(state_box().contains(x_next)):
            raise DomainError(f"stopped: the state {np.round(x_next, 4)} left X (12b)")
        return x_next


def run_case(spec: ControllerSpec, case: RunCase, criterion: SuccessCriterion = SuccessCriterion()) -> RunResult:
    """Simulate ``case`` with the controller of ``spec`` on the perturbed plant and judge it.

    A controller that raises ``RuntimeError`` (e.g. a non-finite input) ends
    the run as a failure with the message in ``reason``; nothing is silent.
    """
    system, controller = build_controller(spec)
    plant = perturbed_plant(system, case.d_mu, case.d_Cx, case.d_Cy)
    dist = None if case.disturbance is None else case.disturbance.function(case.seed, case.n_steps)
    if case.max_consecutive_failures or case.stop_outside_state_set:
        controller = _Watched(controller)
        plant = Plant(_StopRule(plant.model, controller, case.max_consecutive_failures,
                                case.stop_outside_state_set), plant.Ts)
    try:
        res = simulate(system, controller, case.dx0, case.n_steps, plant=plant, disturbance=dist)
    except RuntimeError as exc:
        res = ClosedLoopResult(Ts=system.Ts, dx=np.asarray(case.dx0, float).reshape(1, 3), du=np.zeros((0, 2)),
                               success=np.zeros(0, bool), status=[], fallback=[], solve_time=np.zeros(0),
                               iterations=np.zeros(0, int), terminated=f"controller error: {exc}", system=system)
    return evaluate(res, case, spec.name, criterion)


@dataclass(frozen=True)
class SweepResult:
    """All runs of :func:`run_sweep`, in the order of the cases."""

    controller: str
    runs: tuple[RunResult, ...]
    n_cached: int
    n_computed: int

    @property
    def success(self) -> np.ndarray:
        """Success of each run."""
        return np.array([r.success for r in self.runs], dtype=bool)

    @property
    def success_rate(self) -> float:
        """Fraction of successful runs."""
        return float(np.mean(self.success)) if self.runs else 0.0

    @property
    def stabilized_rate(self) -> float:
        """Fraction of stabilized runs (solver failures allowed)."""
        return float(np.mean([r.stabilized for r in self.runs])) if self.runs else 0.0

    def rate_by(self, attribute: str, outcome: str = "success") -> dict[float, float]:
        """Rate of ``outcome`` ("success", "stabilized" or "settled") grouped by a :class:`RunCase` attribute (e.g. ``"d_mu"``)."""
        if outcome not in ("success", "stabilized", "settled"):
            raise ValueError(f"outcome must be 'success', 'stabilized' or 'settled', got {outcome!r}")
        groups: dict[float, list[bool]] = {}
        for r in self.runs:
            groups.setdefault(getattr(r.case, attribute), []).append(getattr(r, outcome))
        return {k: float(np.mean(v)) for k, v in sorted(groups.items())}


def run_sweep(
    spec: ControllerSpec,
    cases: Iterable[RunCase],
    criterion: SuccessCriterion = SuccessCriterion(),
    n_jobs: int = 2,
    backend: Literal["loky", "dask", "sequential"] = "loky",
    cache_dir: str | None | Literal[False] = None,
    progress: bool = True,
) -> SweepResult:
    """Run every case with the controller of ``spec``, in parallel and cached.

    Parameters
    ----------
    spec : ControllerSpec
        Controller and reference.
    cases : iterable of RunCase
        The runs; see :mod:`drift.sweep_cases` for grids and random samples.
    criterion : SuccessCriterion
        Success test applied to every run.
    n_jobs : int
        joblib workers (``1`` runs in this process; ``-1`` all cores).
    backend : {"loky", "dask", "sequential"}
        joblib backend; ``"dask"`` needs a running ``dask.distributed.Client``
        and runs the same code on its workers.
    cache_dir : path, None or False
        Cache directory (None: ``<root>/.cache/sweeps``); False disables caching.
    progress : bool
        Show a tqdm progress bar.
    """
    cases = list(cases)
    for c in cases:
        if not isinstance(c, RunCase):
            raise ValueError(f"cases must be RunCase objects, got {type(c).__name__}")
    if backend not in ("loky", "dask", "sequential"):
        raise ValueError(f"backend must be 'loky', 'dask' or 'sequential', got {backend!r}")
    if int(n_jobs) != n_jobs or n_jobs == 0 or n_jobs < -1:
        raise ValueError(f"n_jobs must be a positive integer or -1, got {n_jobs!r}")
    system = reference_system(spec.vx_ref, spec.delta_ref, spec.rear_limit)
    for c in cases:
        system.state_set.require(c.dx0, f"initial deviation of case {c.label or c}")
    cache = None if cache_dir is False else RunCache(cache_dir)
    modules = ("drift.sweep", spec.factory.partition(":")[0])
    keys = [input_key(spec, c, criterion, modules=modules) for c in cases]
    results: list[RunResult | None] = [None] * len(cases)
    if cache is not None:
        for i, (c, k) in enumerate(zip(cases, keys)):
            hit = cache.load(k)
            if hit is not None:
                results[i] = RunResult._from_cache(c, *hit)
    todo = [i for i, r in enumerate(results) if r is None]
    for i, res in zip(todo, _execute(spec, [cases[i] for i in todo], criterion, n_jobs, backend, progress)):
        results[i] = res
        if cache is not None:
            cache.store(keys[i], res._header(), res._arrays())
    return SweepResult(spec.name, tuple(results), n_cached=len(cases) - len(todo), n_computed=len(todo))


def _execute(spec, cases, criterion, n_jobs, backend, progress):
    """Yield run_case results in the order of ``cases``."""
    from tqdm.auto import tqdm

    bar = tqdm(total=len(cases), desc=f"sweep {spec.name}", disable=not progress or not cases, leave=False)
    try:
        if not cases:
            return
        if backend == "sequential" or (backend == "loky" and n_jobs == 1):
            for c in cases:
                yield run_case(spec, c, criterion)
                bar.update()
            return
        import joblib

        if backend == "dask":
            try:
                from distributed import get_client
                get_client()
            except (ImportError, ValueError) as exc:
                raise ValueError(f"backend='dask' needs dask.distributed and a running Client: {exc}") from exc
        with joblib.parallel_config(backend=backend, n_jobs=n_jobs):
            gen = joblib.Parallel(return_as="generator")(joblib.delayed(run_case)(spec, c, criterion) for c in cases)
            for res in gen:
                yield res
                bar.update()
    finally:
        bar.close()

