"""Problem 2 (33)-(34) in cvxpy, written once with the measured state as a Parameter (DPP) and solved by Clarabel.

With the same variables it also writes the soft state and terminal constraints of :mod:`drift.koopman.soft` (the
constraint at tau = k then dropped: dx is measured) and a target, whose Parameters dx_s, du_s and d enter affinely
(model + d, cost on dx - dx_s and du - du_s, (34c) and (33f) centred on dx_s).  The inputs are in kN.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ..control.base import INPUT_UNIT, SoftPenalty, Target
from ..vehicle.constraints import Box
from .problem3 import QPSolve, clarabel_settings
from .soft import SLACK_REGULARIZATION
from .terminal_set import Polytope

__all__ = ["Problem2"]


class Problem2:
    """Problem 2 (33)-(34) in cvxpy (DPP), hard or soft, with or without a target; RuntimeError if it is not DPP.

    Parameters
    ----------
    A_D, B_D, Q, R, horizon, state_set, input_set, terminal_set, P
        As :class:`~drift.koopman.mpc.KoopmanMPC`, which checks them.
    penalty : SoftPenalty, optional
        Weights of soft state and terminal constraints.  Default: None (hard, the paper's).
    targeted : bool
        Write the target Parameters.  Default: False (the paper's problem).
    clarabel : mapping, optional
        Clarabel settings (:func:`~drift.koopman.problem3.clarabel_settings`).
    """

    def __init__(
        self,
        A_D: np.ndarray,
        B_D: np.ndarray,
        Q: np.ndarray,
        R: np.ndarray,
        horizon: int,
        state_set: Box,
        input_set: Box,
        terminal_set: Polytope | None = None,
        P: np.ndarray | None = None,
        penalty: SoftPenalty | None = None,
        targeted: bool = False,
        clarabel: Mapping[str, Any] | None = None,
    ) -> None:
        import cvxpy as cp  # here, not at module level: only this solver needs cvxpy, which is slow to import

        self.clarabel, self.targeted, self.penalty = clarabel_settings(clarabel), bool(targeted), penalty
        N, s = horizon, INPUT_UNIT
        x = cp.Variable((N + 1, 3), name="dx")
        v = cp.Variable((N, 2), name="du_kN")
        self.x0 = cp.Parameter(3, name="dx_k")
        Bs = B_D * s
        ones = np.ones((N, 1))
        if targeted:
            self.xs, self.us, self.d = (cp.Parameter(k, name=nm) for k, nm in ((3, "dx_s"), (2, "du_s"), (3, "d")))
            e_x = x - np.ones((N + 1, 1)) @ cp.reshape(self.xs, (1, 3), order="C")
            e_v = v - ones @ cp.reshape(self.us / s, (1, 2), order="C")
            model = A_D @ x[:-1].T + Bs @ v.T + cp.reshape(self.d, (3, 1), order="C") @ ones.T
        else:
            e_x, e_v, model = x, v, A_D @ x[:-1].T + Bs @ v.T
        cons = [x[0] == self.x0]
        cons += [x[1:].T == model]  # (33b)
        tile = lambda a: np.tile(a, (N, 1))  # noqa: E731  (explicit shapes keep cvxpy's fast CPP backend)
        cons += [v >= tile(input_set.lb / s), v <= tile(input_set.ub / s)]  # (33d)
        penalties = []
        if penalty is None:
            cons += [x[:N] >= tile(state_set.lb), x[:N] <= tile(state_set.ub)]  # (33e), tau = k..k+N-1
        elif N > 1:  # (33e) at tau = k+1..k+N-1, one slack per bound pair in units of its half-width
            self._sx = cp.Variable((N - 1, 3), nonneg=True, name="s_x")
            half = np.tile(0.5 * (state_set.ub - state_set.lb), (N - 1, 1))
            cons += [x[1:N] >= tile(state_set.lb)[1:] - cp.multiply(half, self._sx)]
            cons += [x[1:N] <= tile(state_set.ub)[1:] + cp.multiply(half, self._sx)]
            penalties.append((penalty.state, self._sx))
        if terminal_set is not None:  # (33f)
            Hf, bf = terminal_set.H, terminal_set.b
            if penalty is None:
                cons += [Hf @ e_x[N] <= bf]
            else:  # one slack per row, in units of b_i
                self._sf = cp.Variable(len(bf), nonneg=True, name="s_f")
                cons += [Hf @ e_x[N] <= bf + cp.multiply(bf, self._sf)]
                penalties.append((penalty.terminal, self._sf))
        Lq = np.linalg.cholesky(Q)
        cost = cp.sum_squares(e_x[:N] @ Lq) + cp.sum_squares(e_v @ np.linalg.cholesky(R * s * s))  # (34b)
        if P is not None:
            cost += cp.sum_squares(e_x[N] @ np.linalg.cholesky(P))  # (34c)
        for weight, slack in penalties:  # the exact l1 penalty and its small quadratic term (drift.koopman.soft)
            cost += weight * cp.sum(slack) + 0.5 * SLACK_REGULARIZATION * weight * cp.sum_squares(slack)
        self._slacks = [sl for _, sl in penalties]
        self.problem = cp.Problem(cp.Minimize(cost), cons)
        if not self.problem.is_dpp():
            raise RuntimeError("Problem 2 is not DPP")
        self._x, self._v = x, v

    def solve(self, dx: np.ndarray, target: Target | None = None) -> QPSolve:
        """Solve for the measured deviation and the target.

        Parameters
        ----------
        dx, target : ndarray (3,), Target or None
            Measured deviation; target and disturbance, for a ``targeted`` problem only (else ValueError if non-zero).
        """
        import cvxpy as cp

        self.x0.value = dx
        if self.targeted:
            target = Target() if target is None else target
            self.xs.value, self.us.value, self.d.value = target.dx, target.du, target.d
        elif target is not None and not target.is_zero:
            raise ValueError("this Problem 2 was written without target Parameters (targeted=False)")
        try:
            self.problem.solve(solver="CLARABEL", warm_start=True, **self.clarabel)
        except cp.error.SolverError as exc:
            return QPSolve(False, f"solver_error: {exc}", 0, None, float("inf"), None)
        status = str(self.problem.status)
        stats = self.problem.solver_stats
        iters = int((stats.num_iters if stats else 0) or 0)
        solver_time = float(stats.solve_time) if stats and stats.solve_time is not None else None
        if status != cp.OPTIMAL or self._v.value is None:
            return QPSolve(False, status, iters, None, float("inf"), solver_time)
        slack = max([0.0] + [float(np.max(sl.value)) for sl in self._slacks if sl.size])
        return QPSolve(
            True, status, iters, self._v.value * INPUT_UNIT, float(self.problem.value), solver_time, slack=slack
        )
