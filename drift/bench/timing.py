"""Timing of the benchmark: interleaved closed loops, per-step statistics, ratios and agreement.

Every controller is timed in one process on the paper's closed loops beside peers that solve the same problems
(:mod:`drift.bench.cases`), against T_s = 10 ms and the paper's times. The runs of all cases are interleaved, each after
an untimed step and :func:`gc.freeze`; the statistics pool every step of every run (wall time and the solver's own
time). A ratio (:class:`~drift.bench.ratios.Ratio`) compares two cases over the steps both timed
(:meth:`BenchmarkResult.matched_times`) and names them: two paths of one problem, or, as the paper compares them, the
NMPC and the Koopman-MPC on their own problems.
"""

from __future__ import annotations

import gc
import importlib.metadata
import os
import platform
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_info, threadpool_limits

from ..realtime.rti import RTINMPC
from ..scenarios import PAPER_Q, PAPER_R, same_problem
from ..simulation import ClosedLoopResult, simulate
from .cases import CASE_NAMES, FAST_PATHS, PAPER_KMPC_MS, PAPER_NMPC_MS, BenchmarkCase, Problem, problem_label
from .isolation import simulate_watched
from .ratios import CONTROLLER_RATIOS, RATIOS, STATISTICS, Ratio, ratio_text

__all__ = [
    "BENCH_BLAS_THREADS",
    "TARGETS_MS",
    "TARGETS_MAX_MS",
    "TARGET_RATIOS",
    "RTI_COST_TOLERANCE",
    "closed_loop_cost",
    "TimingStats",
    "BenchmarkResult",
    "run_benchmark",
    "agreement",
    "repeat_floor",
    "machine_info",
    "format_table",
]

TARGETS_MS = {"nmpc": 0.5, "nmpc_rti": 0.1, "kmpc": 0.02}
"""Median wall time per step that the fast paths aim at (ms)."""

TARGETS_MAX_MS = {"nmpc": 10.0, "nmpc_rti": 1.0, "kmpc": 1.0}
"""Largest wall time per step that the fast paths aim at (ms)."""

TARGET_RATIOS = {"do_mpc_over_nmpc_hard": 20.0, "cvxpy_clarabel_over_kmpc": 150.0}
"""Ratio of :data:`~drift.bench.ratios.RATIOS` -> the least value the fast paths aim at against their first peer on the
same problem."""

RTI_COST_TOLERANCE = 0.02
"""Target of ``nmpc_rti.cost_ratio``: the RTI's closed-loop cost within 2 % of that of ``nmpc``."""


@dataclass(frozen=True)
class TimingStats:
    """Per-step solve-time statistics of one case over all its runs; times in ms.

    Attributes
    ----------
    median_ms, p95_ms, mean_ms, max_ms, p99_ms : float
        Of the wall time of each controller call.
    solver_median_ms, solver_p95_ms : float
        Of the solver's own reported time (the wall time where none is reported).
    n_solves, failures, reference_fallbacks : int
        Controller calls; calls with ``success=False``; calls answered by the reference path.
    runs, terminated_runs : int
        Closed loops timed; those that ended early.
    paper_ms : float
        The paper's average time of the controller class.
    solver_time_reported : bool
        Whether the solver reported its own time on some step.
    run_mean_ms, run_max_ms : tuple of float
        Mean and largest wall time of each run, in the order run (for :func:`drift.studies.verdicts.threshold_verdict`).
    capped_steps : int
        Steps answered by a solver's best iterate after a work cap
        (:attr:`drift.simulation.ClosedLoopResult.capped_steps`).
    """

    median_ms: float
    p95_ms: float
    mean_ms: float
    max_ms: float
    solver_median_ms: float
    solver_p95_ms: float
    n_solves: int
    failures: int
    reference_fallbacks: int
    runs: int
    terminated_runs: int
    paper_ms: float
    solver_time_reported: bool
    run_mean_ms: tuple[float, ...] = ()
    p99_ms: float = float("nan")
    capped_steps: int = 0
    run_max_ms: tuple[float, ...] = ()

    @classmethod
    def from_runs(cls, name: str, runs: Sequence[ClosedLoopResult], paper_ms: float) -> TimingStats:
        """Statistics of the closed loops ``runs`` of case ``name``, with the paper's time (ms); ValueError if no step
        was timed.

        Parameters
        ----------
        name : str
        runs : sequence of ClosedLoopResult
        paper_ms : float
        """
        wall = 1e3 * np.concatenate([r.solve_time for r in runs]) if runs else np.zeros(0)
        inner = 1e3 * np.concatenate([r.solver_time for r in runs]) if runs else np.zeros(0)
        if wall.size == 0:
            raise ValueError(f"no solve times recorded for case {name!r}")
        return cls(
            float(np.median(wall)),
            float(np.percentile(wall, 95)),
            float(wall.mean()),
            float(wall.max()),
            float(np.median(inner)),
            float(np.percentile(inner, 95)),
            int(wall.size),
            sum(r.solver_failures for r in runs),
            sum(r.reference_fallbacks for r in runs),
            len(runs),
            sum(bool(r.terminated) for r in runs),
            float(paper_ms),
            bool(np.any(inner != wall)),
            tuple(float(1e3 * np.mean(r.solve_time)) for r in runs if len(r.solve_time)),
            float(np.percentile(wall, 99)),
            sum(r.capped_steps for r in runs),
            tuple(float(1e3 * np.max(r.solve_time)) for r in runs if len(r.solve_time)),
        )


