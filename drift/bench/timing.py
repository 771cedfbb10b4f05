"""Timing of the benchmark: interleaved closed loops, per-step statistics, ratios and agreement.

The paper reports average computation times of 512 ms for the NMPC and
4.5 ms for the Koopman-MPC (MATLAB R2015b, Intel i7-10700), against a
sampling time T_s = 10 ms.  Absolute times depend on the machine, the
language and the solver, so this module measures every controller in the
same process, on the paper's closed loops, and compares each real-time path
with peers that solve the same problem: the fast paths ``nmpc`` (SQP + DAQP)
and ``kmpc`` (Problem 3 with DAQP) against IPOPT, do-mpc, cvxpy + Clarabel
and Clarabel (the cases of :mod:`drift.bench.cases`).

Every controller is built once, outside the timing, and solves one untimed
step before the runs (first-call overheads); :func:`drift.simulation.simulate`
resets it before each run.  The runs are interleaved (case A repeat 1, case B
repeat 1, ..., case A repeat 2, ...), so that a change of machine load hits
all cases alike.  The statistics are over all closed-loop steps of all runs:
the wall time of each controller call (``ClosedLoopResult.solve_time``,
modelling layer included) and the time the solver reports for itself
(``solver_time``; equal to the wall time where a solver reports none).

Quick mode (default): the nominal loops only, 3 repeats on the NMPC side and 3
on the Koopman side.  Full mode (``--full``): 5 repeats of each, and besides
the nominal loop the four perturbed plants of Figs. 9-10 and 16-17
(:data:`drift.scenarios.PAPER_PERTURBATIONS`) and the disturbance (47).  The same
run also measures how closely the fast paths follow their references
(:func:`agreement`).  Nothing here is asserted in a test.
"""

from __future__ import annotations

import importlib.metadata
import os
import platform
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..simulation import ClosedLoopResult, simulate
from .cases import CASE_NAMES, PAPER_KMPC_MS, PAPER_NMPC_MS, BenchmarkCase

__all__ = [
    "TARGETS_MS",
    "RATIOS",
    "MEAN_RATIOS",
    "TimingStats",
    "BenchmarkResult",
    "run_benchmark",
    "agreement",
    "machine_info",
    "format_table",
]

TARGETS_MS = {"nmpc": 1.0, "kmpc": 0.05}
"""Median wall time per step that the fast paths aim at (ms)."""

RATIOS = {
    "do_mpc_over_nmpc": ("peers.do_mpc", "nmpc"),
    "ipopt_reference_over_nmpc": ("peers.ipopt_reference", "nmpc"),
    "cvxpy_clarabel_over_kmpc": ("peers.cvxpy_clarabel", "kmpc"),
    "clarabel_problem3_over_kmpc": ("peers.clarabel_problem3", "kmpc"),
    "nmpc_over_kmpc": ("nmpc", "kmpc"),
    "ipopt_reference_over_cvxpy_clarabel": ("peers.ipopt_reference", "peers.cvxpy_clarabel"),
}
"""Ratio name -> (numerator case, denominator case), of the median wall times."""

MEAN_RATIOS = {
    "nmpc_over_kmpc_mean": ("nmpc", "kmpc"),
    "ipopt_reference_over_cvxpy_clarabel_mean": ("peers.ipopt_reference", "peers.cvxpy_clarabel"),
}
"""Ratio name -> (numerator, denominator), of the mean wall times (the paper's "average computation time")."""


@dataclass(frozen=True)
class TimingStats:
    """Per-step solve-time statistics of one case over all its runs (ms).

    Attributes
    ----------
    median_ms, p95_ms, mean_ms, max_ms : float
        Of the wall time of each controller call (ms).
    solver_median_ms, solver_p95_ms : float
        Of the solver's own reported time (ms; the wall time where none is reported).
    n_solves, failures, reference_fallbacks : int
        Controller calls; calls with ``success=False``; calls answered by the reference path.
    runs, terminated_runs : int
        Closed loops timed; those that ended early (plant left its domain).
    paper_ms : float
        The paper's average time of the controller class (ms).
    solver_time_reported : bool
        Whether the solver reported its own time on some step (else the
        solver columns repeat the wall time).
    run_mean_ms : tuple of float
        Mean wall time per step of each run (ms), in the order run: the
        repeated measurements behind a threshold verdict
        (:func:`drift.studies.verdicts.threshold_verdict`).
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

    @classmethod
    def from_runs(cls, name: str, runs: Sequence[ClosedLoopResult], paper_ms: float) -> TimingStats:
        """Statistics of the closed loops ``runs`` of case ``name``; ValueError if no step was timed.

        Parameters
        ----------
        name : str
            Case name (used in the error message only).
        runs : sequence of ClosedLoopResult
            The timed closed loops of the case; their ``solve_time`` and
            ``solver_time`` (s) are converted to ms and pooled over all runs.
        paper_ms : float
            The paper's average time of the controller class (ms), stored as ``paper_ms``.

        Returns
        -------
        TimingStats
            Median, 95th percentile, mean and maximum of the pooled wall times
            and median and 95th percentile of the solver times (ms), with the
            counts of solves, failures, reference fallbacks, runs and terminated runs.

        Raises
        ------
        ValueError
            ``runs`` is empty or holds no timed step.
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
        )


