"""The Koopman-MPC of Section 4.2 from data to controller: DMDc (27)-(32) -> K_D, P_bar (23) -> X_f (C3)-(C5).

:func:`design_koopman_mpc` fits the DMDc model (26) to snapshot data, computes
the LQR terminal ingredients of the fitted model (45)-(46) and the maximal
admissible terminal set X_f, and returns a :class:`KoopmanDesign`, from which
:meth:`KoopmanDesign.controller` builds the MPC with any of the solvers of
:data:`~drift.koopman.mpc.KOOPMAN_SOLVERS`.  The paper's settings (data
recipe, weights, horizon) are applied by :func:`drift.scenarios.paper_koopman_design`.

For steady-state targets (offset-free MPC, :class:`~drift.control.base.Target`),
:func:`tightened_terminal_set` builds X_f on the boxes shrunk by target margins, so that
dx_s + X_f stays inside Delta X_D and K_D X_f + du_s inside Delta U_D for every target in the
margins (``KoopmanDesign.controller(target_margin=...)``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..control.base import ConstraintMode, LinearFeedback, SoftPenalty
from ..control.terminal import TerminalIngredients, lqr_terminal
from ..control.validation import require_horizon
from ..vehicle.constraints import Box
from ..vehicle.transformed import TransformedSystem
from .daqp_mpc import DaqpKoopmanMPC
from .dmdc import DMDcModel, SnapshotData, fit_dmdc
from .mpc import KOOPMAN_SOLVERS, KoopmanMPC, KoopmanSolver
from .terminal_set import Polytope, maximal_admissible_set

__all__ = ["KoopmanDesign", "design_koopman_mpc", "shrunk_box", "tightened_terminal_set"]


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
        constraints: ConstraintMode = "hard",
        penalty: SoftPenalty | None = None,
        target_margin: tuple[Sequence[float], Sequence[float]] | None = None,
        certify_infeasibility: bool = True,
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
        constraints : {"hard", "soft"}
            The paper's hard state and terminal constraints, or soft ones (:mod:`drift.koopman.soft`).
        penalty : SoftPenalty, optional
            Weights of the soft constraints (required for ``"soft"``), e.g. from
            ``design.controller().exact_penalty(states)``.
        target_margin : (array_like (3,), array_like (2,)), optional
            (margin_x, margin_u) in (m/s, rad/s, m/s) and N (an object with attributes ``x`` and ``u``
            is accepted too): X_f is then :func:`tightened_terminal_set`, built for targets with
            |dx_s| <= margin_x and |du_s| <= margin_u.  None: the paper's X_f.  Guaranteed, by the
            shifted-coordinates argument (e = dx - dx_s, v = du - du_s obey e+ = A_D e + B_D v; the
            boxes seen by e and v contain the shrunk ones X_f was built in): recursive feasibility
            of Problem 2 and asymptotic stability of dx_s for the nominal linear model
            dx+ = A_D dx + B_D du + d, for any constant target (dx_s, du_s, d) inside the margins that
            is a steady state of that model, with hard constraints.  Nothing is claimed about the
            nonlinear plant (11), a model error or a moving target.
        certify_infeasibility : bool
            ``"daqp"`` only: settle DAQP's verdict "infeasible" by a checked certificate, without
            the reference (default True; :class:`~drift.koopman.daqp_mpc.DaqpKoopmanMPC`).

        Returns
        -------
        KoopmanMPC or DaqpKoopmanMPC

        Raises
        ------
        ValueError
            ``solver`` is not one of :data:`~drift.koopman.mpc.KOOPMAN_SOLVERS`; a bad constraint mode or
            penalty; ``target_margin`` without ``terminal`` or with margins that leave no box (from
            :func:`shrunk_box`).
        """
        if solver not in KOOPMAN_SOLVERS:
            raise ValueError(f"solver must be one of {KOOPMAN_SOLVERS}, got {solver!r}")
        X_f = self.terminal_set
        if target_margin is not None:
            if not terminal:
                raise ValueError("target_margin tightens X_f; it needs terminal=True")
            if hasattr(target_margin, "x") and hasattr(target_margin, "u"):
                margin_x, margin_u = target_margin.x, target_margin.u
            elif isinstance(target_margin, (tuple, list)) and len(target_margin) == 2:
                margin_x, margin_u = target_margin
            else:
                raise ValueError(f"target_margin must be a pair (margin_x (3,), margin_u (2,)), got {target_margin!r}")
            X_f = tightened_terminal_set(
                self.terminal.A_k, self.terminal.K, self.state_set, self.input_set, margin_x, margin_u
            )
        mpc = KoopmanMPC(
            self.dmdc.A_D,
            self.dmdc.B_D,
            self.Q,
            self.R,
            self.horizon,
            self.state_set,
            self.input_set,
            terminal_set=X_f if terminal else None,
            P=self.terminal.P if terminal else None,
            K=self.terminal.K,
            solver="clarabel" if solver == "daqp" else solver,
            clarabel=clarabel,
            constraints=constraints,
            penalty=penalty,
        )
        if solver == "daqp":
            return DaqpKoopmanMPC(
                mpc, warm_start=warm_start, daqp_settings=daqp_settings, certify_infeasibility=certify_infeasibility
            )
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


