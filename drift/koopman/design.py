"""The Koopman-MPC of Section 4.2 from data: DMDc (27)-(32), K_D and P_bar (45)-(46) by (23), X_f by (C3)-(C5).

:func:`design_koopman_mpc` returns a :class:`KoopmanDesign`, whose :meth:`~KoopmanDesign.controller` builds the MPC
with any solver of :data:`~drift.koopman.mpc.KOOPMAN_SOLVERS`; the paper's data recipe, weights and horizon are
applied by :func:`drift.scenarios.paper_koopman_design`.  For steady-state targets (offset-free MPC),
:func:`tightened_terminal_set` builds X_f on the boxes shrunk by target margins.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..control.base import ConstraintMode, LinearFeedback, SoftPenalty
from ..control.terminal import TerminalIngredients, lqr_terminal
from ..control.validation import require_horizon
from ..reprs import short_repr
from ..vehicle.constraints import Box
from ..vehicle.transformed import TransformedSystem
from .daqp_mpc import DaqpKoopmanMPC
from .dmdc import DMDcModel, SnapshotData, fit_dmdc
from .mpc import KOOPMAN_SOLVERS, KoopmanMPC, KoopmanSolver
from .terminal_set import Polytope, maximal_admissible_set

__all__ = ["KoopmanDesign", "design_koopman_mpc", "shrunk_box", "tightened_terminal_set"]


@dataclass(frozen=True)
class KoopmanDesign:
    """Everything the Koopman-MPC of Section 4.2 is built from."""

    __repr__ = short_repr

    system: TransformedSystem
    """Reference system (15) at (43); also the nominal plant (11)."""
    data: SnapshotData
    """The DMDc training data (27)."""
    dmdc: DMDcModel
    """A_D, B_D of (26)."""
    terminal: TerminalIngredients
    """K_D (45) by LQR on (A_D, B_D) and P_bar (46) from (23)."""
    state_set: Box
    """Delta X_D (44b) (m/s, rad/s, m/s)."""
    input_set: Box
    """Delta U_D (44a) (N)."""
    terminal_set: Polytope
    """X_f, the maximal admissible set of A_D + B_D K_D."""
    Q: np.ndarray
    """Stage state weight (39)."""
    R: np.ndarray
    """Stage input weight (39) (per N^2)."""
    horizon: int
    """Prediction horizon N."""

    def controller(
        self,
        terminal: bool = True,
        solver: KoopmanSolver = "daqp",
        clarabel: Mapping[str, Any] | None = None,
        warm_start: bool = True,
        daqp_settings: Mapping[str, Any] | None = None,
        constraints: ConstraintMode = "hard",
        penalty: SoftPenalty | None = None,
        target_margin: tuple[Sequence[float], Sequence[float]] | None = None,
        certify_infeasibility: bool = True,
    ) -> KoopmanMPC | DaqpKoopmanMPC:
        """A fresh Koopman-MPC, with X_f (33f) and P_bar (34c) or without (the MPC of Figs. 12-15); ValueError for an
        unknown ``solver``, a bad constraint mode or penalty, or a ``target_margin`` without ``terminal`` or that
        leaves no box.

        Parameters
        ----------
        terminal : bool
            With the terminal set and weight.  Default: True.
        solver : {"cvxpy", "clarabel", "daqp"}
            Problem 2 in cvxpy, Problem 3 with Clarabel, or with DAQP (a :class:`~drift.koopman.daqp_mpc.DaqpKoopmanMPC`
            around the ``"clarabel"`` controller, its reference and fallback).  Default: "daqp".
        clarabel, constraints, penalty
            As :class:`~drift.koopman.mpc.KoopmanMPC` (for ``"daqp"``, of its reference).
        warm_start, daqp_settings, certify_infeasibility : bool, mapping, bool
            ``"daqp"`` only, as :class:`~drift.koopman.daqp_mpc.DaqpKoopmanMPC`.  Default: True, None, True.
        target_margin : (array_like (3,), array_like (2,)), optional
            (margin_x, margin_u), or an object with attributes ``x`` and ``u``: X_f is then
            :func:`tightened_terminal_set`, for targets with |dx_s| <= margin_x, |du_s| <= margin_u, so that with hard
            constraints recursive feasibility and stability of dx_s hold for the nominal model, dx+ = A_D dx + B_D du +
            d, at any constant steady state inside the margins (not for the plant (11) or a moving target).  Default:
            None (the paper's X_f).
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
        """The unconstrained LQR du = K_D dx of Fig. 18."""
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
    """Fit DMDc to ``data``, compute K_D, P_bar and X_f: the Koopman-MPC of ``data`` around ``system``; ValueError
    from :func:`~drift.koopman.dmdc.fit_dmdc`, :func:`~drift.control.terminal.lqr_terminal` or
    :func:`~drift.koopman.terminal_set.maximal_admissible_set`, or for a bad horizon.

    Parameters
    ----------
    system, data : TransformedSystem, SnapshotData
        The system (15), whose Delta X and Delta U (17) are the sets (44), and the snapshots (27) drawn from it.
    Q, R, kappa, horizon : ndarray (3, 3), ndarray (2, 2), float, int
        Weights Q_bar, R_bar of (34b) (positive definite), kappa > 1 of (23) for P_bar, and N >= 1.
    rank : int, optional
        DMDc truncation p.  Default: None (none); the reason is scored in notebook 06, cell 'Two readings of
        "p~ = 3"'.
    symmetric_sets : bool
        The symmetric boxes of Remark 4 instead of (44).  Default: False (a maximal admissible set needs no symmetry).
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
    """The box [lower + margin, upper - margin], same names; ValueError unless the origin stays strictly inside.

    Parameters
    ----------
    box, margin, what : Box, array_like (n,), str
        The box, finite margins >= 0 in its units, and the margins' name in error messages (default "box").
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
    """X_f for moving targets: the maximal admissible set (C3)-(C5) on the boxes shrunk by the target margins, so that
    for every target with |dx_s| <= margin_x and |du_s| <= margin_u, dx_s + X_f lies in ``state_set``, K X_f + du_s
    in ``input_set``, and A_K X_f in X_f.  ValueError as :func:`shrunk_box` and
    :func:`~drift.koopman.terminal_set.maximal_admissible_set`.

    Parameters
    ----------
    A_K, K, state_set, input_set
        As :func:`~drift.koopman.terminal_set.maximal_admissible_set`.
    margin_x, margin_u : array_like (3,), array_like (2,)
        Target margins >= 0 (m/s, rad/s, m/s and N).
    """
    xs = shrunk_box(state_set, margin_x, "margin_x")
    us = shrunk_box(input_set, margin_u, "margin_u")
    return maximal_admissible_set(A_K, K, xs, us)
