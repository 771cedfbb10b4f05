"""Ratios of the benchmark's solve times (:class:`Ratio`): two paths of one problem (:data:`RATIOS`), or, as the paper
compares them, the NMPC over the Koopman-MPC, each on its own problem (:data:`CONTROLLER_RATIOS`); each over the steps
both cases timed (:meth:`drift.bench.timing.BenchmarkResult.matched_times`), naming them.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from .cases import Problem, problem_label

__all__ = ["RATIOS", "CONTROLLER_RATIOS", "STATISTICS", "Ratio", "ratio_text"]

RATIOS = {
    "do_mpc_over_nmpc_hard": ("peers.do_mpc", "nmpc_hard"),
    "ipopt_reference_over_nmpc": ("peers.ipopt_reference", "nmpc"),
    "ipopt_reference_over_nmpc_rti": ("peers.ipopt_reference", "nmpc_rti"),
    "cvxpy_clarabel_over_kmpc": ("peers.cvxpy_clarabel", "kmpc"),
    "clarabel_problem3_over_kmpc": ("peers.clarabel_problem3", "kmpc"),
}
"""Ratio name -> (numerator case, denominator case) of the median wall times over the steps both timed, two paths of
one problem (:meth:`~drift.bench.cases.Problem.same_as`; the pair is not computed when its problems differ)."""

CONTROLLER_RATIOS = {
    "nmpc_over_kmpc": ("nmpc", "kmpc", "median"),
    "nmpc_over_kmpc_mean": ("nmpc", "kmpc", "mean"),
    "ipopt_reference_over_cvxpy_clarabel": ("peers.ipopt_reference", "peers.cvxpy_clarabel", "median"),
    "ipopt_reference_over_cvxpy_clarabel_mean": ("peers.ipopt_reference", "peers.cvxpy_clarabel", "mean"),
}
"""Ratio name -> (numerator, denominator, statistic) of the paper's comparison of its two controllers, the NMPC over the
Koopman-MPC, each on its own problem and loop, over the steps both timed; ``"mean"`` is the paper's "average
computation time"."""

STATISTICS: dict[str, Callable[[np.ndarray], float]] = {"median": np.median, "mean": np.mean}
"""The statistics a ratio compares, by name."""


@dataclass(frozen=True)
class Ratio:
    """The ratio of two cases' wall times per step, with what it compares."""

    value: float | None
    """The numerator's statistic over the denominator's; None where they share no timed step, or the numerator
    solved none of its steps."""
    numerator: str
    """Case name."""
    denominator: str
    """Case name."""
    statistic: str
    """``"median"`` or ``"mean"`` of the wall times."""
    problems: tuple[Problem, Problem]
    """What the numerator and the denominator solve."""
    steps: Mapping[str, int] = field(default_factory=dict)
    """Scenario label -> the leading steps of each run compared, the same for both cases
    (:meth:`drift.bench.timing.BenchmarkResult.matched_times`)."""
    runs: Mapping[str, int] = field(default_factory=dict)
    """Case name -> its runs compared."""

    @property
    def problem(self) -> dict | None:
        """The problem both cases solve (:meth:`~drift.bench.cases.Problem.as_dict`; ``"problem"`` is the program
        when one is Problem 2 and the other Problem 3), None when they solve different problems."""
        a, b = self.problems
        if not a.same_as(b):
            return None
        return {**b.as_dict(), "problem": b.name if a.name == b.name else b.program}

    def as_dict(self) -> dict:
        """JSON form: ``value``, ``numerator``, ``denominator``, ``statistic``, ``steps``, ``runs``, and ``problem``
        (the common one) or ``problems`` (case name -> its problem)."""
        out: dict = {
            "value": self.value,
            "numerator": self.numerator,
            "denominator": self.denominator,
            "statistic": self.statistic,
            "steps": dict(self.steps),
            "runs": dict(self.runs),
        }
        common = self.problem
        if common is not None:
            out["problem"] = common
        else:
            out["problems"] = {self.numerator: self.problems[0].as_dict(), self.denominator: self.problems[1].as_dict()}
        return out


def ratio_text(ratio: Mapping) -> str:
    """A ratio's JSON form (:meth:`Ratio.as_dict`) in words: value, cases, problem(s) and the steps compared; KeyError
    if a field is missing.

    Parameters
    ----------
    ratio : mapping
    """
    value = "--" if ratio["value"] is None else f"{ratio['value']:.1f}"
    num, den = ratio["numerator"], ratio["denominator"]
    if "problem" in ratio:
        problem = problem_label(ratio["problem"])
    else:
        problem = " / ".join(problem_label(ratio["problems"][n]) for n in (num, den))
    steps = ", ".join(f"{label} first {n}" for label, n in ratio["steps"].items()) or "no common step"
    runs = ratio["runs"]
    return (
        f"{value} = {num} / {den} ({ratio['statistic']}s; {problem}; steps per run: {steps}; runs "
        f"{runs.get(num, 0)} and {runs.get(den, 0)})"
    )