@dataclass(frozen=True)
class BenchmarkResult:
    """Statistics of every case, the agreement of the fast paths, and the raw per-step times (ms)."""

    stats: Mapping[str, TimingStats]
    """Case name -> :class:`TimingStats`."""
    agreement: Mapping[str, dict]
    """:func:`agreement`."""
    mode: str
    """As passed to :func:`run_benchmark`."""
    steps: int
    """Closed-loop steps per run of the ``nmpc`` case."""
    repeats: Mapping[str, int]
    """Case name -> runs of each scenario."""
    machine: Mapping[str, object] = field(default_factory=dict)
    """:func:`machine_info`."""
    by_scenario: Mapping[str, dict] = field(default_factory=dict)
    """Case name -> scenario label -> statistics of its runs, with ``repeats_identical`` (None for one run) and
    ``repeat_min_max_ms`` (the largest :func:`repeat_floor`, None unless the repeats are identical)."""
    wall_ms: Mapping[str, np.ndarray] = field(default_factory=dict, repr=False)
    """Case name -> wall time of each controller call, all runs concatenated (not in :meth:`as_dict`)."""
    solver_ms: Mapping[str, np.ndarray] = field(default_factory=dict, repr=False)
    """Case name -> the solver's own time of each call, all runs concatenated (not in :meth:`as_dict`)."""
    extras: Mapping[str, dict] = field(default_factory=dict)
    """Case name -> entries added to its JSON form: for ``nmpc_rti`` its preparation times and statuses,
    ``initialization_max_ms`` and ``cost_ratio`` (closed-loop cost over that of ``nmpc``; ``cost_ratio_shift`` for
    ``preparation="shift"``); for each fast path of :data:`~drift.bench.cases.FAST_PATHS` ``repeat_min_max_ms`` and
    ``repeat_min_worst_step``; ``setup_error``, ``watchdog_s``, ``hangs`` and ``run_error`` where they apply."""
    preparation_ms: Mapping[str, np.ndarray] = field(default_factory=dict, repr=False)
    """Case name -> preparation time of each step of a real-time-iteration case."""
    steps_per_run: Mapping[str, int] = field(default_factory=dict)
    """Case name -> closed-loop steps of each run of its pooled scenarios."""
    run_wall_ms: Mapping[str, Mapping[str, tuple[np.ndarray, ...]]] = field(default_factory=dict, repr=False)
    """Case name -> scenario label -> wall time of each step of each pooled run (what :meth:`ratios` matches)."""
    problems: Mapping[str, Problem] = field(default_factory=dict)
    """Case name -> the problem it solves (:attr:`~drift.bench.cases.BenchmarkCase.problem`)."""

    def _matched(self, a: str, b: str) -> tuple[np.ndarray, np.ndarray, dict[str, int], dict[str, int]]:
        ra, rb = self.run_wall_ms.get(a, {}), self.run_wall_ms.get(b, {})
        labels = [label for label in ra if label in rb]
        if not labels:
            return np.zeros(0), np.zeros(0), {}, {}
        n = min(len(w) for label in labels for w in (*ra[label], *rb[label]))
        ta, tb = (np.concatenate([w[:n] for label in labels for w in r[label]]) for r in (ra, rb))
        runs = {case: sum(len(r[label]) for label in labels) for case, r in ((a, ra), (b, rb))}
        return ta, tb, dict.fromkeys(labels, n), runs

    def matched_times(self, a: str, b: str) -> tuple[np.ndarray, np.ndarray]:
        """The wall times (ms) of cases ``a`` and ``b`` over the runs of the scenarios both ran, each cut to the
        shortest of them; empty when they share no scenario.

        Parameters
        ----------
        a, b : str
            Case names.
        """
        return self._matched(a, b)[:2]

    def _ratio(self, a: str, b: str, statistic: str, solved: bool = True) -> Ratio:
        ta, tb, steps, runs = self._matched(a, b)
        stat = STATISTICS[statistic]
        value = float(stat(ta) / stat(tb)) if solved and ta.size and tb.size else None
        return Ratio(value, a, b, statistic, (self.problems[a], self.problems[b]), steps, runs)

    def ratios(self) -> dict[str, Ratio]:
        """The ratios of :data:`~drift.bench.ratios.RATIOS` (medians) and ``<peer>_over_nmpc`` for every CasADi peer
        timed, each over the steps both cases timed, of the pairs that solve the same problem (value None for a peer
        that solved none of its steps)."""
        st, pr = self.stats, self.problems
        pairs = dict(RATIOS)
        for name in st:  # every peer of the soft Problem 1 against the capped SQP
            if name.startswith("peers.casadi") or name == "peers.fatrop":
                pairs[f"{name.removeprefix('peers.')}_over_nmpc"] = (name, "nmpc")
        out = {}
        for key, (a, b) in pairs.items():
            if a in st and b in st and a in pr and b in pr and pr[a].same_as(pr[b]):
                out[key] = self._ratio(a, b, "median", st[a].failures < st[a].n_solves)
        return out

    def controller_ratios(self) -> dict[str, Ratio]:
        """The ratios of :data:`~drift.bench.ratios.CONTROLLER_RATIOS`, NMPC over Koopman-MPC on their own problems,
        each over the steps both cases timed."""
        st, pr = self.stats, self.problems
        return {
            k: self._ratio(a, b, statistic)
            for k, (a, b, statistic) in CONTROLLER_RATIOS.items()
            if a in st and b in st and a in pr and b in pr
        }

    def targets(self) -> dict[str, float | bool]:
        """The targets of :data:`TARGETS_MS`, :data:`TARGETS_MAX_MS`, :data:`TARGET_RATIOS` and
        :data:`RTI_COST_TOLERANCE`, each with whether the fast paths meet it (``<key>_met``)."""
        out: dict[str, float | bool] = {}
        for case, target in TARGETS_MS.items():
            out[f"{case}_median_ms"] = target
            out[f"{case}_met"] = bool(self.stats[case].median_ms <= target)
            out[f"{case}_max_ms"] = TARGETS_MAX_MS[case]
            out[f"{case}_max_met"] = bool(self.stats[case].max_ms <= TARGETS_MAX_MS[case])
        ratios = self.ratios()
        for key, least in TARGET_RATIOS.items():
            if key in ratios and ratios[key].value is not None:
                out[f"{key}_target"] = least
                out[f"{key}_met"] = bool(ratios[key].value >= least)
        ratio = self.extras.get("nmpc_rti", {}).get("cost_ratio")
        if ratio is not None:
            out["nmpc_rti_cost_ratio_tolerance"] = RTI_COST_TOLERANCE
            out["nmpc_rti_cost_met"] = bool(abs(ratio - 1.0) <= RTI_COST_TOLERANCE)
        return out

    def as_dict(self) -> dict:
        """JSON-ready form (no timestamps): ``mode``, ``steps``, ``repeats``, ``steps_per_run``, ``ratios`` and
        ``controller_ratios`` (:meth:`~drift.bench.ratios.Ratio.as_dict`), ``paper_nmpc_over_kmpc``, ``targets``,
        ``agreement``, ``machine``, and under each case name its :class:`TimingStats` fields with its ``problem``,
        extras and ``by_scenario`` (the ``peers.`` cases under ``peers``, without the prefix)."""
        out: dict = {
            "mode": self.mode,
            "steps": self.steps,
            "repeats": dict(self.repeats),
            "steps_per_run": dict(self.steps_per_run),
            "peers": {},
        }
        names = list(self.stats) + [n for n in self.extras if n not in self.stats]
        for name in names:
            s = self.stats.get(name)
            entry = {**(s.__dict__ if s is not None else {"median_ms": None})}
            if name in self.problems:
                entry["problem"] = self.problems[name].as_dict()
            entry.update(self.extras.get(name, {}), by_scenario=dict(self.by_scenario.get(name, {})))
            if name.startswith("peers."):
                out["peers"][name.removeprefix("peers.")] = entry
            else:
                out[name] = entry
        out.update(
            ratios={k: r.as_dict() for k, r in self.ratios().items()},
            controller_ratios={k: r.as_dict() for k, r in self.controller_ratios().items()},
            paper_nmpc_over_kmpc=PAPER_NMPC_MS / PAPER_KMPC_MS,
            targets=self.targets(),
            agreement=dict(self.agreement),
            machine=dict(self.machine),
        )
        return out


