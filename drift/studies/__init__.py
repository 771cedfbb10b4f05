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
:mod:`~drift.studies.robustness`
    Sweep sizes, case tables, rates and regions of attraction (Section 4 and beyond).
:mod:`~drift.studies.sweep`
    Closed-loop sweeps, in parallel and cached.
"""

from .dmdc_seeds import seed_study
from .feasibility import (
    FeasibilityResult,
    feasibility_record,
    feasibility_scan,
    min_feasible_horizon,
    reachable_terminal_value,
)
from .formulations import TIGHT_TOLERANCES, FormulationComparison, compare_formulations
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
    rates_on_grid,
    roa_codes,
    roa_grid,
    sweep_sizes,
    sweep_summary,
    uncertainty_sweep_cases,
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
    "rates_on_grid",
    "roa_codes",
    "roa_grid",
    "sweep_sizes",
    "sweep_summary",
    "uncertainty_sweep_cases",
    "disturbance_rejected",
    "diverged",
    "input_violation",
    "left_state_set",
    "run_summary",
    "run_verdict",
    "terminal_region_entry",
    "threshold_verdict",
]
