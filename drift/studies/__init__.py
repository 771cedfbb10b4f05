"""Studies of the paper's claims: verdicts, feasibility, the readings of open details, robustness, sweeps.

Modules
-------
:mod:`~drift.studies.verdicts`
    Converged, diverged, constraints and terminal-region verdicts of a closed loop, each defined once.
:mod:`~drift.studies.feasibility`
    Feasibility of Problem 1 from an initial state against the horizon.
:mod:`~drift.studies.readings`
    The readings of the rear friction circle (4c), scored against the paper.
:mod:`~drift.studies.formulations`
    Problem 2 against Problem 3 of the Koopman-MPC.
:mod:`~drift.studies.dmdc_seeds`
    The DMDc validation RMSE over many random data sets.
:mod:`~drift.studies.dependable`
    The dependable variants of the controllers on one scenario and on the paper's six cases.
:mod:`~drift.studies.rates`
    Outcome rates with 95 % Wilson score intervals, overall and in bins.
:mod:`~drift.studies.robustness`
    Sweep sizes, case tables, rates and regions of attraction (Section 4 and beyond).
:mod:`~drift.studies.sweep`
    Closed-loop sweeps, in parallel and cached.
"""

from .dependable import (
    CONTROLLERS,
    DEPENDABLE_CASES,
    SETTLE_WINDOW,
    ScenarioRun,
    case_arguments,
    dependable_record,
    run_scenario,
    scenario_controller,
    scenario_system,
    settled_errors,
)
from .dmdc_seeds import seed_study
from .feasibility import (
    FeasibilityResult,
    feasibility_record,
    feasibility_scan,
    min_feasible_horizon,
    reachable_terminal_value,
)
from .formulations import TIGHT_TOLERANCES, FormulationComparison, compare_formulations
from .rates import Z_95, Rate, binned_rates, wilson_interval
from .readings import (
    DISCRETIZATION_FAMILY,
    DISCRETIZATION_RULE,
    DMDC_FAMILY,
    DMDC_RULE,
    DMDC_TRUNCATIONS,
    FAMILIES,
    FIG2_STEERING_DEG,
    REAR_LIMIT_FAMILY,
    REAR_LIMIT_RULE,
    REFERENCE_STEERING,
    FamilyScore,
    NumberScore,
    Reading,
    ReadingFamily,
    ReadingScore,
    ReadingSettings,
    best_reading,
    count_claim_holds,
    discretization_numbers,
    dmdc_numbers,
    equilibrium_counts,
    paper_references,
    printed_value,
    readings_record,
    reference_record,
    relative_error,
    relative_errors,
    score_discretizations,
    score_dmdc,
    score_families,
    score_family,
    score_reading,
    score_rear_limits,
)
from .robustness import (
    ROA_CONVERGED,
    ROA_FAILED,
    ROA_SUCCESS,
    SweepSizes,
    case_summaries,
    claim_holds,
    monte_carlo_sweep_cases,
    roa_codes,
    roa_grid,
    sweep_sizes,
    sweep_summary,
)
from .verdicts import (
    disturbance_rejected,
    diverged,
    input_violation,
    left_state_set,
    run_summary,
    run_verdict,
    terminal_region_entry,
    threshold_verdict,
)

__all__ = [
    "CONTROLLERS",
    "DEPENDABLE_CASES",
    "SETTLE_WINDOW",
    "ScenarioRun",
    "case_arguments",
    "dependable_record",
    "run_scenario",
    "scenario_controller",
    "scenario_system",
    "settled_errors",
    "Z_95",
    "Rate",
    "binned_rates",
    "wilson_interval",
    "seed_study",
    "FeasibilityResult",
    "feasibility_record",
    "feasibility_scan",
    "min_feasible_horizon",
    "reachable_terminal_value",
    "TIGHT_TOLERANCES",
    "FormulationComparison",
    "compare_formulations",
    "DISCRETIZATION_FAMILY",
    "DISCRETIZATION_RULE",
    "DMDC_FAMILY",
    "DMDC_RULE",
    "DMDC_TRUNCATIONS",
    "FAMILIES",
    "FIG2_STEERING_DEG",
    "REAR_LIMIT_FAMILY",
    "REAR_LIMIT_RULE",
    "REFERENCE_STEERING",
    "FamilyScore",
    "NumberScore",
    "Reading",
    "ReadingFamily",
    "ReadingScore",
    "ReadingSettings",
    "best_reading",
    "count_claim_holds",
    "discretization_numbers",
    "dmdc_numbers",
    "equilibrium_counts",
    "paper_references",
    "printed_value",
    "readings_record",
    "reference_record",
    "relative_error",
    "relative_errors",
    "score_discretizations",
    "score_dmdc",
    "score_families",
    "score_family",
    "score_reading",
    "score_rear_limits",
    "ROA_CONVERGED",
    "ROA_FAILED",
    "ROA_SUCCESS",
    "SweepSizes",
    "case_summaries",
    "claim_holds",
    "roa_codes",
    "roa_grid",
    "sweep_sizes",
    "sweep_summary",
    "monte_carlo_sweep_cases",
    "disturbance_rejected",
    "diverged",
    "input_violation",
    "left_state_set",
    "run_summary",
    "run_verdict",
    "terminal_region_entry",
    "threshold_verdict",
]