def closed_loop_cost(run: ClosedLoopResult) -> float:
    """Closed-loop cost sum_k dx(k)'Q dx(k) + dU(k)'R dU(k) of a run with the paper's Q, R (39).

    Parameters
    ----------
    run : ClosedLoopResult
    """
    dx, du = run.dx[: len(run.du)], run.du
    return float(np.einsum("ki,ij,kj->", dx, PAPER_Q, dx) + np.einsum("ki,ij,kj->", du, PAPER_R, du))


def _difference(a: ClosedLoopResult, b: ClosedLoopResult, first: int) -> dict[str, float | int]:
    n = min(len(a.du), len(b.du))
    ddx = np.abs(a.dx[: n + 1] - b.dx[: n + 1])
    ddu = np.abs(a.du[:n] - b.du[:n])
    k = min(first, n)
    return {
        "steps": int(n),
        "first_steps": int(k),
        "dx_max_first_steps": float(ddx[: k + 1].max()),
        "dx_max": float(ddx.max()),
        "du_max": float(ddu.max()) if n else 0.0,
    }


def agreement(runs: Mapping[str, ClosedLoopResult], first: int = 20) -> dict[str, dict]:
    """How closely ``nmpc`` and ``kmpc`` follow ``peers.ipopt_reference`` and ``peers.cvxpy_clarabel`` on the
    nominal loops (KeyError if one is missing): the largest state difference over steps 0..``first`` and over all
    steps (m/s, rad/s, m/s), the largest input difference (N) and the steps compared.

    Parameters
    ----------
    runs : mapping case name -> ClosedLoopResult
    first : int
    """
    return {
        "nmpc_vs_ipopt_reference": _difference(runs["nmpc"], runs["peers.ipopt_reference"], first),
        "kmpc_vs_cvxpy_clarabel": _difference(runs["kmpc"], runs["peers.cvxpy_clarabel"], first),
    }


