"""Koopman-based MPC, Section 3.2: Problem 2 (33)-(34) in cvxpy, or Problem 3 (35) with Clarabel.

The prediction model is the DMDc model (26); states are deviations (m/s, rad/s, m/s), inputs N (kN inside the
solvers, so that R and Q have like sizes).  Soft constraints (:mod:`drift.koopman.soft`) and a steady-state target
(:class:`~drift.control.base.Target`) leave the paper's problem unchanged when off.  A solve that does not end optimal
is never applied: the result has ``success=False`` and the next input of the last plan (``"previous_plan"``), else
K_D (dx - dx_s) + du_s saturated to Delta U_D (``"saturated_feedback"``).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any, Literal

import numpy as np

from ..control.base import ConstraintMode, ControlResult, SoftPenalty, Target
from ..control.validation import require_horizon, require_matrix, require_spd
from ..vehicle.constraints import Box
from .problem2 import Problem2
from .problem3 import ClarabelProblem3, QPSolve, clarabel_settings
from .qp import condensed_qp
from .soft import calibrate_penalty, check_constraints, soften
from .terminal_set import Polytope

__all__ = ["KOOPMAN_SOLVERS", "KoopmanSolver", "KoopmanMPC"]

KoopmanSolver = Literal["cvxpy", "clarabel", "daqp"]
"""Solvers of the Koopman-MPC: Problem 2 in cvxpy, Problem 3 with Clarabel, Problem 3 with DAQP."""

KOOPMAN_SOLVERS: tuple[str, ...] = ("cvxpy", "clarabel", "daqp")
"""The values of :data:`KoopmanSolver`, in that order."""


class KoopmanMPC:
    """Koopman-based MPC, Problem 2 (33)-(34) or Problem 3 (35); without X_f and P_bar, that of Figs. 12-15.  Problem 3
    with DAQP is :class:`~drift.koopman.daqp_mpc.DaqpKoopmanMPC`.  ValueError for a bad argument, naming it.

    Parameters
    ----------
    A_D, B_D, Q, R : ndarray (3, 3), (3, 2), (3, 3), (2, 2)
        The DMDc model (26) and the stage weights Q_bar, R_bar of (34b) (R per N^2), symmetric positive definite.
    horizon, state_set, input_set : int, Box, Box
        N >= 1 (15 in the paper), Delta X_D (44b) and Delta U_D (44a).
    terminal_set, P, K : Polytope, ndarray (3, 3), ndarray (2, 3), optional
        X_f (33f), the terminal weight P_bar (34c) and the gain of the fallback.  Default: None (none, none, zero).
    solver : {"cvxpy", "clarabel"}
        Problem 2 in cvxpy (DPP, compiled once) or Problem 3, both solved by Clarabel.  Default: "cvxpy".
    clarabel : mapping, optional
        Clarabel settings, e.g. ``{"tol_gap_rel": 1e-10}``.  Default: Clarabel's.
    constraints, penalty : ConstraintMode, SoftPenalty
        ``"hard"`` (the paper's, default, no penalty) or ``"soft"`` with the weights ``penalty`` (required).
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
        K: np.ndarray | None = None,
        solver: Literal["cvxpy", "clarabel"] = "cvxpy",
        clarabel: Mapping[str, Any] | None = None,
        constraints: ConstraintMode = "hard",
        penalty: SoftPenalty | None = None,
    ) -> None:
        self.A_D = require_matrix("A_D", A_D, (3, 3))
        self.B_D = require_matrix("B_D", B_D, (3, 2))
        self.Q = require_spd("Q", Q, 3)
        self.R = require_spd("R", R, 2)
        self.P = None if P is None else require_spd("P", P, 3)
        self.K = np.zeros((2, 3)) if K is None else require_matrix("K", K, (2, 3))
        if solver not in ("cvxpy", "clarabel"):
            raise ValueError(
                f"KoopmanMPC solver must be one of ('cvxpy', 'clarabel'), got {solver!r} "
                "(solver 'daqp' is drift.koopman.daqp_mpc.DaqpKoopmanMPC)"
            )
        self.penalty = check_constraints(constraints, penalty)
        self.constraints: ConstraintMode = constraints
        self.horizon = require_horizon(horizon)
        if state_set.dim != 3 or input_set.dim != 2:
            raise ValueError(f"state_set must be 3-D and input_set 2-D, got {state_set.dim}, {input_set.dim}")
        self.state_set, self.input_set, self.terminal_set = state_set, input_set, terminal_set
        self.solver = solver
        self.clarabel = clarabel_settings(clarabel)
        qp = condensed_qp(self.A_D, self.B_D, self.Q, self.R, self.horizon, state_set, input_set, terminal_set, self.P)
        self.qp = qp if self.penalty is None else soften(qp, self.penalty)
        self._problem3: ClarabelProblem3 | None = None
        self._problem2: dict[bool, Problem2] = {}
        if solver == "cvxpy":
            self.problem = self._problem2_for(targeted=False).problem
        self._plan: np.ndarray | None = None
        self._plan_index = 0

    # ---------------------------------------------------------------- problems 2 and 3
    def _problem2_for(self, targeted: bool) -> Problem2:
        """Problem 2 without target Parameters (the paper's) or with them, each written once."""
        if targeted not in self._problem2:
            self._problem2[targeted] = Problem2(
                self.A_D,
                self.B_D,
                self.Q,
                self.R,
                self.horizon,
                self.state_set,
                self.input_set,
                self.terminal_set,
                self.P,
                penalty=self.penalty,
                targeted=targeted,
                clarabel=self.clarabel,
            )
        return self._problem2[targeted]

    def solve_condensed(self, dx: np.ndarray, target: Target | None = None) -> QPSolve:
        """Problem 3 (35) by Clarabel, with multipliers; dx outside Delta X_D when hard: ``"infeasible_initial_state"``.

        Parameters
        ----------
        dx, target : ndarray (3,), Target or None
            Measured deviation, and the steady-state target and disturbance (default None, the paper's problem).
        """
        dx = np.asarray(dx, float).reshape(3)
        if self.penalty is None and not self.state_set.contains(dx):
            return QPSolve(False, "infeasible_initial_state", 0, None, float("inf"), None)
        if self._problem3 is None:
            self._problem3 = ClarabelProblem3(self.qp, self.clarabel)
        return self._problem3.solve(dx, target)

    def exact_penalty(
        self, states: np.ndarray, factor: float = 2.0, floor: float = 1.0, target: Target | None = None
    ) -> SoftPenalty:
        """Exact l1 penalty weights from the largest multipliers of this hard controller's Problem 3 over the feasible
        ``states``, of a state row ((33e) at k+1..k+N-1) and of a row of X_f (33f), in the units of
        :class:`~drift.control.base.SoftPenalty`: a soft controller with these weights returns the hard solution
        wherever the hard multipliers are below ``factor`` times them.  ValueError for a soft controller, bad
        arguments, or no feasible state.

        Parameters
        ----------
        states : ndarray (M, 3)
            Deviations to calibrate on, e.g. a sample of the states the controller will meet.
        factor, floor : float
            As :meth:`~drift.control.base.SoftPenalty.from_multipliers`.  Default: 2, 1.
        target : Target, optional
            The target of the multipliers.  Default: None (the paper's problem).
        """
        if self.penalty is not None:
            raise ValueError("exact_penalty needs the hard controller (constraints='hard'); this one is soft")

        def multipliers_at(dx: np.ndarray) -> np.ndarray | None:
            return self.solve_condensed(dx, target).multipliers

        return calibrate_penalty(self.qp, multipliers_at, states, factor, floor)

    # --------------------------------------------------------------- controller
    def reset(self) -> None:
        """Forget the stored plan of the fallback."""
        self._plan, self._plan_index = None, 0

    def set_plan(self, plan: np.ndarray | None, index: int = 0) -> None:
        """Adopt a plan found ``index`` steps ago, for the fallback (as the DAQP controller hands over its plans).

        Parameters
        ----------
        plan, index : ndarray (N, 2) or None, int
            Input deviations (None forgets; ValueError for another shape) and the one applied last (default 0).
        """
        if plan is not None and np.shape(plan) != (self.horizon, 2):
            raise ValueError(f"plan must have shape ({self.horizon}, 2), got {np.shape(plan)}")
        self._plan, self._plan_index = plan, int(index)

    def predict(self, dx: np.ndarray, du_plan: np.ndarray, target: Target | None = None) -> np.ndarray:
        """States (N+1, 3) of (26) under ``du_plan`` (N, 2), with the target's disturbance d added at every step.

        Parameters
        ----------
        dx, du_plan, target : ndarray (3,), ndarray (N, 2), Target or None
            Initial deviation, input deviations, and the target (default None, d = 0).
        """
        xs = [np.asarray(dx, float)]
        if target is None or not np.any(target.d):
            for u in du_plan:
                xs.append(self.A_D @ xs[-1] + self.B_D @ u)
        else:
            for u in du_plan:
                xs.append(self.A_D @ xs[-1] + self.B_D @ u + target.d)
        return np.array(xs)

    def fallback(self, dx: np.ndarray, target: Target | None = None) -> tuple[np.ndarray, str]:
        """The fallback input (2,) and its kind, ``"previous_plan"`` or ``"saturated_feedback"`` (module docstring).

        Parameters
        ----------
        dx, target : ndarray (3,), Target or None
            Measured deviation, and the steady state (dx_s, du_s) of the feedback (default None, the origin).
        """
        if self._plan is not None and self._plan_index + 1 < len(self._plan):
            self._plan_index += 1
            return self._plan[self._plan_index].copy(), "previous_plan"
        self._plan = None
        du = self.K @ dx if target is None else self.K @ (dx - target.dx) + target.du
        return np.clip(du, self.input_set.lb, self.input_set.ub), "saturated_feedback"

    def solve(self, dx: np.ndarray, target: Target | None = None) -> ControlResult:
        """The first input du*(k) of the optimal plan, or the fallback; ``slack`` is the plan's largest slack.

        Parameters
        ----------
        dx, target : ndarray (3,), Target or None
            Measured deviation, finite, and the steady-state target and model disturbance (offset-free MPC), None and
            ``Target()`` for the paper's problem; ValueError for anything else.
        """
        dx = np.asarray(dx, dtype=float).reshape(3)
        if not np.all(np.isfinite(dx)):
            raise ValueError(f"state deviation dx must be finite, got {dx}")
        if target is not None and not isinstance(target, Target):
            raise ValueError(f"target must be a drift.control.base.Target or None, got {type(target).__name__}")
        target = None if target is None or target.is_zero else target
        problem2 = self._problem2_for(targeted=target is not None) if self.solver == "cvxpy" else None
        t0 = time.perf_counter()  # after writing Problem 2 with target Parameters, once, on the first target
        if problem2 is not None:
            res = problem2.solve(dx, target)
        elif target is None:
            res = self.solve_condensed(dx)
        else:
            res = self.solve_condensed(dx, target)
        elapsed = time.perf_counter() - t0
        if res.success:
            self._plan, self._plan_index = res.plan, 0
            return ControlResult(
                du=res.plan[0].copy(),
                success=True,
                status=res.status,
                solve_time=elapsed,
                iterations=res.iterations,
                dx_pred=self.predict(dx, res.plan, target),
                du_pred=res.plan,
                cost=res.cost,
                solver_time=res.solver_time,
                slack=res.slack,
            )
        du, how = self.fallback(dx, target)
        return ControlResult.failed(du, how, res.status, elapsed, res.iterations, res.solver_time)

    def __repr__(self) -> str:
        term = "none" if self.terminal_set is None else f"X_f with {len(self.terminal_set.b)} rows"
        soft = "" if self.penalty is None else f", constraints='soft', penalty={self.penalty}"
        return f"KoopmanMPC(N={self.horizon}, terminal={term}, solver={self.solver!r}{soft})"