@dataclass(frozen=True)
class BenchmarkResult:
    """Statistics of every case, the agreement of the fast paths, and the raw per-step times.

    ``by_scenario`` holds, per case and scenario label, the median wall time
    (ms), failures, reference fallbacks and runs.  ``wall_ms`` and
    ``solver_ms`` hold the per-step times of each case (ms, all runs
    concatenated), for plots; they are not part of :meth:`as_dict`.

    Attributes
    ----------
    stats : mapping case name -> TimingStats
        Per-step statistics of each case over all its runs (ms).
    agreement : mapping str -> dict
        How closely the fast paths follow their references, as :func:`agreement` returns.
    mode : str
        Mode label, as passed to :func:`run_benchmark` (``"quick"`` by default).
    steps : int
        Closed-loop steps per run (``n_steps`` of the ``nmpc`` case).
    repeats : mapping case name -> int
        Runs of each scenario of each case.
    machine : mapping str -> object
        The machine and package versions, as :func:`machine_info` returns.
    by_scenario : mapping case name -> dict
        Per scenario label: ``median_ms`` (ms; None if no step was timed),
        ``runs``, ``failures``, ``reference_fallbacks`` and ``terminated_runs``.
    wall_ms : mapping case name -> ndarray (n_solves,)
        Wall time of each controller call (ms), all runs concatenated.
    solver_ms : mapping case name -> ndarray (n_solves,)
        The solver's own time of each call (ms; the wall time where none is reported), all runs concatenated.
    """

    stats: Mapping[str, TimingStats]
    agreement: Mapping[str, dict]
    mode: str
    steps: int
    repeats: Mapping[str, int]
    machine: Mapping[str, object] = field(default_factory=dict)
    by_scenario: Mapping[str, dict] = field(default_factory=dict)
    wall_ms: Mapping[str, np.ndarray] = field(default_factory=dict, repr=False)
    solver_ms: Mapping[str, np.ndarray] = field(default_factory=dict, repr=False)

    def ratios(self) -> dict[str, float]:
        """Ratios of the median wall times (:data:`RATIOS`), of the means (:data:`MEAN_RATIOS`),
        and the paper's 512 / 4.5 (``paper_nmpc_over_kmpc``).

        Returns
        -------
        dict str -> float
            The ratios (dimensionless), keyed by the names of :data:`RATIOS`
            and :data:`MEAN_RATIOS` and ``paper_nmpc_over_kmpc``.
        """
        out = {k: self.stats[a].median_ms / self.stats[b].median_ms for k, (a, b) in RATIOS.items()}
        out.update({k: self.stats[a].mean_ms / self.stats[b].mean_ms for k, (a, b) in MEAN_RATIOS.items()})
        out["paper_nmpc_over_kmpc"] = PAPER_NMPC_MS / PAPER_KMPC_MS
        return out

    def targets(self) -> dict[str, float | bool]:
        """The median targets of :data:`TARGETS_MS` (ms) and whether the fast paths meet them.

        Returns
        -------
        dict str -> float or bool
            For each case of :data:`TARGETS_MS`: ``<case>_median_ms``, the
            target (ms), and ``<case>_met``, whether the case's median wall
            time is at most the target.
        """
        out: dict[str, float | bool] = {}
        for case, target in TARGETS_MS.items():
            out[f"{case}_median_ms"] = target
            out[f"{case}_met"] = bool(self.stats[case].median_ms <= target)
        return out

    def as_dict(self) -> dict:
        """JSON-ready form: ``nmpc``, ``kmpc``, ``peers.<name>``, ``ratios``, ``targets``, ``agreement``, ...
        (no timestamps).

        Returns
        -------
        dict
            ``mode``, ``steps``, ``repeats``, ``ratios`` (:meth:`ratios`),
            ``targets`` (:meth:`targets`), ``agreement``, ``machine``; the
            fields of each case's :class:`TimingStats` (ms) with its
            ``by_scenario`` entry, under the case name, the ``peers.`` cases
            under ``peers`` -> name without the prefix.  ``wall_ms`` and
            ``solver_ms`` are left out.
        """
        out: dict = {"mode": self.mode, "steps": self.steps, "repeats": dict(self.repeats), "peers": {}}
        for name, s in self.stats.items():
            entry = {**s.__dict__, "by_scenario": dict(self.by_scenario.get(name, {}))}
            if name.startswith("peers."):
                out["peers"][name.removeprefix("peers.")] = entry
            else:
                out[name] = entry
        out.update(
            ratios=self.ratios(), targets=self.targets(), agreement=dict(self.agreement), machine=dict(self.machine)
        )
        return out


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
    """How closely the fast paths follow their references, on the nominal loops.

    Parameters
    ----------
    runs : mapping case name -> ClosedLoopResult
        One nominal run of ``nmpc``, ``peers.ipopt_reference``, ``kmpc`` and
        ``peers.cvxpy_clarabel``.
    first : int
        Length of the initial window (steps).

    Returns
    -------
    dict
        ``nmpc_vs_ipopt_reference`` and ``kmpc_vs_cvxpy_clarabel``, each with
        ``dx_max_first_steps`` (max |dx difference| over steps 0..first, over
        the three states: m/s, rad/s, m/s), ``dx_max`` (over all steps),
        ``du_max`` (max |dU difference|, N), ``steps`` and ``first_steps``
        (steps compared).

    Raises
    ------
    KeyError
        One of the four runs is missing from ``runs``.
    """
    return {
        "nmpc_vs_ipopt_reference": _difference(runs["nmpc"], runs["peers.ipopt_reference"], first),
        "kmpc_vs_cvxpy_clarabel": _difference(runs["kmpc"], runs["peers.cvxpy_clarabel"], first),
    }