def machine_info() -> dict[str, object]:
    """The machine: ``cpu``, ``cores``, ``usable_cores``, ``blas_threads`` (threadpoolctl), ``python``, ``system`` and
    ``versions`` of the numerical packages."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    versions = {}
    for pkg in ("numpy", "scipy", "casadi", "daqp", "cvxpy", "clarabel", "do-mpc"):
        try:
            versions[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            versions[pkg] = "not installed"
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    blas = sorted({int(i["num_threads"]) for i in threadpool_info() if i.get("user_api") == "blas"})
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "usable_cores": usable,
        "blas_threads": blas,
        "python": platform.python_version(),
        "system": platform.system(),
        "versions": versions,
    }


def repeat_floor(runs: Sequence[ClosedLoopResult]) -> np.ndarray | None:
    """Each step's fastest wall time (ms) over ``runs``, repeated closed loops of one scenario; None for fewer than two
    runs, or when their states, inputs, statuses, iterations or lengths differ.

    Parameters
    ----------
    runs : sequence of ClosedLoopResult
    """
    if len(runs) < 2:
        return None
    first = runs[0]
    for r in runs[1:]:
        same = (
            len(r.solve_time) == len(first.solve_time)
            and np.array_equal(r.dx, first.dx)
            and np.array_equal(r.du, first.du)
            and list(r.status) == list(first.status)
            and np.array_equal(r.iterations, first.iterations)
        )
        if not same:
            return None
    return 1e3 * np.min(np.stack([np.asarray(r.solve_time) for r in runs]), axis=0)


def _slowest_repeat_step(
    by_label: Mapping[str, Sequence[ClosedLoopResult]], floors: Mapping[str, np.ndarray | None]
) -> dict:
    """``repeat_min_max_ms`` and ``repeat_min_worst_step`` of a case; None unless all scenarios repeated identically."""
    worst, where = None, None
    for label, runs in by_label.items():
        floor = floors[label]
        if floor is None:
            return {"repeat_min_max_ms": None, "repeat_min_worst_step": None}
        k = int(np.argmax(floor)) if floor.size else None
        if k is not None and (worst is None or floor[k] > worst):
            r = runs[0]
            worst = float(floor[k])
            where = {
                "scenario": label,
                "step": k,
                "ms": worst,
                "measured_ms": [float(1e3 * x.solve_time[k]) for x in runs],
                "iterations": int(r.iterations[k]),
                "status": r.status[k],
            }
    return {"repeat_min_max_ms": worst, "repeat_min_worst_step": where}


def _scenario_summary(runs: Sequence[ClosedLoopResult], floor: np.ndarray | None) -> dict:
    """The ``by_scenario`` entry of one scenario's runs."""
    wall = 1e3 * np.concatenate([r.solve_time for r in runs])
    return {
        "median_ms": float(np.median(wall)) if wall.size else None,
        "runs": len(runs),
        "failures": sum(r.solver_failures for r in runs),
        "reference_fallbacks": sum(r.reference_fallbacks for r in runs),
        "terminated_runs": sum(bool(r.terminated) for r in runs),
        "p99_ms": float(np.percentile(wall, 99)) if wall.size else None,
        "max_ms": float(wall.max()) if wall.size else None,
        "capped_steps": sum(r.capped_steps for r in runs),
        "repeats_identical": None if len(runs) < 2 else floor is not None,
        "repeat_min_max_ms": float(floor.max()) if floor is not None and floor.size else None,
    }


