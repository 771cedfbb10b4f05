"""Solve-time benchmark: NMPC (Problem 1) against Koopman-MPC (Problems 2 and 3).

The paper reports average computation times of 512 ms for the NMPC and
4.5 ms for the Koopman-MPC (MATLAB R2015b, Intel i7-10700).  Absolute times
depend on hardware, solver and language, so this benchmark measures every
controller in the same process, on its own closed loop of the paper, with the
runs interleaved (case A, case B, case A, ...) so that a change of machine
load hits all of them alike; it reports each mean solve time as a ratio to a
peer measured in the same run.  Nothing here is asserted in a test.
"""

from __future__ import annotations

import os
import platform
from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

import numpy as np

from .simulation import Controller, simulate
from .transformed import TransformedSystem

__all__ = ["TimingStats", "BenchmarkCase", "BenchmarkResult", "run_benchmark", "machine_info"]


@dataclass(frozen=True)
class TimingStats:
    """Solve-time statistics of one controller (ms), over all repeats."""

    name: str
    n_solves: int
    mean_ms: float
    median_ms: float
    p90_ms: float
    max_ms: float
    failures: int

    @classmethod
    def from_times(cls, name: str, times_s: np.ndarray, failures: int) -> "TimingStats":
        """Statistics of wall-clock solve times ``times_s`` (s)."""
        t = 1e3 * np.asarray(times_s, dtype=float)
        if t.size == 0:
            raise ValueError(f"no solve times recorded for {name!r}")
        return cls(name, int(t.size), float(t.mean()), float(np.median(t)), float(np.percentile(t, 90)),
                   float(t.max()), int(failures))


@dataclass(frozen=True)
class BenchmarkCase:
    """One controller on its closed loop.

    Attributes
    ----------
    system : TransformedSystem
        Plant and reference of the run.
    controller : Controller
        Built once, outside the timing; :func:`drift.simulation.simulate`
        resets it before every repeat.
    dx0 : sequence of 3 floats
        Initial deviation (m/s, rad/s, m/s).
    n_steps : int
        Closed-loop steps per repeat.
    """

    system: TransformedSystem
    controller: Controller
    dx0: Sequence[float]
    n_steps: int


@dataclass(frozen=True)
class BenchmarkResult:
    """Timing of every case, with ratios to ``baseline``."""

    stats: Mapping[str, TimingStats]
    baseline: str
    repeats: int
    machine: Mapping[str, str] = field(default_factory=dict)

    def ratio(self, name: str) -> float:
        """Mean solve time of ``name`` divided by that of the baseline (-)."""
        return self.stats[name].mean_ms / self.stats[self.baseline].mean_ms

    def as_dict(self) -> dict:
        """JSON-ready summary."""
        return {
            "baseline": self.baseline,
            "repeats": self.repeats,
            "machine": dict(self.machine),
            "cases": {
                name: {**s.__dict__, "ratio_to_baseline": self.ratio(name)} for name, s in self.stats.items()
            },
        }


def machine_info() -> dict[str, str]:
    """Processor, core count and Python version of this machine (for the report)."""
    return {
        "processor": platform.processor() or platform.machine(),
        "cpu_count": str(os.cpu_count()),
        "python": platform.python_version(),
        "system": platform.system(),
    }


def run_benchmark(cases: Mapping[str, BenchmarkCase], baseline: str, repeats: int = 3,
                  progress: Callable[[str, int], None] | None = None) -> BenchmarkResult:
    """Time every case's closed loop ``repeats`` times, interleaved.

    Parameters
    ----------
    cases : mapping name -> BenchmarkCase
    baseline : str
        Name of the peer that ratios refer to.
    repeats : int
        Closed-loop repeats per case (>= 1).
    progress : callable(name, repeat), optional
        Called before each run.

    Raises
    ------
    ValueError
        Unknown baseline, repeats < 1, or a run that ends early (a timing of a
        run that left its domain would not be comparable).
    """
    if baseline not in cases:
        raise ValueError(f"baseline {baseline!r} is not one of the cases {sorted(cases)}")
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    times: dict[str, list[np.ndarray]] = {name: [] for name in cases}
    failures = dict.fromkeys(cases, 0)
    for rep in range(repeats):
        for name, case in cases.items():
            if progress is not None:
                progress(name, rep)
            run = simulate(case.system, case.controller, case.dx0, case.n_steps)
            if run.terminated:
                raise ValueError(f"benchmark case {name!r} ended early: {run.terminated}")
            times[name].append(run.solve_time)
            failures[name] += run.solver_failures
    stats = {name: TimingStats.from_times(name, np.concatenate(t), failures[name]) for name, t in times.items()}
    return BenchmarkResult(stats, baseline, repeats, machine_info())
