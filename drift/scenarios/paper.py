"""The paper's simulation settings (Section 4), in one place, and the controllers built from them.

These are numbers the paper itself uses as inputs: the weights (39), kappa,
the horizon, the level alpha of the terminal region printed in Section 4.1,
the two reference operating points, the initial states of Sections 4.1 and
4.2, the DMDc data recipe of Section 4.2, the uncertainty cases of Figs. 9, 10,
16, 17 and the disturbance (47).  Everything else (equilibria, gains, sets) is
computed from them: :func:`reference_system`, :func:`paper_nmpc`,
:func:`paper_koopman_data` and :func:`paper_koopman_design`.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np

from ..control.nmpc import NMPC, IpoptSettings
from ..control.sqp import SQPNMPC, Problem1Solver, SQPSettings, problem1_controller
from ..control.terminal import lqr_terminal
from ..koopman.design import KoopmanDesign, design_koopman_mpc
from ..koopman.dmdc import InputMode, SnapshotData, generate_snapshots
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
    "paper_nmpc",
    "paper_koopman_data",
    "paper_koopman_design",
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
"""Plant parameter deviations (keyword arguments ``d_mu``, ``d_Cx``, ``d_Cy``) of each case of
:data:`PAPER_CASE_LABELS`."""

DMDC_TRAJECTORIES = 200
"""Number of sampled trajectories of the DMDc data (Section 4.2)."""

DMDC_SNAPSHOTS = 80
"""Snapshot pairs M per trajectory of the DMDc data (Section 4.2)."""

DMDC_STATE_BOX = ((-1.0, -0.1, -2.0), (1.0, 0.1, 2.0))
"""Box of initial deviations (m/s, rad/s, m/s) of the DMDc data, Section 4.2 (lower, upper)."""

DMDC_INPUT_BOX = ((-200.0, -200.0), (200.0, 200.0))
"""Box of input deviations (N) of the DMDc data, Section 4.2 (lower, upper)."""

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
    """Transformed system (15) at the equilibrium for ``reference`` = (delta_f (rad), v_x (m/s)).

    The equilibrium is the unique one of :func:`drift.vehicle.equilibria.find_equilibrium`.
    Results are cached (the system is immutable).

    Parameters
    ----------
    reference : (float, float)
        Steering angle delta_f^ref (rad) and longitudinal velocity v_x^ref (m/s);
        :data:`NMPC_REFERENCE` (36) or :data:`KOOPMAN_REFERENCE` (43).
    model : VehicleModel, optional
        The vehicle; ``VehicleModel()`` (Table 1, ``"clip"`` reading of (4c)) by default.

    Returns
    -------
    TransformedSystem

    Raises
    ------
    ValueError
        No equilibrium, or several, at ``reference``.
    """
    model = VehicleModel() if model is None else model
    delta, vx = (float(v) for v in reference)
    return TransformedSystem.from_equilibrium(model, find_equilibrium(model, delta, vx))


def paper_nmpc(
    system: TransformedSystem | None = None,
    terminal: bool = True,
    alpha: float = PAPER_ALPHA,
    horizon: int = PAPER_HORIZON,
    kappa: float = PAPER_KAPPA,
    solver: Problem1Solver = "ipopt",
    ipopt: IpoptSettings = IpoptSettings(),
    sqp: SQPSettings = SQPSettings(),
    **options: Any,
) -> NMPC | SQPNMPC:
    """The NMPC of Problem 1 with the paper's settings (Section 4.1).

    Parameters
    ----------
    system : TransformedSystem, optional
        Prediction model and reference; the reference (36) by default.
    terminal : bool
        With the LQR terminal ingredients (21)-(23) of the linearization at
        ``system``'s reference and the terminal region of level ``alpha``;
        False is the NMPC without guaranteed stability (no (18f), no (19c)).
    alpha : float
        Level of Omega (24); the paper's 13 433 by default (an input).
    horizon : int
        Prediction horizon N.
    kappa : float
        kappa of (23).
    solver : {"ipopt", "sqp"}
        IPOPT (:class:`~drift.control.nmpc.NMPC`) or the real-time SQP path
        (:class:`~drift.control.sqp.SQPNMPC`, with the IPOPT NMPC as its
        reference and fallback).
    ipopt : IpoptSettings
        IPOPT's options.
    sqp : SQPSettings
        The SQP's settings (``solver="sqp"`` only).
    **options
        Further keyword arguments of :class:`~drift.control.nmpc.NMPC`
        (``warm_start``, ``input_margin``, ``smooth_rear_clip``).

    Returns
    -------
    NMPC or SQPNMPC

    Raises
    ------
    ValueError
        An unknown solver, or a bad argument of the NMPC.
    """
    system = reference_system(NMPC_REFERENCE) if system is None else system
    if not terminal:
        nmpc = NMPC(system, PAPER_Q, PAPER_R, horizon, ipopt=ipopt, **options)
    else:
        ti = lqr_terminal(*system.linearize(), PAPER_Q, PAPER_R, kappa)
        nmpc = NMPC(system, PAPER_Q, PAPER_R, horizon, terminal=ti, alpha=float(alpha), ipopt=ipopt, **options)
    return problem1_controller(nmpc, solver, sqp)


def paper_koopman_data(
    system: TransformedSystem | None = None, seed: int = 0, input_mode: InputMode = "per_step"
) -> SnapshotData:
    """The DMDc training data of Section 4.2: 200 trajectories of 80 snapshot pairs from the paper's boxes.

    Parameters
    ----------
    system : TransformedSystem, optional
        The system sampled; the reference (43) by default.
    seed : int
        Seed of the random initial states and inputs (recorded in the data).
    input_mode : {"per_step", "per_trajectory"}
        A fresh random input each step, or one held per trajectory.

    Returns
    -------
    SnapshotData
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
    """The Koopman-MPC of Section 4.2 with the paper's settings: data, DMDc, K_D, P_bar, X_f.

    Parameters
    ----------
    system : TransformedSystem, optional
        The system sampled and controlled; the reference (43) by default.
    seed : int
        Seed of the training data (:func:`paper_koopman_data`).
    rank : int, optional
        DMDc truncation p~; default none (full rank 5, see notebook 06 for why not 3).
    input_mode : {"per_step", "per_trajectory"}
        How the data's inputs are drawn.
    symmetric_sets : bool
        Symmetric sets of Remark 4 instead of (44).

    Returns
    -------
    KoopmanDesign
    """
    system = reference_system(KOOPMAN_REFERENCE) if system is None else system
    data = paper_koopman_data(system, seed, input_mode)
    return design_koopman_mpc(
        system, data, PAPER_Q, PAPER_R, PAPER_KAPPA, PAPER_HORIZON, rank=rank, symmetric_sets=symmetric_sets
    )