def _classic_rti_cost(case: BenchmarkCase, cost: Mapping[tuple[str, int, str], float]) -> dict:
    """``cost_ratio_shift`` and its values by scenario: the classic RTI's cost over that of ``nmpc``, once, untimed."""
    rti = case.controller
    classic = same_problem(rti, "rti", preparation="shift")
    mine, theirs, by = 0.0, 0.0, {}
    for sc in case.scenarios:
        sqp = cost.get(("nmpc", 0, sc.label))
        if not sqp:
            continue
        run = simulate(
            case.system, classic, case.dx0, sc.n_steps or case.n_steps, plant=sc.plant, disturbance=sc.disturbance
        )
        c = closed_loop_cost(run)
        by[sc.label] = c / sqp
        mine, theirs = mine + c, theirs + sqp
    return {"cost_ratio_shift": mine / theirs if theirs else None, "cost_ratio_shift_by_scenario": by}


BENCH_BLAS_THREADS = 1
"""BLAS threads while the benchmark runs (threadpoolctl), for every case alike: the controllers' matrices are small."""


def run_benchmark(
    cases: Mapping[str, BenchmarkCase],
    mode: str = "quick",
    first: int = 20,
    progress: Callable[[str, int, str], None] | None = None,
) -> BenchmarkResult:
    """Time the closed loops of ``cases`` (every name of :data:`~drift.bench.cases.CASE_NAMES`, as
    :func:`~drift.bench.cases.build_cases` returns them) interleaved (module docstring), with
    :data:`BENCH_BLAS_THREADS`; ValueError if a case is missing or recorded no solve time.

    Parameters
    ----------
    cases : mapping name -> BenchmarkCase
    mode : str
        Recorded in the result.
    first : int
        Initial window of :func:`agreement` (steps).
    progress : callable(name, repeat, scenario label), optional
        Called before each run.
    """
    with threadpool_limits(limits=BENCH_BLAS_THREADS, user_api="blas"):
        return _run_benchmark(cases, mode, first, progress)


