"""Problem 2 (33)-(34) in cvxpy: written once with the measured state as a Parameter (DPP), solved by Clarabel.

:class:`Problem2` is the modelling-layer route to the Koopman-MPC, the one the figures use.
Besides the paper's problem it writes the two extensions of :class:`~drift.koopman.mpc.KoopmanMPC`
with the same variables:

* soft constraints (``penalty`` given): slack variables on the state bound pairs at
  tau = k+1..k+N-1 and on the rows of X_f, in the relative units and with the cost of
  :mod:`drift.koopman.soft` (the state constraint at tau = k is then dropped: dx is measured);
* a target (``targeted=True``): Parameters dx_s, du_s, d; the model (26) gets + d, the stage
  cost is on dx - dx_s and du - du_s, (34c) and (33f) are centred on dx_s.  All enter
  affinely, so the problem stays DPP and is compiled once.

The decision variables are the input deviations in kN (:data:`~drift.control.base.INPUT_UNIT`).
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
    """Problem 2 (33)-(34) in cvxpy (DPP), hard or soft, with or without a target.

    Parameters
    ----------
    A_D : ndarray (3, 3)
        State matrix of (26).
    B_D : ndarray (3, 2)
        Input matrix of (26) (per N).
    Q, R : ndarray (3, 3), (2, 2)
        Weights of (34b) (R per N^2), symmetric positive definite (checked by the caller).
    horizon : int
        N >= 1.
    state_set, input_set : Box
        Delta X_D (44b), Delta U_D (44a).
    terminal_set : Polytope, optional
        X_f of (33f).
    P : ndarray (3, 3), optional
        Terminal weight of (34c).
    penalty : SoftPenalty, optional
        Soft state and terminal constraints with these weights; None: hard, as in the paper.
    targeted : bool
        Write the target Parameters (dx_s, du_s, d); False: the paper's problem, without them.
    clarabel : mapping, optional
        Clarabel settings (:func:`~drift.koopman.problem3.clarabel_settings`).

    Raises
    ------
    RuntimeError
        The problem is not DPP (a modelling error).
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
        import cvxpy as cp  # here, not at module level: the other solvers do not need it (import ~1 s)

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
        dx : ndarray (3,)
            Measured deviation (m/s, rad/s, m/s).
        target : Target, optional
            Steady-state target and disturbance; only for a ``targeted`` problem (None: zero).

        Returns
        -------
        QPSolve

        Raises
        ------
        ValueError
            A non-zero target for a problem written without target Parameters.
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
