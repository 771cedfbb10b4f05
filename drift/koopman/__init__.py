"""The Koopman path, Section 3.2: DMDc model (26)-(32), terminal set (C3)-(C5), Problems 2 and 3 (33)-(35).

Modules
-------
:mod:`~drift.koopman.dmdc`
    Snapshot data (27), the DMDc fit (28)-(32) and its validation (42).
:mod:`~drift.koopman.terminal_set`
    Polytopes and the maximal admissible set X_f.
:mod:`~drift.koopman.qp`
    The condensed QP (35) and its form for DAQP.
:mod:`~drift.koopman.mpc`
    :class:`KoopmanMPC`: Problem 2 in cvxpy, or Problem 3 with Clarabel.
:mod:`~drift.koopman.daqp_mpc`
    :class:`DaqpKoopmanMPC`: the real-time path, Problem 3 with DAQP.
:mod:`~drift.koopman.design`
    From data to controller: :func:`design_koopman_mpc`, :class:`KoopmanDesign`.
"""

from .daqp_mpc import DaqpKoopmanMPC
from .design import KoopmanDesign, design_koopman_mpc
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
from .mpc import KOOPMAN_SOLVERS, KoopmanMPC, KoopmanSolver, QPSolve, clarabel_settings
from .qp import CondensedQP, DaqpQP, condensed_qp, daqp_form
from .terminal_set import Polytope, TerminalSetCheck, box_polytope, check_terminal_set, maximal_admissible_set

__all__ = [
    "DaqpKoopmanMPC",
    "KoopmanDesign",
    "design_koopman_mpc",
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
    "QPSolve",
    "clarabel_settings",
    "CondensedQP",
    "DaqpQP",
    "condensed_qp",
    "daqp_form",
    "Polytope",
    "TerminalSetCheck",
    "box_polytope",
    "check_terminal_set",
    "maximal_admissible_set",
]
