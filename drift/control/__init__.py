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
    The decrease condition on Omega (24) on samples, and the sampled level alpha (:func:`estimate_alpha`).
:mod:`~drift.control.certificate`
    A computer-assisted proof of the conditions of Omega (24) (:func:`prove_decrease`, :func:`certify_alpha`).
:mod:`~drift.control.decrease_bounds`
    The function m of the decrease condition in ball arithmetic and its bounds on boxes.
:mod:`~drift.control.arb_function`
    :class:`ArbFunction`: CasADi SX functions evaluated in arb ball arithmetic (python-flint).
:mod:`~drift.control.nmpc`
    :class:`NMPC`: Problem 1 (18)-(19) with CasADi and IPOPT, hard or soft constraints, a steady-state target.
:mod:`~drift.control.nmpc_nlp`
    The NLP of Problem 1 as IPOPT sees it (:func:`problem1_nlp`), its IPOPT with compiled derivatives
    (:func:`compiled_derivatives`, shared in a process by the NLP's content key :func:`nlp_key`), and in stage
    order (:func:`stage_order`).
:mod:`~drift.control.ipopt_settings`
    IPOPT's options (:class:`IpoptSettings`) and its "acceptable" status.
:mod:`~drift.control.soft_constraints`
    Soft state and terminal constraints: relative units, slacks, multipliers.
:mod:`~drift.control.offset_free`
    Offset-free MPC: disturbance observer, steady-state target, :class:`OffsetFreeMPC` around any MPC.
:mod:`~drift.control.sqp`
    :class:`SQPNMPC`: the real-time path of Problem 1 (:class:`SQPSettings`).
:mod:`~drift.control.rti`
    :class:`RTINMPC`: its real-time iteration (one QP per sample; advanced-step or shift preparation).
:mod:`~drift.control.sqp_functions`
    The CasADi functions of one SQP iteration.
:mod:`~drift.control.sqp_slack_qp`
    The SQP's condensed QP with slack variables (:class:`SlackQP`).
:mod:`~drift.control.daqp_solver`
    DAQP, the dense QP solver of both real-time paths.
:mod:`~drift.control.codegen`
    Compiled CasADi functions called through ctypes.
"""

from .arb_function import (
    SUPPORTED_OPERATIONS,
    ArbEvaluation,
    ArbFunction,
    UnsupportedOperation,
    import_flint,
    lower_double,
    upper_double,
)
from .base import (
    CONSTRAINT_MODES,
    INPUT_UNIT,
    SLACK_TOL,
    ConstraintMode,
    Controller,
    ControlResult,
    LinearFeedback,
    SoftPenalty,
    Target,
    ZeroController,
)
from .certificate import (
    CERTIFICATE_METHOD,
    PROOF_METHOD,
    AlphaCertificate,
    CertificateSettings,
    DecreaseProof,
    certify_alpha,
    prove_alpha,
    prove_decrease,
    proved_set_levels,
)
from .codegen import DEFAULT_FLAGS, CompiledFunction, NumericFunction, codegen_dir, compile_function
from .daqp_solver import (
    DAQP_EXITFLAGS,
    DAQP_INF,
    DAQP_INFEASIBLE,
    DAQP_OPTIMAL,
    DAQP_RESCALED_FLAGS,
    DenseQPSolution,
    InfeasibilityCertificate,
    InfeasibilityCheck,
    daqp_status,
    solve_dense_qp,
)
from .decrease_bounds import DecreaseFunctions, origin_cube, taylor_box_bound
from .ipopt_settings import IPOPT_ACCEPTABLE, IpoptSettings
from .nmpc import NMPC, require_target
from .nmpc_nlp import (
    DERIVATIVE_FLAGS,
    NLP_INPUT_SCALE,
    NLP_STATE_SCALE,
    Problem1NLP,
    StageOrder,
    compiled_derivatives,
    count_solve,
    nlp_key,
    problem1_nlp,
    stage_order,
)
from .offset_free import (
    DRIFT_TRACKED,
    TARGET_FLAGS,
    TRACKABLE_OUTPUTS,
    Detectability,
    DisturbanceObserver,
    ObserverEstimate,
    ObserverGain,
    ObserverTuning,
    OffsetFreeHistory,
    OffsetFreeMPC,
    Prediction,
    SteadyStateTarget,
    TargetController,
    TargetMargin,
    TargetSettings,
    TargetSolution,
    TightenedAlpha,
    augmented_model,
    design_observer_gain,
    detectability,
    require_tracked,
    tightened_alpha,
    tightened_boxes,
    tracked_outputs,
)
from .rti import RTI_PREPARATIONS, RTINMPC, RTIPreparation
from .soft_constraints import box_centre_width, box_slacks, relative_box_multipliers, require_constraints
from .sqp import (
    CAP_POLICIES,
    CAP_STATUS,
    CONVEXIFICATIONS,
    PROBLEM1_SOLVERS,
    SQPNMPC,
    Problem1Solver,
    SQPOutcome,
    SQPSettings,
    convexify_saturated,
    problem1_controller,
)
from .sqp_functions import MERIT_TERMS, SX_OPTIONS, MeritTerms, cholesky_sx, problem_functions
from .sqp_slack_qp import SlackQP
from .terminal import (
    Controllability,
    TerminalIngredients,
    alpha_input_set,
    alpha_state_set,
    controllability,
    half_widths,
    lqr_terminal,
)
from .terminal_region import (
    AlphaEstimate,
    ConditionCheck,
    DecreaseCheck,
    check_alpha,
    decrease_margin,
    estimate_alpha,
    sample_ellipsoid,
    worst_decrease,
)
from .validation import deviation_vector, finite_tuple, require_horizon, require_matrix, require_spd

__all__ = [
    "SUPPORTED_OPERATIONS",
    "ArbEvaluation",
    "ArbFunction",
    "UnsupportedOperation",
    "import_flint",
    "lower_double",
    "upper_double",
    "PROOF_METHOD",
    "CERTIFICATE_METHOD",
    "AlphaCertificate",
    "CertificateSettings",
    "DecreaseProof",
    "certify_alpha",
    "prove_alpha",
    "prove_decrease",
    "proved_set_levels",
    "DecreaseFunctions",
    "origin_cube",
    "taylor_box_bound",
    "INPUT_UNIT",
    "CONSTRAINT_MODES",
    "ConstraintMode",
    "SLACK_TOL",
    "SoftPenalty",
    "Target",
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
    "DAQP_INFEASIBLE",
    "DAQP_RESCALED_FLAGS",
    "DenseQPSolution",
    "InfeasibilityCertificate",
    "InfeasibilityCheck",
    "daqp_status",
    "solve_dense_qp",
    "IPOPT_ACCEPTABLE",
    "NMPC",
    "IpoptSettings",
    "require_target",
    "DERIVATIVE_FLAGS",
    "NLP_INPUT_SCALE",
    "NLP_STATE_SCALE",
    "Problem1NLP",
    "StageOrder",
    "compiled_derivatives",
    "count_solve",
    "nlp_key",
    "problem1_nlp",
    "stage_order",
    "box_centre_width",
    "box_slacks",
    "relative_box_multipliers",
    "require_constraints",
    "SlackQP",
    "DRIFT_TRACKED",
    "TARGET_FLAGS",
    "TRACKABLE_OUTPUTS",
    "Detectability",
    "DisturbanceObserver",
    "ObserverEstimate",
    "ObserverGain",
    "ObserverTuning",
    "OffsetFreeHistory",
    "OffsetFreeMPC",
    "Prediction",
    "SteadyStateTarget",
    "TargetController",
    "TargetMargin",
    "TargetSettings",
    "TargetSolution",
    "TightenedAlpha",
    "augmented_model",
    "design_observer_gain",
    "detectability",
    "require_tracked",
    "tightened_alpha",
    "tightened_boxes",
    "tracked_outputs",
    "PROBLEM1_SOLVERS",
    "SQPNMPC",
    "CAP_POLICIES",
    "CAP_STATUS",
    "CONVEXIFICATIONS",
    "convexify_saturated",
    "RTINMPC",
    "RTIPreparation",
    "RTI_PREPARATIONS",
    "Problem1Solver",
    "SQPOutcome",
    "SQPSettings",
    "problem1_controller",
    "MERIT_TERMS",
    "SX_OPTIONS",
    "MeritTerms",
    "cholesky_sx",
    "problem_functions",
    "Controllability",
    "controllability",
    "TerminalIngredients",
    "alpha_input_set",
    "alpha_state_set",
    "half_widths",
    "lqr_terminal",
    "AlphaEstimate",
    "ConditionCheck",
    "DecreaseCheck",
    "check_alpha",
    "decrease_margin",
    "estimate_alpha",
    "sample_ellipsoid",
    "worst_decrease",
    "deviation_vector",
    "finite_tuple",
    "require_horizon",
    "require_matrix",
    "require_spd",
]
