"""The paper's simulation settings (Section 4), from which equilibria, gains and sets are computed, and the
controllers built from them. ``system`` is a transformed system (15). Problem 1's ``solver`` is one of ("ipopt",
"sqp", "rti"), default "sqp" (IPOPT its reference and fallback); that of Problems 2-3 one of ("cvxpy", "clarabel",
"daqp"), default "daqp" (Clarabel its reference and fallback). The paper's alpha is used only for its reference (36)
(:func:`is_paper_reference`); an NMPC for another system gets its own level (:func:`default_alpha`).
"""

from __future__ import annotations

import warnings
from functools import lru_cache
from typing import Any

import numpy as np

from ..control.nmpc import NMPC, IpoptSettings
from ..control.terminal import TerminalIngredients, lqr_terminal
from ..koopman.daqp_mpc import DaqpKoopmanMPC
from ..koopman.design import KoopmanDesign, design_koopman_mpc
from ..koopman.dmdc import InputMode, SnapshotData, generate_snapshots
from ..koopman.mpc import KoopmanMPC, KoopmanSolver
from ..proof.models import prediction_system
from ..proof.sampled import estimate_alpha
from ..realtime.problem1 import Problem1Solver, problem1_controller
from ..realtime.rti import RTINMPC, RTIPreparation
from ..realtime.sqp import SQPNMPC, SQPSettings
from ..simulation import DisturbanceSpec
from ..vehicle.equilibria import find_equilibrium
from ..vehicle.model import VehicleModel
from ..vehicle.transformed import TransformedSystem

__all__ = [
    "PAPER_Q",
    "PAPER_R",
    "PAPER_KAPPA",
    "PAPER_HORIZON",
    "PAPER_ALPHA",
    "NMPC_REFERENCE",
    "KOOPMAN_REFERENCE",
    "NMPC_DX0",
    "KOOPMAN_DX0",
    "PAPER_DISTURBANCE",
    "PAPER_CASE_LABELS",
    "PAPER_PERTURBATIONS",
    "DMDC_TRAJECTORIES",
    "DMDC_SNAPSHOTS",
    "DMDC_STATE_BOX",
    "DMDC_INPUT_BOX",
    "DMDC_RANK_PAPER",
    "DMDC_VALIDATION_DX0",
    "DMDC_VALIDATION_STEPS",
    "reference_system",
    "is_paper_reference",
    "system_key",
    "sampled_alpha",
    "default_alpha",
    "problem1_nmpc",
    "same_problem",
    "paper_nmpc",
    "paper_koopman_data",
    "paper_koopman_design",
    "paper_kmpc",
]

PAPER_Q = np.diag([250.0, 250.0, 30.0])
"""State weight Q of eq. (39) (per (m/s)^2, (rad/s)^2, (m/s)^2); also Q_bar of (34b)."""

PAPER_R = np.diag([1e-5, 1e-5])
"""Input weight R of eq. (39) (per N^2); also R_bar of (34b)."""

PAPER_KAPPA = 1.02
"""kappa > 1 of the Lyapunov equation (23)."""

PAPER_HORIZON = 15
"""Prediction horizon N of Problems 1 and 2."""

PAPER_ALPHA = 13433.0
"""Level alpha of the terminal region Omega (24) printed in Section 4.1 (not certified here; see notebook 04)."""

NMPC_REFERENCE = (float(np.deg2rad(-10.0)), 20.0)
"""(delta_f (rad), v_x (m/s)) of the NMPC reference equilibrium (36)."""

KOOPMAN_REFERENCE = (float(np.deg2rad(-10.0)), 30.0)
"""(delta_f (rad), v_x (m/s)) of the Koopman-MPC reference equilibrium (43)."""

NMPC_DX0 = np.array([-1.2, 0.2, -2.0])
"""Initial deviation Delta x_0 of Section 4.1 (m/s, rad/s, m/s)."""

KOOPMAN_DX0 = np.array([-1.0, 0.2, -2.0])
"""Initial deviation Delta x_D(0) of Section 4.2 (m/s, rad/s, m/s)."""

PAPER_DISTURBANCE = DisturbanceSpec((0.01, -0.01, 0.01), 55, 65)
"""d(k) of eq. (47): (0.01 m/s, -0.01 rad/s, 0.01 m/s) added to the state for 55 <= k <= 65."""

