"""The Koopman path, Section 3.2: DMDc model (26)-(32), terminal set (C3)-(C5), Problems 2 and 3 (33)-(35).

Modules
-------
:mod:`~drift.koopman.dmdc`
    Snapshot data (27), the DMDc fit (28)-(32) and its validation (42).
:mod:`~drift.koopman.terminal_set`
    Polytopes and the maximal admissible set X_f.
:mod:`~drift.koopman.prediction`
    The stacked prediction of (26), with an additive disturbance.
:mod:`~drift.koopman.condensed`
    :class:`CondensedQP`, the data of Problem 3 (35), affine in dx and a steady-state target.
:mod:`~drift.koopman.qp`
    The condensed QP (35) and its form for DAQP.
:mod:`~drift.koopman.soft`
    Soft state and terminal constraints: slacks, the exact l1 penalty, its calibration.
:mod:`~drift.koopman.problem2`
    Problem 2 in cvxpy (DPP), hard or soft, with or without a target.
:mod:`~drift.koopman.problem3`
    Problem 3 with Clarabel; the result of a solve.
:mod:`~drift.koopman.mpc`
    :class:`KoopmanMPC`: Problem 2 in cvxpy, or Problem 3 with Clarabel.
:mod:`~drift.koopman.daqp_mpc`
    :class:`DaqpKoopmanMPC`: the real-time path, Problem 3 with DAQP.
:mod:`~drift.koopman.offset_free`
    Offset-free Koopman-MPC: observer and steady-state target on the DMDc model.
:mod:`~drift.koopman.design`
    From data to controller: :func:`design_koopman_mpc`, :class:`KoopmanDesign`; X_f for moving targets.
"""

from .condensed import CondensedQP, target_vector
from .daqp_mpc import DaqpKoopmanMPC
from .design import KoopmanDesign, design_koopman_mpc, shrunk_box, tightened_terminal_set
from .dmdc import (
    INPUT_MODES,
    DMDcModel,
    InputMode,
    SnapshotData,
    ValidationResult,
    fit_dmdc,
    fit_dmdc_ranks,
    generate_snapshots,
    rmse_percent,
    true_trajectory,
    validate,
    validate_trajectory,
)
from .mpc import KOOPMAN_SOLVERS, KoopmanMPC, KoopmanSolver
from .offset_free import koopman_offset_free
from .prediction import StackedPrediction, stacked_prediction
from .problem2 import Problem2
from .problem3 import ClarabelProblem3, QPSolve, clarabel_settings
from .qp import DaqpQP, condensed_qp, daqp_form
from .soft import (
    SLACK_REGULARIZATION,
    calibrate_penalty,
    check_constraints,
    largest_multipliers,
    largest_slack,
    soften,
)
from .terminal_set import Polytope, TerminalSetCheck, box_polytope, check_terminal_set, maximal_admissible_set

__all__ = [
    "DaqpKoopmanMPC",
    "KoopmanDesign",
    "design_koopman_mpc",
    "shrunk_box",
    "tightened_terminal_set",
    "INPUT_MODES",
    "DMDcModel",
    "InputMode",
    "SnapshotData",
    "ValidationResult",
    "fit_dmdc",
    "fit_dmdc_ranks",
    "generate_snapshots",
    "rmse_percent",
    "true_trajectory",
    "validate",
    "validate_trajectory",
    "KOOPMAN_SOLVERS",
    "KoopmanMPC",
    "KoopmanSolver",
    "koopman_offset_free",
    "QPSolve",
    "clarabel_settings",
    "CondensedQP",
    "target_vector",
    "DaqpQP",
    "condensed_qp",
    "daqp_form",
    "StackedPrediction",
    "stacked_prediction",
    "Problem2",
    "ClarabelProblem3",
    "SLACK_REGULARIZATION",
    "calibrate_penalty",
    "check_constraints",
    "largest_multipliers",
    "largest_slack",
    "soften",
    "Polytope",
    "TerminalSetCheck",
    "box_polytope",
    "check_terminal_set",
    "maximal_admissible_set",
]
