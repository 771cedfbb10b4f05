"""Controller factories and specifications for sweeps (:mod:`drift.studies.sweep`).

A factory ``f(system: TransformedSystem, **options) -> Controller`` builds a
controller for the nominal transformed system (15) inside a worker process;
a :class:`~drift.studies.sweep.runs.ControllerSpec` names it by its dotted
path.  The specifications of the paper's three controllers: :data:`NMPC_SPEC`
(Section 4.1, v_x = 20 m/s), :data:`KMPC_SPEC` (Section 4.2, v_x = 30 m/s) and
:data:`LQR_SPEC` (the unconstrained LQR (40), v_x = 20 m/s).  The NMPC and the
Koopman-MPC run on their real-time paths by default (``solver="sqp"``, with
IPOPT as fallback; ``solver="daqp"``, with Clarabel as fallback);
``NMPC_SPEC.with_options(solver="ipopt")`` and
``KMPC_SPEC.with_options(solver="cvxpy")`` are the reference solvers.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ...control.base import Controller, LinearFeedback, SoftPenalty, ZeroController
from ...control.sqp import Problem1Solver, SQPSettings
from ...control.terminal import lqr_terminal
from ...koopman.mpc import KoopmanSolver
from ...scenarios import (
    KOOPMAN_REFERENCE,
    NMPC_REFERENCE,
    PAPER_ALPHA,
    PAPER_HORIZON,
    PAPER_KAPPA,
    PAPER_Q,
    PAPER_R,
    Variant,
    dependable_kmpc,
    dependable_nmpc,
    paper_koopman_design,
    paper_nmpc,
)
from ...vehicle.transformed import TransformedSystem
from .runs import ControllerSpec

__all__ = [
    "lqr_gain",
    "lqr_controller",
    "zero_controller",
    "nmpc_controller",
    "kmpc_controller",
    "NMPC_SPEC",
    "KMPC_SPEC",
    "LQR_SPEC",
    "ZERO_SPEC",
]


def _diag(name: str, values: Sequence[float] | None, default: np.ndarray) -> np.ndarray:
    if values is None:
        return default
    d = np.asarray(values, dtype=float)
    if d.shape != (default.shape[0],):
        raise ValueError(f"{name} must hold {default.shape[0]} diagonal entries, got {values!r}")
    return np.diag(d)


def lqr_gain(
    system: TransformedSystem, q_diag: Sequence[float] | None = None, r_diag: Sequence[float] | None = None
) -> np.ndarray:
    """Discrete LQR gain K (2x3) of the linearization (22), du = K dx (sign of eq. (40)).

    Parameters
    ----------
    system : TransformedSystem
        Linearized at its reference.
    q_diag : sequence of 3 floats, optional
        Diagonal of Q; default :data:`drift.scenarios.PAPER_Q` (39).
    r_diag : sequence of 2 floats, optional
        Diagonal of R (per N^2); default :data:`drift.scenarios.PAPER_R` (39).

    Returns
    -------
    ndarray (2, 3)

    Raises
    ------
    ValueError
        Diagonals of the wrong length, or from :func:`~drift.control.terminal.lqr_terminal`.
    """
    Q, R = _diag("q_diag", q_diag, PAPER_Q), _diag("r_diag", r_diag, PAPER_R)
    return lqr_terminal(*system.linearize(), Q, R).K


def lqr_controller(
    system: TransformedSystem, q_diag: Sequence[float] | None = None, r_diag: Sequence[float] | None = None
) -> LinearFeedback:
    """Factory: the unconstrained LQR du = K dx (Q, R of eq. (39) unless given).

    Parameters
    ----------
    system : TransformedSystem
        Nominal system.
    q_diag, r_diag : sequence of float, optional
        As for :func:`lqr_gain`.

    Returns
    -------
    LinearFeedback
    """
    return LinearFeedback(lqr_gain(system, q_diag, r_diag))


def zero_controller(system: TransformedSystem) -> ZeroController:
    """Factory of :class:`~drift.control.base.ZeroController` (du = 0).

    Parameters
    ----------
    system : TransformedSystem
        Nominal system (not used).

    Returns
    -------
    ZeroController
    """
    return ZeroController()


def nmpc_controller(
    system: TransformedSystem,
    horizon: int = PAPER_HORIZON,
    kappa: float = PAPER_KAPPA,
    alpha: float = PAPER_ALPHA,
    terminal: bool = True,
    solver: Problem1Solver = "sqp",
    sqp: SQPSettings = SQPSettings(),
    variant: Variant = "paper",
    penalty: SoftPenalty | None = None,
) -> Controller:
    """Factory: the NMPC of Problem 1 with the paper's settings, :func:`drift.scenarios.paper_nmpc`, or a variant.

    With ``variant="soft"`` or ``"offset_free"`` the controller is :func:`drift.scenarios.dependable_nmpc`
    (its own terminal level and settings; ``horizon``, ``kappa``, ``alpha``, ``terminal`` and ``sqp`` must
    keep their defaults then).

    Parameters
    ----------
    system : TransformedSystem
        Nominal system (prediction model and reference).
    horizon : int
        N.
    kappa : float
        kappa of (23).
    alpha : float
        Level of Omega (24); the paper's 13 433 (Section 4.1, an input) by default.
    terminal : bool
        False gives the NMPC without guaranteed stability (no (18f), no (19c)).
    solver : {"ipopt", "sqp"}
        ``"sqp"`` (the default) solves Problem 1 on the real-time path
        :class:`~drift.control.sqp.SQPNMPC`, which falls back to the IPOPT NMPC
        on every step it cannot certify; ``"ipopt"`` uses IPOPT on every step.
    sqp : SQPSettings
        The SQP's settings.
    variant : {"paper", "soft", "offset_free"}
        The variant (:data:`drift.scenarios.VARIANTS`).
    penalty : SoftPenalty, optional
        Exact-penalty weights of the soft variants (calibrated in the worker if omitted).

    Returns
    -------
    Controller
        NMPC or SQPNMPC for ``"paper"``; the variant's controller otherwise.

    Raises
    ------
    ValueError
        An unknown variant, or a variant other than ``"paper"`` with non-default paper options.
    """
    if variant != "paper":
        defaults = (PAPER_HORIZON, PAPER_KAPPA, PAPER_ALPHA, True, SQPSettings())
        if (horizon, kappa, alpha, bool(terminal), sqp) != defaults:
            raise ValueError(f"variant {variant!r} fixes its own horizon, kappa, alpha, terminal set and SQP settings")
        return dependable_nmpc(variant, system, solver=solver, penalty=penalty)
    return paper_nmpc(
        system,
        terminal=bool(terminal),
        alpha=float(alpha),
        horizon=int(horizon),
        kappa=float(kappa),
        solver=solver,
        sqp=sqp,
    )


def kmpc_controller(
    system: TransformedSystem,
    seed: int = 0,
    terminal: bool = True,
    solver: KoopmanSolver = "daqp",
    variant: Variant = "paper",
    penalty: SoftPenalty | None = None,
) -> Controller:
    """Factory: the Koopman-MPC designed from seeded DMDc data at ``system``'s reference, or a variant.

    Parameters
    ----------
    system : TransformedSystem
        Nominal system, sampled for the DMDc data (:func:`drift.scenarios.paper_koopman_design`).
    seed : int
        Seed of the data.
    terminal : bool
        With X_f (33f) and P_bar (34c).
    solver : {"cvxpy", "clarabel", "daqp"}
        As for :meth:`drift.koopman.design.KoopmanDesign.controller`: ``"daqp"``
        (the default) solves Problem 3 (35) with DAQP and Clarabel as its
        fallback; ``"cvxpy"`` solves Problem 2 with cvxpy and Clarabel on every
        step, ``"clarabel"`` Problem 3 with Clarabel.  They have the same
        solution, to solver tolerance.
    variant : {"paper", "soft", "offset_free"}
        The variant (:func:`drift.scenarios.dependable_kmpc`); the soft ones keep the terminal ingredients.
    penalty : SoftPenalty, optional
        Exact-penalty weights of the soft variants (calibrated in the worker if omitted).

    Returns
    -------
    Controller
        KoopmanMPC or DaqpKoopmanMPC for ``"paper"``; the variant's controller otherwise.

    Raises
    ------
    ValueError
        An unknown variant, or a soft variant without terminal ingredients.
    """
    design = paper_koopman_design(system, seed=int(seed))
    if variant != "paper":
        if not terminal:
            raise ValueError(f"variant {variant!r} keeps the terminal ingredients (terminal=True)")
        return dependable_kmpc(variant, design, solver=solver, penalty=penalty)
    return design.controller(terminal=bool(terminal), solver=solver)


NMPC_SPEC = ControllerSpec("nmpc", "drift.studies.sweep.factories:nmpc_controller", reference=NMPC_REFERENCE)
"""The NMPC of Section 4.1 at the v_x = 20 m/s reference (36)."""
KMPC_SPEC = ControllerSpec("kmpc", "drift.studies.sweep.factories:kmpc_controller", reference=KOOPMAN_REFERENCE)
"""The Koopman-MPC of Section 4.2 at the v_x = 30 m/s reference (43)."""
LQR_SPEC = ControllerSpec("lqr", "drift.studies.sweep.factories:lqr_controller", reference=NMPC_REFERENCE)
"""The unconstrained LQR (40) at the v_x = 20 m/s reference."""
ZERO_SPEC = ControllerSpec("zero", "drift.studies.sweep.factories:zero_controller", reference=NMPC_REFERENCE)
"""du = 0 (open loop at the reference input) at the v_x = 20 m/s reference."""