PAPER_CASE_LABELS = ("nominal", "mu-0.05", "mu+0.05", "C-0.1", "C+0.1")
"""Labels of the uncertainty cases of Section 4 (Delta mu = +-0.05, Delta C_x = Delta C_y = +-0.1)."""

PAPER_PERTURBATIONS: dict[str, dict[str, float]] = {
    "nominal": {},
    "mu-0.05": {"d_mu": -0.05},
    "mu+0.05": {"d_mu": 0.05},
    "C-0.1": {"d_Cx": -0.1, "d_Cy": -0.1},
    "C+0.1": {"d_Cx": 0.1, "d_Cy": 0.1},
}
"""Plant deviations (keywords ``d_mu``, ``d_Cx``, ``d_Cy``) of each case of :data:`PAPER_CASE_LABELS`."""

DMDC_TRAJECTORIES = 200
"""Number of sampled trajectories of the DMDc data (Section 4.2)."""

DMDC_SNAPSHOTS = 80
"""Snapshot pairs M per trajectory of the DMDc data (Section 4.2)."""

DMDC_STATE_BOX = ((-1.0, -0.1, -2.0), (1.0, 0.1, 2.0))
"""Box (lower, upper) of the initial deviations (m/s, rad/s, m/s) of the DMDc data (Section 4.2)."""

DMDC_INPUT_BOX = ((-200.0, -200.0), (200.0, 200.0))
"""Box (lower, upper) of the input deviations (N) of the DMDc data (Section 4.2)."""

DMDC_RANK_PAPER = 3
"""SVD truncation p~ printed in Section 4.2 (not the default here; see notebook 06)."""

DMDC_VALIDATION_DX0 = (1.0, 0.1, -1.0)
"""Initial deviation of the validation of Fig. 11 (m/s, rad/s, m/s)."""

DMDC_VALIDATION_STEPS = 15
"""Steps of the validation of Fig. 11 (the horizon N)."""


@lru_cache(maxsize=32)
def reference_system(
    reference: tuple[float, float] = NMPC_REFERENCE, model: VehicleModel | None = None
) -> TransformedSystem:
    """Transformed system (15) at the unique equilibrium (:func:`~drift.vehicle.equilibria.find_equilibrium`) of
    ``reference`` = (delta_f^ref (rad), v_x^ref (m/s)), cached; ValueError if there is none, or several.

    Parameters
    ----------
    reference : (float, float)
    model : VehicleModel, optional
        Default: ``VehicleModel()`` (Table 1, the ``"clip"`` reading of (4c)).
    """
    model = VehicleModel() if model is None else model
    delta, vx = (float(v) for v in reference)
    return TransformedSystem.from_equilibrium(model, find_equilibrium(model, delta, vx))


def is_paper_reference(system: TransformedSystem) -> bool:
    """Whether ``system`` is the paper's NMPC reference (36), ``reference_system(NMPC_REFERENCE)``: the same model,
    reference, sampling time and discretization (by content, not identity).

    Parameters
    ----------
    system : TransformedSystem
    """
    ref = reference_system(NMPC_REFERENCE)
    return bool(
        system.model == ref.model
        and system.Ts == ref.Ts
        and system.discretization == ref.discretization
        and np.array_equal(system.x_ref, ref.x_ref)
        and np.array_equal(system.u_ref, ref.u_ref)
    )


def system_key(system: TransformedSystem) -> tuple:
    """Hashable content of ``system`` (model, reference, T_s, discretization): the key of this process's caches.

    Parameters
    ----------
    system : TransformedSystem
    """
    return (repr(system.model), system.x_ref.tobytes(), system.u_ref.tobytes(), system.Ts, system.discretization)


_SAMPLED: dict[tuple, float] = {}  # this process's sampled levels, by the system's content


def sampled_alpha(system: TransformedSystem, kappa: float = PAPER_KAPPA, smooth_rear_clip: bool = True) -> float:
    """Sampled estimate of alpha of (24) on the map an NMPC on ``system`` predicts with: evidence, not a proof.

    :func:`~drift.proof.sampled.estimate_alpha` (seed 0) of :func:`~drift.proof.models.prediction_system`, the
    terminal ingredients (21)-(23) with :data:`PAPER_Q`, :data:`PAPER_R` and ``kappa``; once per process and system
    (seconds). :func:`drift.scenarios.dependable.proved_alpha` proves a level instead (minutes).

    Parameters
    ----------
    system : TransformedSystem
    kappa : float
        kappa of (23).
    smooth_rear_clip : bool
        As for :class:`~drift.control.nmpc.NMPC`.
    """
    key = (system_key(system), float(kappa), bool(smooth_rear_clip))
    if key not in _SAMPLED:
        ti = lqr_terminal(*system.linearize(), PAPER_Q, PAPER_R, kappa)
        _SAMPLED[key] = float(estimate_alpha(prediction_system(system, smooth_rear_clip), ti).alpha)
    return _SAMPLED[key]