def machine_info() -> dict[str, object]:
    """CPU model (``/proc/cpuinfo``), cores, Python and the versions of the numerical packages.

    Returns
    -------
    dict str -> object
        ``cpu`` (model name, else :func:`platform.processor` or
        :func:`platform.machine`), ``cores`` (:func:`os.cpu_count`),
        ``usable_cores`` (cores this process may run on), ``python``,
        ``system`` and ``versions`` (package -> version, or ``"not
        installed"``, for numpy, scipy, casadi, daqp, cvxpy, clarabel, do-mpc).
    """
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
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "usable_cores": usable,
        "python": platform.python_version(),
        "system": platform.system(),
        "versions": versions,
    }


def _scenario_summary(runs: Sequence[ClosedLoopResult]) -> dict:
    wall = 1e3 * np.concatenate([r.solve_time for r in runs])
    return {
        "median_ms": float(np.median(wall)) if wall.size else None,
        "runs": len(runs),
        "failures": sum(r.solver_failures for r in runs),
        "reference_fallbacks": sum(r.reference_fallbacks for r in runs),
        "terminated_runs": sum(bool(r.terminated) for r in runs),
    }


def run_benchmark(
    cases: Mapping[str, BenchmarkCase],
    mode: str = "quick",
    first: int = 20,
    progress: Callable[[str, int, str], None] | None = None,
) -> BenchmarkResult:
    """Time every case's closed loops, interleaved (see the module docstring).

    Parameters
    ----------
    cases : mapping name -> BenchmarkCase
        Must hold every name of :data:`CASE_NAMES` (as :func:`build_cases` returns).
    mode : str
        Recorded in the result.
    first : int
        Initial window of :func:`agreement` (steps).
    progress : callable(name, repeat, scenario label), optional
        Called before each run.

    Returns
    -------
    BenchmarkResult
        Statistics of the cases of :data:`CASE_NAMES` (ms), the agreement on
        each case's first (nominal) run, per-scenario summaries, the
        per-step times and :func:`machine_info`.

    Raises
    ------
    ValueError
        A case of :data:`CASE_NAMES` is missing, or a case recorded no solve time
        (:meth:`TimingStats.from_runs`).
    """
    missing = [n for n in CASE_NAMES if n not in cases]
    if missing:
        raise ValueError(f"benchmark cases missing: {missing} (expected {list(CASE_NAMES)})")
    for case in cases.values():  # untimed first call, then simulate() resets
        case.controller.solve(np.asarray(case.dx0, dtype=float))
        case.controller.reset()
    runs: dict[str, list[ClosedLoopResult]] = {name: [] for name in cases}
    by_label: dict[str, dict[str, list[ClosedLoopResult]]] = {name: {} for name in cases}
    nominal: dict[str, ClosedLoopResult] = {}
    for rep in range(max(c.repeats for c in cases.values())):
        for j in range(max(len(c.scenarios) for c in cases.values())):
            for name, case in cases.items():
                if rep >= case.repeats or j >= len(case.scenarios):
                    continue
                sc = case.scenarios[j]
                if progress is not None:
                    progress(name, rep, sc.label)
                run = simulate(
                    case.system, case.controller, case.dx0, case.n_steps, plant=sc.plant, disturbance=sc.disturbance
                )
                runs[name].append(run)
                by_label[name].setdefault(sc.label, []).append(run)
                nominal.setdefault(name, run)
    stats = {name: TimingStats.from_runs(name, runs[name], cases[name].paper_ms) for name in CASE_NAMES}
    return BenchmarkResult(
        stats=stats,
        agreement=agreement(nominal, first),
        mode=mode,
        steps=int(cases["nmpc"].n_steps),
        repeats={name: cases[name].repeats for name in CASE_NAMES},
        machine=machine_info(),
        by_scenario={n: {label: _scenario_summary(rs) for label, rs in by_label[n].items()} for n in CASE_NAMES},
        wall_ms={n: 1e3 * np.concatenate([r.solve_time for r in runs[n]]) for n in CASE_NAMES},
        solver_ms={n: 1e3 * np.concatenate([r.solver_time for r in runs[n]]) for n in CASE_NAMES},
    )


