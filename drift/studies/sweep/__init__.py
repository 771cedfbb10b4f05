"""Closed-loop sweeps over plant uncertainty, initial states and disturbances (Section 4), parallel and cached: the
controller a :class:`drift.scenarios.ControllerSpec` names, on many :class:`RunCase` s, judged by a
:class:`SuccessCriterion`.
"""

from .cases import RunCase, paper_cases, roa_cases
from .parallel import SweepResult, run_sweep
from .runs import RunResult, SuccessCriterion, build_controller, nominal_system, run_case
from .sampling import monte_carlo_cases, random_cases

__all__ = [
    "RunCase",
    "paper_cases",
    "roa_cases",
    "random_cases",
    "monte_carlo_cases",
    "SuccessCriterion",
    "RunResult",
    "run_case",
    "build_controller",
    "nominal_system",
    "SweepResult",
    "run_sweep",
]
