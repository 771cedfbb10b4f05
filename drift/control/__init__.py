"""Control, Section 3.1: the controller interface, terminal ingredients, the NMPC of Problem 1 and its solvers.

Modules
-------
:mod:`~drift.control.base`
    :class:`ControlResult`, the :class:`Controller` interface, static feedbacks, the kN input unit.
:mod:`~drift.control.validation`
    Argument checks shared by the controllers.
:mod:`~drift.control.terminal`
    LQR terminal gain and penalty (21)-(23), closed-form levels of Omega (38).
:mod:`~drift.control.terminal_region`
    The decrease condition on Omega (24) and the level alpha.
:mod:`~drift.control.nmpc`
    :class:`NMPC`: Problem 1 (18)-(19) with CasADi and IPOPT (:class:`IpoptSettings`).
:mod:`~drift.control.sqp`
    :class:`SQPNMPC`: the real-time path of Problem 1 (:class:`SQPSettings`).
:mod:`~drift.control.sqp_functions`
    The CasADi functions of one SQP iteration.
:mod:`~drift.control.daqp_solver`
    DAQP, the dense QP solver of both real-time paths.
:mod:`~drift.control.codegen`
    Compiled CasADi functions called through ctypes.
"""

from .base import INPUT_UNIT, Controller, ControlResult, LinearFeedback, ZeroController
from .codegen import DEFAULT_FLAGS, CompiledFunction, NumericFunction, codegen_dir, compile_function
from .daqp_solver import DAQP_EXITFLAGS, DAQP_INF, DAQP_OPTIMAL, DenseQPSolution, daqp_status, solve_dense_qp
from .nmpc import NMPC, IpoptSettings
from .sqp import PROBLEM1_SOLVERS, SQPNMPC, Problem1Solver, SQPOutcome, SQPSettings, problem1_controller
from .sqp_functions import MERIT_TERMS, MeritTerms, cholesky_sx, problem_functions
from .terminal import TerminalIngredients, alpha_input_set, alpha_state_set, half_widths, lqr_terminal
from .terminal_region import (
    AlphaCertificate,
    ConditionCheck,
    DecreaseCheck,
    certify_alpha,
    check_alpha,
    decrease_margin,
    sample_ellipsoid,
    worst_decrease,
)
from .validation import deviation_vector, finite_tuple, require_horizon, require_matrix, require_spd

__all__ = [
    "INPUT_UNIT",
    "ControlResult",
    "Controller",
    "LinearFeedback",
    "ZeroController",
    "DEFAULT_FLAGS",
    "CompiledFunction",
    "NumericFunction",
    "codegen_dir",
    "compile_function",
    "DAQP_EXITFLAGS",
    "DAQP_INF",
    "DAQP_OPTIMAL",
    "DenseQPSolution",
    "daqp_status",
    "solve_dense_qp",
    "NMPC",
    "IpoptSettings",
    "PROBLEM1_SOLVERS",
    "SQPNMPC",
    "Problem1Solver",
    "SQPOutcome",
    "SQPSettings",
    "problem1_controller",
    "MERIT_TERMS",
    "MeritTerms",
    "cholesky_sx",
    "problem_functions",
    "TerminalIngredients",
    "alpha_input_set",
    "alpha_state_set",
    "half_widths",
    "lqr_terminal",
    "AlphaCertificate",
    "ConditionCheck",
    "DecreaseCheck",
    "certify_alpha",
    "check_alpha",
    "decrease_margin",
    "sample_ellipsoid",
    "worst_decrease",
    "deviation_vector",
    "finite_tuple",
    "require_horizon",
    "require_matrix",
    "require_spd",
]