def _run_benchmark(
    cases: Mapping[str, BenchmarkCase],
    mode: str,
    first: int,
    progress: Callable[[str, int, str], None] | None,
) -> BenchmarkResult:
    """:func:`run_benchmark` inside its BLAS thread limit."""
    missing = [n for n in CASE_NAMES if n not in cases]
    if missing:
        raise ValueError(f"benchmark cases missing: {missing} (expected {list(CASE_NAMES)})")
    live = {n: c for n, c in cases.items() if not c.setup_error}
    hangs: dict[str, list[dict]] = {}
    runs: dict[str, list[ClosedLoopResult]] = {name: [] for name in live}  # the pooled runs
    pooled_by_label: dict[str, dict[str, list[np.ndarray]]] = {name: {} for name in live}
    prep: dict[str, list[float]] = {}
    prep_status: dict[str, list[str]] = {}
    init: dict[str, list[float]] = {}
    cost: dict[tuple[str, int, str], float] = {}
    by_label: dict[str, dict[str, list[ClosedLoopResult]]] = {name: {} for name in live}
    nominal: dict[str, ClosedLoopResult] = {}
    most = max(sc.repeats or c.repeats for c in live.values() for sc in c.scenarios)
    try:
        for rep in range(most):
            for j in range(max(len(c.scenarios) for c in live.values())):
                for name, case in live.items():
                    if j >= len(case.scenarios) or rep >= (case.scenarios[j].repeats or case.repeats):
                        continue
                    sc = case.scenarios[j]
                    if progress is not None:
                        progress(name, rep, sc.label)
                    steps = sc.n_steps or case.n_steps
                    loop = (case.system, case.controller, case.dx0, steps)
                    gc.collect()  # the garbage so far, then every live object out of the collector's sweeps
                    gc.freeze()
                    if case.watchdog_s is None:  # untimed step, then simulate() resets (a watched case: in its child)
                        case.controller.solve(np.asarray(case.dx0, dtype=float))
                        run = simulate(*loop, plant=sc.plant, disturbance=sc.disturbance)
                    else:
                        watched = simulate_watched(*loop, sc.plant, sc.disturbance, budget_s=case.watchdog_s)
                        if watched.hung_step is not None:
                            hangs.setdefault(name, []).append(
                                {"scenario": sc.label, "repeat": rep, "step": watched.hung_step}
                            )
                        run = watched.run
                        if run is None:
                            continue
                    by_label[name].setdefault(sc.label, []).append(run)
                    nominal.setdefault(name, run)
                    cost[(name, rep, sc.label)] = closed_loop_cost(run)
                    if not sc.pooled:
                        continue
                    runs[name].append(run)
                    pooled_by_label[name].setdefault(sc.label, []).append(1e3 * np.asarray(run.solve_time))
                    if isinstance(case.controller, RTINMPC):
                        prep.setdefault(name, []).extend(case.controller.preparation_times)
                        prep_status.setdefault(name, []).extend(case.controller.preparation_status)
                        init.setdefault(name, []).append(case.controller.initialization_time)
    finally:
        gc.unfreeze()

    timed = {n for n in live if any(len(r.solve_time) for r in runs[n])}
    stats = {name: TimingStats.from_runs(name, runs[name], live[name].paper_ms) for name in live if name in timed}
    extras: dict[str, dict] = {n: {"setup_error": c.setup_error} for n, c in cases.items() if c.setup_error}
    for name, case in live.items():
        if case.watchdog_s is not None:
            extras.setdefault(name, {}).update(hangs=hangs.get(name, []), watchdog_s=case.watchdog_s)
        if name not in timed:
            extras.setdefault(name, {})["run_error"] = "no step finished: " + "; ".join(
                f"{h['scenario']} run {h['repeat'] + 1} hung at step {h['step']}" for h in hangs.get(name, [])
            )
    floors = {n: {label: repeat_floor(rs) for label, rs in by_label[n].items()} for n in live}
    by_scenario = {
        n: {label: _scenario_summary(rs, floors[n][label]) for label, rs in by_label[n].items()} for n in live
    }
    for name in FAST_PATHS:  # the fast paths' slowest step by the fastest of its repeats, over their pooled runs
        if name in timed:
            pooled = {label: rs for label, rs in by_label[name].items() if label in pooled_by_label[name]}
            extras.setdefault(name, {}).update(_slowest_repeat_step(pooled, floors[name]))
    for name, times in prep.items():
        p = 1e3 * np.asarray(times)
        statuses = prep_status[name]
        extras.setdefault(name, {}).update(
            preparation=live[name].controller.preparation,
            preparation_median_ms=float(np.median(p)) if p.size else None,
            preparation_p99_ms=float(np.percentile(p, 99)) if p.size else None,
            preparation_max_ms=float(p.max()) if p.size else None,
            preparation_status={st: statuses.count(st) for st in sorted(set(statuses))},
            initialization_max_ms=max(1e3 * t for t in init[name] if t is not None) if any(init[name]) else None,
        )
    if "nmpc_rti" in live:
        pairs = [(k, cost.get(("nmpc",) + k[1:])) for k in cost if k[0] == "nmpc_rti"]
        pairs = [(k, c) for k, c in pairs if c]
        extras.setdefault("nmpc_rti", {})["cost_ratio"] = (
            sum(cost[k] for k, _ in pairs) / sum(c for _, c in pairs) if pairs else None
        )
        for label, summary in by_scenario["nmpc_rti"].items():
            mine = [(cost[k], c) for k, c in pairs if k[2] == label]
            summary["cost_ratio"] = sum(a for a, _ in mine) / sum(b for _, b in mine) if mine else None
        extras["nmpc_rti"].update(_classic_rti_cost(live["nmpc_rti"], cost))
    return BenchmarkResult(
        stats=stats,
        agreement=agreement(nominal, first),
        mode=mode,
        steps=int(cases["nmpc"].n_steps),
        repeats={name: cases[name].repeats for name in cases},
        machine=machine_info(),
        by_scenario=by_scenario,
        wall_ms={n: 1e3 * np.concatenate([r.solve_time for r in runs[n]]) for n in timed},
        solver_ms={n: 1e3 * np.concatenate([r.solver_time for r in runs[n]]) for n in timed},
        extras=extras,
        preparation_ms={n: 1e3 * np.asarray(t) for n, t in prep.items()},
        steps_per_run={name: int(case.n_steps) for name, case in cases.items()},
        run_wall_ms={n: {label: tuple(w) for label, w in by.items()} for n, by in pooled_by_label.items()},
        problems={name: case.problem for name, case in cases.items()},
    )


