"""Problem 3 (35) solved by Clarabel, hard or soft; the outcome of one solve of Problem 2 or 3.

:class:`ClarabelProblem3` holds the data of a :class:`~drift.koopman.condensed.CondensedQP`
in Clarabel's form, built once: the scaled variable V = D^-1 z (inputs in kN,
:data:`~drift.control.base.INPUT_UNIT`, slacks unscaled), the rows C z >= b(theta)
normalized to unit length in their inputs (input rows ~1e3 and state rows ~1e-3 alike) and
written as -C V + slack = -b, slack in the nonnegative cone.  Each solve sets the vectors
that depend on the measured deviation and the target.  Clarabel's dual z of a row becomes the
multiplier of C_i z >= b_i per unit of the row by dividing out that normalization, which is
what :meth:`drift.koopman.mpc.KoopmanMPC.exact_penalty` needs.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import clarabel
import numpy as np
import scipy.sparse as sp

from ..control.base import INPUT_UNIT, Target
from .condensed import CondensedQP
from .soft import largest_slack

__all__ = ["QPSolve", "clarabel_settings", "ClarabelProblem3"]


def clarabel_settings(settings: Mapping[str, Any] | None) -> dict[str, Any]:
    """Clarabel settings as a dict, each name checked against ``clarabel.DefaultSettings``.

    Parameters
    ----------
    settings : mapping name -> value, optional
        E.g. ``{"tol_gap_rel": 1e-10}``; None means Clarabel's defaults.

    Returns
    -------
    dict

    Raises
    ------
    ValueError
        A name that Clarabel does not know.
    """
    out = dict(settings or {})
    known = {k for k in dir(clarabel.DefaultSettings()) if not k.startswith("_")}
    unknown = sorted(set(out) - known)
    if unknown:
        raise ValueError(f"unknown Clarabel settings {unknown}; known: {sorted(known)}")
    return out


@dataclass(frozen=True)
class QPSolve:
    """Outcome of one solve of Problem 2 or 3.

    Attributes
    ----------
    success : bool
        The solver reported an optimal solution.
    status : str
        The solver's status.
    iterations : int
        Solver iterations.
    plan : ndarray (N, 2) or None
        Optimal input deviations du(k..k+N-1) (N); None on failure.
    cost : float
        Cost (34a) of the plan, plus the penalty of soft constraints (``inf`` on failure).
    solver_time : float or None
        Time (s) the solver reported for itself (without cvxpy's layer); None if none.
    slack : float
        Largest slack of the plan (relative units of :class:`~drift.control.base.SoftPenalty`);
        0 for hard constraints or on failure.
    multipliers : ndarray (p,) or None
        Multipliers of the rows C_i z >= b_i of the condensed QP, per unit of each row (Problem 3
        by Clarabel only; None otherwise or on failure).
    """

    success: bool
    status: str
    iterations: int
    plan: np.ndarray | None
    cost: float
    solver_time: float | None
    slack: float = 0.0
    multipliers: np.ndarray | None = None


class ClarabelProblem3:
    """A condensed QP (35), hard or soft, in Clarabel's form; ``solve`` sets dx and the target.

    Parameters
    ----------
    qp : CondensedQP
        The problem (:func:`~drift.koopman.qp.condensed_qp`, or :func:`~drift.koopman.soft.soften`).
    settings : mapping, optional
        Clarabel settings, checked by :func:`clarabel_settings`.

    Raises
    ------
    ValueError
        An unknown Clarabel setting.
    """

    def __init__(self, qp: CondensedQP, settings: Mapping[str, Any] | None = None) -> None:
        self.qp, self.settings = qp, clarabel_settings(settings)
        s, nu = INPUT_UNIT, qp.n_inputs
        self._D = D = np.concatenate([np.full(nu, s), np.ones(qp.n_slack)])
        # min V'(D H D)V - (D G)'V  s.t.  (C D) V >= b  <=>  -(C D) V + slack = -b, slack >= 0
        self._P = sp.csc_matrix(np.triu(2.0 * np.outer(D, D) * qp.H))
        rows = np.linalg.norm(qp.C[:, :nu], axis=1) * s  # unit-norm rows in the inputs
        self._rows = np.where(rows > 0, rows, 1.0)  # the rows s >= 0 of a soft QP have no inputs
        self._A = sp.csc_matrix(-D * qp.C / self._rows[:, None])
        self._cones = [clarabel.NonnegativeConeT(self._A.shape[0])]

    def solve(self, dx: np.ndarray, target: Target | None = None) -> QPSolve:
        """Solve the QP for the measured deviation ``dx`` and ``target``.

        Parameters
        ----------
        dx : ndarray (3,)
            Measured deviation (m/s, rad/s, m/s), finite (not checked here).
        target : Target, optional
            Steady-state target and disturbance; None for the paper's problem.

        Returns
        -------
        QPSolve
            With the plan, cost ``qp.cost``, largest slack and the row multipliers on success.
        """
        qp = self.qp
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        for key, value in self.settings.items():
            setattr(settings, key, value)
        q = -self._D * qp.G(dx, target)
        solver = clarabel.DefaultSolver(self._P, q, self._A, -qp.b(dx, target) / self._rows, self._cones, settings)
        sol = solver.solve()
        status = str(sol.status)
        if sol.status != clarabel.SolverStatus.Solved:
            return QPSolve(False, status, int(sol.iterations), None, float("inf"), float(sol.solve_time))
        z = np.asarray(sol.x) * self._D
        return QPSolve(
            True,
            status,
            int(sol.iterations),
            z[: qp.n_inputs].reshape(qp.horizon, -1),
            qp.cost(z, dx, target),
            float(sol.solve_time),
            slack=largest_slack(qp, z),
            multipliers=np.asarray(sol.z) / self._rows,
        )
