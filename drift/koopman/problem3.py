"""Problem 3 (35) solved by Clarabel, hard or soft; :class:`QPSolve`, the outcome of one solve of Problem 2 or 3.

:class:`ClarabelProblem3` writes a :class:`~drift.koopman.condensed.CondensedQP` once in Clarabel's form: the variable
V = D^-1 z (inputs in kN, slacks unscaled) and the rows C z >= b scaled to unit length in their inputs, as
-C V + s = -b with s in the nonnegative cone; Clarabel's duals with that scaling divided out are the multipliers per
unit of each row that :meth:`drift.koopman.mpc.KoopmanMPC.exact_penalty` needs.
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
    """Clarabel settings as a dict, each name checked against ``clarabel.DefaultSettings`` (ValueError if unknown).

    Parameters
    ----------
    settings : mapping name -> value, optional
        E.g. ``{"tol_gap_rel": 1e-10}``; None: Clarabel's defaults.
    """
    out = dict(settings or {})
    known = {k for k in dir(clarabel.DefaultSettings()) if not k.startswith("_")}
    unknown = sorted(set(out) - known)
    if unknown:
        raise ValueError(f"unknown Clarabel settings {unknown}; known: {sorted(known)}")
    return out


@dataclass(frozen=True)
class QPSolve:
    """Outcome of one solve of Problem 2 or 3."""

    success: bool
    """The solver reported an optimal solution."""
    status: str
    """The solver's status."""
    iterations: int
    """Solver iterations."""
    plan: np.ndarray | None
    """Optimal input deviations du(k..k+N-1) (N, 2) in N; None on failure."""
    cost: float
    """Cost (34a) of the plan plus the penalty of soft constraints (``inf`` on failure)."""
    solver_time: float | None
    """Time (s) the solver reported for itself (without cvxpy's layer), or None."""
    slack: float = 0.0
    """Largest slack of the plan (units of :class:`~drift.control.base.SoftPenalty`); 0 when hard."""
    multipliers: np.ndarray | None = None
    """Multipliers (p,) of the rows C_i z >= b_i per unit of each row (Clarabel's Problem 3), or None."""


class ClarabelProblem3:
    """A condensed QP (35), hard or soft, in Clarabel's form; ``solve`` sets dx and the target.

    Parameters
    ----------
    qp : CondensedQP
        The problem (:func:`~drift.koopman.qp.condensed_qp`, or :func:`~drift.koopman.soft.soften`).
    settings : mapping, optional
        Clarabel settings, checked by :func:`clarabel_settings`.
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
        """Solve for the measured deviation and the target: plan, cost, largest slack and row multipliers on success.

        Parameters
        ----------
        dx, target : ndarray (3,), Target or None
            Measured deviation (finite, not checked) and the target (None: the paper's problem).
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