def format_table(result: BenchmarkResult | Mapping) -> str:
    """Readable table of a result (or of its :meth:`~BenchmarkResult.as_dict` form): per case the median,
    95th percentile and mean wall time, the solver's own median (ms), failures, reference fallbacks, the
    paper's time (ms) and the ratio of the medians to the fast path (or, for ``nmpc``, to ``kmpc``).

    Parameters
    ----------
    result : BenchmarkResult or mapping
        A result of :func:`run_benchmark`, or its :meth:`~BenchmarkResult.as_dict` form (e.g. read back from JSON).

    Returns
    -------
    str
        The table, followed by the nmpc / kmpc ratios against the paper's,
        the median targets, the failures and fallbacks by scenario (cases
        with more than one scenario), the agreement and the machine; lines
        separated by newlines.

    Raises
    ------
    KeyError
        The mapping lacks an entry of the :meth:`~BenchmarkResult.as_dict` form.
    """
    d = result.as_dict() if isinstance(result, BenchmarkResult) else result
    peer_of = {a: (k, b) for k, (a, b) in RATIOS.items() if b in ("nmpc", "kmpc")}
    head = (
        f"{'case':25} {'median':>8} {'p95':>8} {'mean':>8} {'solver':>8} {'fail':>4} {'fallb':>5} {'paper':>6}  ratio"
    )
    title = (
        f"drift.bench ({d['mode']} mode, {d['steps']} steps per run): wall time per step in ms, "
        "solver = the solver's own median"
    )
    lines = [title, head, "-" * len(head)]
    for name in CASE_NAMES:
        s = d["peers"][name.removeprefix("peers.")] if name.startswith("peers.") else d[name]
        ratio = f"{d['ratios'][peer_of[name][0]]:.1f}x {peer_of[name][1]}" if name in peer_of else "-"
        lines.append(
            f"{name:25} {s['median_ms']:8.4f} {s['p95_ms']:8.4f} {s['mean_ms']:8.4f} "
            f"{s['solver_median_ms']:8.4f} {s['failures']:4d} {s['reference_fallbacks']:5d} "
            f"{s['paper_ms']:6.1f}  {ratio}"
        )
    r, a, m, t = d["ratios"], d["agreement"], d["machine"], d["targets"]
    met = {k: "met" if t[f"{k}_met"] else "not met" for k in TARGETS_MS}
    lines += [
        "",
        (
            f"nmpc / kmpc: {r['nmpc_over_kmpc']:.1f} (medians), {r['nmpc_over_kmpc_mean']:.1f} (means); "
            f"paper 512 / 4.5 = {r['paper_nmpc_over_kmpc']:.1f}"
        ),
        (
            f"median targets: nmpc <= {TARGETS_MS['nmpc']} ms {met['nmpc']}, "
            f"kmpc <= {TARGETS_MS['kmpc']} ms {met['kmpc']}"
        ),
    ]
    for name in CASE_NAMES:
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
