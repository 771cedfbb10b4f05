"""The Koopman-MPC of Section 4.2 from data to controller: DMDc (27)-(32) -> K_D, P_bar (23) -> X_f (C3)-(C5).

:func:`design_koopman_mpc` fits the DMDc model (26) to snapshot data, computes
the LQR terminal ingredients of the fitted model (45)-(46) and the maximal
admissible terminal set X_f, and returns a :class:`KoopmanDesign`, from which
:meth:`KoopmanDesign.controller` builds the MPC with any of the solvers of
:data:`~drift.koopman.mpc.KOOPMAN_SOLVERS`.  The paper's settings (data
recipe, weights, horizon) are applied by :func:`drift.scenarios.paper_koopman_design`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..control.base import LinearFeedback
from ..control.terminal import TerminalIngredients, lqr_terminal
from ..control.validation import require_horizon
from ..vehicle.constraints import Box
from ..vehicle.transformed import TransformedSystem
from .daqp_mpc import DaqpKoopmanMPC
from .dmdc import DMDcModel, SnapshotData, fit_dmdc
from .mpc import KOOPMAN_SOLVERS, KoopmanMPC, KoopmanSolver
from .terminal_set import Polytope, maximal_admissible_set

__all__ = ["KoopmanDesign", "design_koopman_mpc"]


@dataclass(frozen=True)
class KoopmanDesign:
    """Everything the Koopman-MPC of Section 4.2 is built from.

    Attributes
    ----------
    system : TransformedSystem
        Reference system (15) at (43); also the nominal plant (11).
    data : SnapshotData
        The DMDc training data (27), with its seed.
    dmdc : DMDcModel
        A_D, B_D of (26).
    terminal : TerminalIngredients
        K_D (45) by LQR on (A_D, B_D) and P_bar (46) from (23).
    state_set, input_set : Box
        Delta X_D (44b), Delta U_D (44a) used by the MPC and for X_f.
    terminal_set : Polytope
        X_f, the maximal admissible set of A_D + B_D K_D.
    Q, R : ndarray
        Weights (39).
    horizon : int
        Prediction horizon N.
    """

    system: TransformedSystem
    data: SnapshotData
    dmdc: DMDcModel
    terminal: TerminalIngredients
    state_set: Box
    input_set: Box
    terminal_set: Polytope
    Q: np.ndarray
    R: np.ndarray
    horizon: int

    def controller(
        self,
        terminal: bool = True,
        solver: KoopmanSolver = "cvxpy",
        clarabel: Mapping[str, Any] | None = None,
        warm_start: bool = True,
        daqp_settings: Mapping[str, Any] | None = None,
    ) -> KoopmanMPC | DaqpKoopmanMPC:
        """A fresh Koopman-MPC (``terminal=True``) or the MPC without (33f) and (34c).

        Parameters
        ----------
        terminal : bool
            With the terminal set X_f (33f) and the terminal weight P_bar (34c).
        solver : {"cvxpy", "clarabel", "daqp"}
            Problem 2 in cvxpy + Clarabel, Problem 3 with Clarabel, or Problem 3
            with DAQP (:class:`~drift.koopman.daqp_mpc.DaqpKoopmanMPC`, whose
            reference is the ``"clarabel"`` controller).
        clarabel : mapping, optional
            Clarabel settings of the ``"cvxpy"`` and ``"clarabel"`` solvers (for
            ``"daqp"``: of its reference).
        warm_start : bool
            ``"daqp"`` only: warm-start DAQP from the last active set.
        daqp_settings : mapping, optional
            ``"daqp"`` only: DAQP's settings.

        Returns
        -------
        KoopmanMPC or DaqpKoopmanMPC

        Raises
        ------
        ValueError
            ``solver`` is not one of :data:`~drift.koopman.mpc.KOOPMAN_SOLVERS`.
        """
        if solver not in KOOPMAN_SOLVERS:
            raise ValueError(f"solver must be one of {KOOPMAN_SOLVERS}, got {solver!r}")
        mpc = KoopmanMPC(
            self.dmdc.A_D,
            self.dmdc.B_D,
            self.Q,
            self.R,
            self.horizon,
            self.state_set,
            self.input_set,
            terminal_set=self.terminal_set if terminal else None,
            P=self.terminal.P if terminal else None,
            K=self.terminal.K,
            solver="clarabel" if solver == "daqp" else solver,
            clarabel=clarabel,
        )
        if solver == "daqp":
            return DaqpKoopmanMPC(mpc, warm_start=warm_start, daqp_settings=daqp_settings)
        return mpc

    def lqr(self) -> LinearFeedback:
        """Unconstrained LQR dU = K_D dx of Fig. 18.

        Returns
        -------
        LinearFeedback
        """
        return LinearFeedback(self.terminal.K)


def design_koopman_mpc(
    system: TransformedSystem,
    data: SnapshotData,
    Q: np.ndarray,
    R: np.ndarray,
    kappa: float,
    horizon: int,
    rank: int | None = None,
    symmetric_sets: bool = False,
) -> KoopmanDesign:
    """DMDc (27)-(32) -> K_D, P_bar (23) -> X_f (C3)-(C5): the Koopman-MPC of ``data`` around ``system``.

    Parameters
    ----------
    system : TransformedSystem
        The transformed system (15) the data were sampled from; its Delta X
        and Delta U (17) are the sets (44) of the MPC.
    data : SnapshotData
        Snapshot matrices (27), e.g. from :func:`drift.koopman.dmdc.generate_snapshots`.
    Q, R : ndarray (3, 3), (2, 2)
        Weights Q_bar, R_bar of (34b), symmetric positive definite.
    kappa : float
        kappa > 1 of the Lyapunov equation (23) for P_bar.
    horizon : int
        Prediction horizon N >= 1.
    rank : int, optional
        DMDc truncation p~; default no truncation (notebook 06 says why).
    symmetric_sets : bool
        Use the symmetric boxes of Remark 4 for Delta X_D, Delta U_D instead
        of (44).  Default False: the maximal admissible set needs no symmetry.

    Returns
    -------
    KoopmanDesign

    Raises
    ------
    ValueError
        From :func:`~drift.koopman.dmdc.fit_dmdc`, :func:`~drift.control.terminal.lqr_terminal`
        or :func:`~drift.koopman.terminal_set.maximal_admissible_set` (bad rank, weights,
        an uncontrollable or unstabilizable model), or a bad horizon.
    """
    horizon = require_horizon(horizon)
    dmdc = fit_dmdc(data.X, data.Xp, data.U, rank=rank)
    ti = lqr_terminal(dmdc.A_D, dmdc.B_D, Q, R, kappa)
    xs, us = system.state_set, system.input_set
    if symmetric_sets:
        xs, us = xs.symmetric(), us.symmetric()
    X_f = maximal_admissible_set(ti.A_k, ti.K, xs, us)
    return KoopmanDesign(system, data, dmdc, ti, xs, us, X_f, np.asarray(Q, float), np.asarray(R, float), horizon)