def default_alpha(system: TransformedSystem, kappa: float = PAPER_KAPPA, smooth_rear_clip: bool = True) -> float:
    """The level alpha of (24) of :func:`paper_nmpc` given none: :data:`PAPER_ALPHA` for the reference (36)
    (:func:`is_paper_reference`), else :func:`sampled_alpha` with a :class:`UserWarning` that it is no proof.

    Parameters
    ----------
    system, kappa, smooth_rear_clip
        As for :func:`sampled_alpha`.
    """
    if is_paper_reference(system):
        return float(PAPER_ALPHA)
    alpha = sampled_alpha(system, kappa, smooth_rear_clip)
    warnings.warn(
        f"alpha = {alpha:.6g} for this system is a sampled estimate (drift.proof.estimate_alpha on the map the NMPC "
        "predicts with), not a proof; for a proved level pass alpha=drift.scenarios.dependable.proved_alpha(system) "
        "(minutes: drift.proof.certify_alpha on drift.proof.models.prediction_system(system))",
        UserWarning,
        stacklevel=3,
    )
    return alpha


def problem1_nmpc(
    system: TransformedSystem,
    Q: np.ndarray,
    R: np.ndarray,
    horizon: int,
    terminal: TerminalIngredients | None = None,
    alpha: float | None = None,
    solver: Problem1Solver = "sqp",
    ipopt: IpoptSettings = IpoptSettings(),
    sqp: SQPSettings = SQPSettings(),
    preparation: RTIPreparation = "advanced_step",
    **options: Any,
) -> NMPC | SQPNMPC | RTINMPC:
    """Problem 1 (18)-(19) with the stage weights ``Q``, ``R`` of (19b), solved by ``solver``; ValueError for an unknown
    solver or a bad argument.

    Parameters
    ----------
    system, solver
        Module docstring.
    Q, R, horizon : ndarray (3, 3), ndarray (2, 2), int
        Weights of (19b) and N >= 1.
    terminal, alpha : TerminalIngredients, float, optional
        P of (19c) and the ingredients of (18f), and the level of Omega (24); None: neither.
    ipopt, sqp : IpoptSettings, SQPSettings
        IPOPT's options (also of the real-time paths' reference), and the settings of ``"sqp"`` and ``"rti"``.
    preparation : {"advanced_step", "shift"}
        The RTI's preparation.
    **options
        Further keywords of :class:`~drift.control.nmpc.NMPC` (``warm_start``, ``input_margin``, ``smooth_rear_clip``,
        ``constraints``, ``penalty``).
    """
    nmpc = NMPC(system, Q, R, horizon, terminal=terminal, alpha=alpha, ipopt=ipopt, **options)
    return problem1_controller(nmpc, solver, sqp, preparation)


def same_problem(
    controller: NMPC | SQPNMPC | RTINMPC,
    solver: Problem1Solver = "sqp",
    sqp: SQPSettings | None = None,
    preparation: RTIPreparation = "advanced_step",
) -> NMPC | SQPNMPC | RTINMPC:
    """The Problem 1 of ``controller`` (an IPOPT NMPC, or a real-time path around one) solved by ``solver`` around the
    same IPOPT reference object; ``"ipopt"`` returns the reference itself.

    Parameters
    ----------
    controller : NMPC, SQPNMPC or RTINMPC
    solver, preparation
        As for :func:`problem1_nmpc`.
    sqp : SQPSettings, optional
        Default: ``controller``'s own (``SQPSettings()`` for an NMPC).
    """
    reference = controller if isinstance(controller, NMPC) else controller.reference
    if sqp is None:
        sqp = SQPSettings() if isinstance(controller, NMPC) else controller.settings
    return problem1_controller(reference, solver, sqp, preparation)