def format_table(result: BenchmarkResult | Mapping) -> str:
    """Readable table of a result or of its :meth:`~BenchmarkResult.as_dict` form: per case the times (ms), failures,
    fallbacks, the paper's time, the problem and the ratio to the fast path of that problem; then every ratio with the
    steps it compares, targets, agreement and machine. KeyError if the mapping lacks an entry.

    Parameters
    ----------
    result : BenchmarkResult or mapping
    """
    d = result.as_dict() if isinstance(result, BenchmarkResult) else result
    peer_of: dict[str, tuple[str, str]] = {}  # numerator -> (ratio, fast path), the first ratio to a fast path
    for key, ratio in d["ratios"].items():
        if not ratio["denominator"].startswith("peers."):
            peer_of.setdefault(ratio["numerator"], (key, ratio["denominator"]))
    steps = d.get("steps_per_run", {})
    head = (
        f"{'case':25} {'runs':>8} {'median':>8} {'p95':>8} {'mean':>8} {'solver':>8} {'fail':>4} {'fallb':>5} "
        f"{'paper':>6}  {'problem':25} ratio"
    )
    title = (
        f"drift.bench ({d['mode']} mode, {d['steps']} steps per run of the fast paths; runs = runs x steps): "
        "wall time per step in ms, solver = the solver's own median"
    )
    lines = [title, head, "-" * len(head)]
    order = {n: i for i, n in enumerate(CASE_NAMES)}  # the order of the tables, also for a JSON with sorted keys
    peers = sorted((f"peers.{p}" for p in d["peers"]), key=lambda n: order.get(n, len(order)))
    names = [n for n in CASE_NAMES if n in d and not n.startswith("peers.")] + peers
    for name in names:
        s = d["peers"][name.removeprefix("peers.")] if name.startswith("peers.") else d[name]
        problem = problem_label(s["problem"]) if s.get("problem") else "?"
        if s.get("median_ms") is None:
            why = s.get("setup_error") or s.get("run_error", "no run")
            lines.append(f"{name:25} not timed ({problem}): {why}")
            continue
        value = d["ratios"][peer_of[name][0]]["value"] if name in peer_of else None
        ratio = f"{value:.1f}x {peer_of[name][1]}" if value is not None else "-"
        runs = f"{s['runs']}x{steps.get(name, d['steps'])}"
        lines.append(
            f"{name:25} {runs:>8} {s['median_ms']:8.4f} {s['p95_ms']:8.4f} {s['mean_ms']:8.4f} "
            f"{s['solver_median_ms']:8.4f} {s['failures']:4d} {s['reference_fallbacks']:5d} "
            f"{s['paper_ms']:6.1f}  {problem:25} {ratio}"
        )
    for peer, s in d["peers"].items():
        for h in s.get("hangs", []):
            lines.append(
                f"peers.{peer}: {h['scenario']} run {h['repeat'] + 1} hung at step {h['step']} (no return within "
                f"{s['watchdog_s']:.0f} s; the steps before it are timed)"
            )
    for name in [n for n in FAST_PATHS if d.get(n, {}).get("median_ms") is not None]:
        s = d[name]
        lines.append(
            f"{name}: p99 {s.get('p99_ms', float('nan')):.3f} ms, max {s['max_ms']:.3f} ms, "
            f"capped steps {s.get('capped_steps', 0)}"
        )
        w = s.get("repeat_min_worst_step")
        if w is not None:
            lines.append(
                f"{name}: slowest step timed as the fastest of its {len(w['measured_ms'])} identical repeats "
                f"{w['ms']:.3f} ms ({w['scenario']}, step {w['step']}, {w['iterations']} iterations, "
                f"{w['status']}; measured {', '.join(f'{m:.3f}' for m in w['measured_ms'])} ms)"
            )
    if "nmpc_rti" in d and d["nmpc_rti"].get("cost_ratio") is not None:
        rti = d["nmpc_rti"]
        lines.append(
            f"nmpc_rti ({rti.get('preparation', '?')} preparation): preparation median "
            f"{rti['preparation_median_ms']:.3f} ms, p99 {rti.get('preparation_p99_ms', float('nan')):.3f} ms, "
            f"max {rti.get('preparation_max_ms', float('nan')):.3f} ms; closed-loop cost RTI / SQP "
            f"{rti['cost_ratio']:.4f}"
        )
        if rti.get("cost_ratio_shift") is not None:
            lines.append(f"nmpc_rti: the classic RTI (shift preparation), cost / SQP {rti['cost_ratio_shift']:.4f}")
        if rti.get("preparation_status"):
            lines.append(
                "nmpc_rti: preparations "
                + ", ".join(f"{k} {v}" for k, v in rti["preparation_status"].items())
                + (
                    f"; initialization before each run at most {rti['initialization_max_ms']:.3f} ms"
                    if rti.get("initialization_max_ms") is not None
                    else ""
                )
            )
        by = {lab: v.get("cost_ratio") for lab, v in d["nmpc_rti"]["by_scenario"].items()}
        if len(by) > 1:
            lines.append(
                "nmpc_rti: cost ratio by scenario: "
                + ", ".join(f"{lab} {v:.4f}" for lab, v in by.items() if v is not None)
            )
    r, c, a, m, t = d["ratios"], d["controller_ratios"], d["agreement"], d["machine"], d["targets"]
    met = {k: "met" if t[f"{k}_met"] else "not met" for k in TARGETS_MS}
    met_max = {k: "met" if t[f"{k}_max_met"] else "not met" for k in TARGETS_MAX_MS}
    lines += ["", "ratios of two paths of one problem (medians over the steps both timed):"]
    lines += [f"  {k}: {ratio_text(v)}" for k, v in r.items()]
    lines.append(
        f"the paper's comparison, NMPC over Koopman-MPC on their own problems (paper 512 / 4.5 = "
        f"{d['paper_nmpc_over_kmpc']:.1f}):"
    )
    lines += [f"  {k}: {ratio_text(v)}" for k, v in c.items()]
    lines += [
        "median targets: " + ", ".join(f"{k} <= {v} ms {met[k]}" for k, v in TARGETS_MS.items()),
        "max targets: " + ", ".join(f"{k} <= {v} ms {met_max[k]}" for k, v in TARGETS_MAX_MS.items()),
    ]
    against = [
        f"{k} {r[k]['value']:.1f} >= {v:g} {'met' if t[f'{k}_met'] else 'not met'}"
        for k, v in TARGET_RATIOS.items()
        if f"{k}_met" in t
    ]
    if against:
        lines.append("ratio targets: " + ", ".join(against))
    if "nmpc_rti_cost_met" in t:
        lines.append(
            f"cost target: nmpc_rti's closed-loop cost within {t['nmpc_rti_cost_ratio_tolerance']:.0%} of nmpc's "
            f"{'met' if t['nmpc_rti_cost_met'] else 'not met'}"
        )
    for name in names:
        by = (d["peers"][name.removeprefix("peers.")] if name.startswith("peers.") else d[name])["by_scenario"]
        if len(by) > 1:
            lines.append(
                f"{name} failures/fallbacks by scenario: "
                + ", ".join(f"{lab} {v['failures']}/{v['reference_fallbacks']}" for lab, v in by.items())
            )
    n, k = a["nmpc_vs_ipopt_reference"], a["kmpc_vs_cvxpy_clarabel"]
    lines.append(
        f"agreement: nmpc vs IPOPT max |ddx| {n['dx_max_first_steps']:.2e} (first {n['first_steps']} "
        f"steps), {n['dx_max']:.2e} (all); kmpc vs cvxpy max |ddU| {k['du_max']:.2e} N"
    )
    lines.append(f"machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}")
    return "\n".join(lines)