def shrunk_box(box: Box, margin: Sequence[float], what: str = "box") -> Box:
    """``box`` shrunk by ``margin`` on both sides, [lower + margin, upper - margin], around an interior origin.

    Parameters
    ----------
    box : Box
        The box, n variables (e.g. Delta X_D (44b) or Delta U_D (44a)).
    margin : array_like (n,)
        Margins >= 0, in the units of the box's variables.
    what : str
        Name of the margin in error messages (e.g. ``"margin_x"``).

    Returns
    -------
    Box
        The shrunk box, same names.

    Raises
    ------
    ValueError
        ``margin`` is not n finite numbers >= 0, or it leaves a component without the origin strictly
        inside (lower + margin < 0 < upper - margin fails).
    """
    m = np.asarray(margin, dtype=float)
    if m.shape != (box.dim,) or not np.all(np.isfinite(m)) or np.any(m < 0):
        raise ValueError(f"{what} must be {box.dim} finite numbers >= 0, got {margin!r}")
    lo, hi = box.lb + m, box.ub - m
    for i, name in enumerate(box.names):
        if not lo[i] < 0 < hi[i]:
            raise ValueError(
                f"{what}[{i}] = {m[i]:.6g} leaves no room for {name}: [{box.lower[i]:.6g}, {box.upper[i]:.6g}] "
                f"shrunk by it is [{lo[i]:.6g}, {hi[i]:.6g}], which does not contain 0 in its interior"
            )
    return Box(lo, hi, box.names)


def tightened_terminal_set(
    A_K: np.ndarray,
    K: np.ndarray,
    state_set: Box,
    input_set: Box,
    margin_x: Sequence[float],
    margin_u: Sequence[float],
) -> Polytope:
    """X_f for moving targets: the maximal admissible set (C3)-(C5) on the boxes shrunk by the target margins.

    For every target with |dx_s| <= margin_x and |du_s| <= margin_u (componentwise), dx_s + X_f lies
    inside ``state_set`` and K X_f + du_s inside ``input_set``, and X_f is invariant under A_K: the
    conditions (C3)-(C5) hold for the boxes Delta X_D - dx_s and Delta U_D - du_s that the shifted
    coordinates dx - dx_s, du - du_s see.

    Parameters
    ----------
    A_K : ndarray (3, 3)
        Closed-loop matrix A_D + B_D K_D; Schur stable.
    K : ndarray (2, 3)
        K_D (45) (paper sign, du = K dx).
    state_set : Box
        Delta X_D (44b) (m/s, rad/s, m/s).
    input_set : Box
        Delta U_D (44a) (N).
    margin_x : array_like (3,)
        Target state margin (m/s, rad/s, m/s), >= 0.
    margin_u : array_like (2,)
        Target input margin (N), >= 0.

    Returns
    -------
    Polytope
        From :func:`~drift.koopman.terminal_set.maximal_admissible_set` on the shrunk boxes.

    Raises
    ------
    ValueError
        Bad margins (:func:`shrunk_box`), or from
        :func:`~drift.koopman.terminal_set.maximal_admissible_set`.
    """
    xs = shrunk_box(state_set, margin_x, "margin_x")
    us = shrunk_box(input_set, margin_u, "margin_u")
    return maximal_admissible_set(A_K, K, xs, us)