def paper_nmpc(
    system: TransformedSystem | None = None,
    terminal: bool = True,
    alpha: float | None = None,
    horizon: int = PAPER_HORIZON,
    kappa: float = PAPER_KAPPA,
    solver: Problem1Solver = "sqp",
    ipopt: IpoptSettings = IpoptSettings(),
    sqp: SQPSettings = SQPSettings(),
    preparation: RTIPreparation = "advanced_step",
    **options: Any,
) -> NMPC | SQPNMPC | RTINMPC:
    """The NMPC of Section 4.1: Problem 1 with the paper's Q, R (39), kappa and N.

    Parameters
    ----------
    system : TransformedSystem, optional
        Default: the reference (36).
    terminal : bool
        With the LQR terminal ingredients (21)-(23) and Omega of level ``alpha``; False: no (18f), no (19c).
    alpha : float, optional
        alpha of (24). Default: :func:`default_alpha`, the paper's for its reference, else a sampled estimate for
        ``system`` (seconds, once per process) with a warning.
    horizon, kappa
        N and kappa of (23).
    solver, ipopt, sqp, preparation, **options
        As for :func:`problem1_nmpc`; ``"ipopt"`` is the paper's solver.
    """
    system = reference_system(NMPC_REFERENCE) if system is None else system
    ti = lqr_terminal(*system.linearize(), PAPER_Q, PAPER_R, kappa) if terminal else None
    level = None
    if terminal:
        smooth = options.get("smooth_rear_clip", True)
        level = default_alpha(system, kappa, smooth) if alpha is None else float(alpha)
    return problem1_nmpc(system, PAPER_Q, PAPER_R, horizon, ti, level, solver, ipopt, sqp, preparation, **options)


def paper_koopman_data(
    system: TransformedSystem | None = None, seed: int = 0, input_mode: InputMode = "per_step"
) -> SnapshotData:
    """The DMDc training data of Section 4.2 from the paper's boxes, with a fresh random input each step
    (``"per_step"``) or one per trajectory.

    Parameters
    ----------
    system : TransformedSystem, optional
        Default: the reference (43).
    seed : int
    input_mode : {"per_step", "per_trajectory"}
    """
    system = reference_system(KOOPMAN_REFERENCE) if system is None else system
    return generate_snapshots(
        system, DMDC_TRAJECTORIES, DMDC_SNAPSHOTS, DMDC_STATE_BOX, DMDC_INPUT_BOX, seed=seed, input_mode=input_mode
    )


def paper_koopman_design(
    system: TransformedSystem | None = None,
    seed: int = 0,
    rank: int | None = None,
    input_mode: InputMode = "per_step",
    symmetric_sets: bool = False,
) -> KoopmanDesign:
    """The Koopman-MPC design of Section 4.2 (data, DMDc, K_D, P_bar, X_f), the paper's settings.

    Parameters
    ----------
    system, seed, input_mode
        As for :func:`paper_koopman_data`.
    rank : int, optional
        DMDc truncation p~. Default: None, full rank (notebook 06 says why not :data:`DMDC_RANK_PAPER`).
    symmetric_sets : bool
        The symmetric sets of Remark 4 instead of (44).
    """
    system = reference_system(KOOPMAN_REFERENCE) if system is None else system
    data = paper_koopman_data(system, seed, input_mode)
    return design_koopman_mpc(
        system, data, PAPER_Q, PAPER_R, PAPER_KAPPA, PAPER_HORIZON, rank=rank, symmetric_sets=symmetric_sets
    )


def paper_kmpc(
    design: KoopmanDesign | None = None,
    terminal: bool = True,
    solver: KoopmanSolver = "daqp",
    **options: Any,
) -> KoopmanMPC | DaqpKoopmanMPC:
    """The Koopman-MPC of Section 4.2: Problem 2 (33)-(34) (``"cvxpy"``, the paper's) or Problem 3 (35) of a design;
    ValueError for an unknown solver or a bad argument.

    Parameters
    ----------
    design : KoopmanDesign, optional
        Default: :func:`paper_koopman_design` (seed 0).
    terminal : bool
        With X_f (33f) and P_bar (34c).
    solver
        Module docstring.
    **options
        Further keywords of :meth:`~drift.koopman.design.KoopmanDesign.controller`.
    """
    design = paper_koopman_design() if design is None else design
    return design.controller(terminal=terminal, solver=solver, **options)
