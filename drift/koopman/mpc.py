"""Koopman-based MPC, Section 3.2: Problem 2 (33)-(34) in cvxpy, or Problem 3 (35) with Clarabel.

The prediction model is the DMDc model (26), dx(k+1) = A_D dx(k) + B_D du(k).
:class:`KoopmanMPC` solves, at each step, with ``solver``

* ``"cvxpy"``: Problem 2 written once in cvxpy with the measured state as a
  :class:`cvxpy.Parameter` (DPP, compiled once, re-solved with Clarabel;
  :mod:`drift.koopman.problem2`), or
* ``"clarabel"``: the condensed QP (35) of :func:`drift.koopman.qp.condensed_qp`,
  passed to Clarabel directly (:mod:`drift.koopman.problem3`).

The third solver, ``"daqp"``, is the real-time path
:class:`drift.koopman.daqp_mpc.DaqpKoopmanMPC`, which holds a ``KoopmanMPC`` as
its reference.  Without a terminal set and a terminal weight the controller is
the "MPC without terminal ingredients" of Figs. 12-15 (no (33f), no (34c)).

Two extensions leave the paper's controller unchanged when they are off:

* ``constraints="soft"``: the state box (33e) at tau = k+1..k+N-1 and X_f (33f) get
  slack variables with an exact l1 penalty (:mod:`drift.koopman.soft`); the input box
  (33d) stays hard, and a measured state outside Delta X_D is solved, not rejected.
  :meth:`KoopmanMPC.exact_penalty` calibrates the weights on a hard controller.
* ``solve(dx, target)``: a steady-state target with an additive model disturbance
  (:class:`~drift.control.base.Target`, for offset-free MPC): the model becomes
  dx(k+1) = A_D dx(k) + B_D du(k) + d, the cost is on dx - dx_s and du - du_s, and (34c),
  (33f) are centred on dx_s.  ``target=None`` is the paper's problem, solved exactly as
  without the extension.

Failures: a solve whose status is not optimal is never applied.  The result
has ``success=False`` and the documented fallback input: the next input of the
last successful plan while one is left (``fallback="previous_plan"``), else
K_D (dx - dx_s) + du_s saturated to Delta U_D (``fallback="saturated_feedback"``).

Numerics: the decision variables are the input deviations in kN
(:data:`~drift.control.base.INPUT_UNIT`), which brings the weights R (1e-5 per
N^2) and the state weights to comparable magnitudes; all inputs and outputs are in N.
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

__all__ = ["KOOPMAN_SOLVERS", "KoopmanSolver", "QPSolve", "KoopmanMPC", "clarabel_settings"]

KoopmanSolver = Literal["cvxpy", "clarabel", "daqp"]
"""Solvers of the Koopman-MPC: Problem 2 in cvxpy + Clarabel, Problem 3 with Clarabel, Problem 3 with DAQP."""

KOOPMAN_SOLVERS: tuple[str, ...] = ("cvxpy", "clarabel", "daqp")
"""The values of :data:`KoopmanSolver`, in that order."""


class KoopmanMPC:
    """Koopman-based MPC, Problem 2 (33)-(34) or Problem 3 (35), in deviation coordinates.

    Parameters
    ----------
    A_D : ndarray (3, 3)
        State matrix of the DMDc model (26).
    B_D : ndarray (3, 2)
        Input matrix of (26) (per N).
    Q : ndarray (3, 3)
        Stage state weight Q_bar of (34b) (eq. (39) in the paper), symmetric positive definite.
    R : ndarray (2, 2)
        Stage input weight R_bar of (34b) (per N^2), symmetric positive definite.
    horizon : int
        Prediction horizon N >= 1 (15 in the paper).
    state_set : Box
        Delta X_D of (44b) (m/s, rad/s, m/s).
    input_set : Box
        Delta U_D of (44a) (N).
    terminal_set : Polytope, optional
        X_f of (33f); omitted for the MPC without terminal ingredients.
    P : ndarray (3, 3), optional
        Terminal weight P_bar of (34c), symmetric positive definite; omitted means no terminal penalty.
    K : ndarray (2, 3), optional
        Gain of the fallback input K (dx - dx_s) + du_s (saturated to ``input_set``); zero if omitted.
    solver : {"cvxpy", "clarabel"}
        Problem 2 in cvxpy with Clarabel, or Problem 3 with Clarabel directly
        (``"daqp"`` is :class:`drift.koopman.daqp_mpc.DaqpKoopmanMPC`).
    clarabel : mapping, optional
        Clarabel settings (e.g. ``{"tol_gap_rel": 1e-10}``, checked by
        :func:`clarabel_settings`), used by both solvers.
    constraints : {"hard", "soft"}
        The paper's hard state and terminal constraints (default), or soft ones with the exact l1
        penalty ``penalty`` (:mod:`drift.koopman.soft`).
    penalty : SoftPenalty, optional
        Weights of the soft constraints; required for ``"soft"``, not allowed for ``"hard"``.

    Raises
    ------
    ValueError
        A matrix of the wrong shape, not finite or (Q, R, P) not positive
        definite; a horizon that is not an integer >= 1; sets of the wrong
        dimension; an unknown solver, constraint mode or Clarabel setting; a
        penalty missing for ``"soft"`` or given for ``"hard"``.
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
        """Problem 2 in cvxpy, written without target Parameters (the paper's) or with them, once each."""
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
        """Solve Problem 3 (35) with Clarabel for the measured deviation and a target.

        Parameters
        ----------
        dx : ndarray (3,)
            Measured deviation (m/s, rad/s, m/s).
        target : Target, optional
            Steady-state target and disturbance; None (or ``Target()``) for the paper's problem.

        Returns
        -------
        QPSolve
            With the row multipliers.  Status ``"infeasible_initial_state"`` (no solve) if dx lies
            outside Delta X_D and the constraints are hard.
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
        """Weights of an exact l1 penalty from the multipliers of this hard controller's Problem 3.

        Solves the hard Problem 3 (35) with Clarabel at each state and takes the largest
        multiplier of a state row ((33e) at k+1..k+N-1) and of a row of X_f (33f), in the
        relative units of :class:`~drift.control.base.SoftPenalty` (Problem 2 has the same
        multipliers: it is the same problem with the states kept).  A soft controller with these
        weights returns the hard solution wherever the hard problem is feasible and its
        multipliers are below the weights (:mod:`drift.koopman.soft`): at least at the given
        states, and, with ``factor`` > 1, at states whose multipliers are up to ``factor`` times
        the largest seen.  Infeasible states are skipped.

        Parameters
        ----------
        states : ndarray (M, 3)
            Measured deviations to calibrate on (m/s, rad/s, m/s), e.g. a sample of the states the
            controller will meet.
        factor : float
            Safety factor > 1 of :meth:`~drift.control.base.SoftPenalty.from_multipliers`.  Default: 2.
        floor : float
            Smallest multiplier assumed (cost units), > 0.  Default: 1.
        target : Target, optional
            The target the multipliers are computed for; None for the paper's problem.

        Returns
        -------
        SoftPenalty

        Raises
        ------
        ValueError
            A soft controller, ``states`` not a finite (M, 3) array, no state at which the hard
            problem is feasible, or bad ``factor``, ``floor``.
        """
        if self.penalty is not None:
            raise ValueError("exact_penalty needs the hard controller (constraints='hard'); this one is soft")

        def multipliers_at(dx: np.ndarray) -> np.ndarray | None:
            return self.solve_condensed(dx, target).multipliers

        return calibrate_penalty(self.qp, multipliers_at, states, factor, floor)

    # --------------------------------------------------------------- controller
    def reset(self) -> None:
        """Forget the stored plan (used by the fallback)."""
        self._plan, self._plan_index = None, 0

    def set_plan(self, plan: np.ndarray | None, index: int = 0) -> None:
        """Adopt ``plan`` as if this controller had found it ``index`` steps ago (for the fallback).

        Used by :class:`drift.koopman.daqp_mpc.DaqpKoopmanMPC`, which answers
        most steps itself and hands the others to this controller.

        Parameters
        ----------
        plan : ndarray (N, 2) or None
            Input deviations (N); None forgets the plan.
        index : int
            Which of its inputs was applied last (0: the first).

        Raises
        ------
        ValueError
            ``plan`` is not (N, 2).
        """
        if plan is not None and np.shape(plan) != (self.horizon, 2):
            raise ValueError(f"plan must have shape ({self.horizon}, 2), got {np.shape(plan)}")
        self._plan, self._plan_index = plan, int(index)

    @property
    def plan(self) -> tuple[np.ndarray | None, int]:
        """(last successful plan (N, 2) or None, index of its input applied last)."""
        return self._plan, self._plan_index

    def predict(self, dx: np.ndarray, du_plan: np.ndarray, target: Target | None = None) -> np.ndarray:
        """Predicted states of (26) under a plan (with the target's disturbance d per step).

        Parameters
        ----------
        dx : ndarray (3,)
            Initial deviation (m/s, rad/s, m/s).
        du_plan : ndarray (N, 2)
            Input deviations (N).
        target : Target, optional
            Its ``d`` is added at every step; None: d = 0.

        Returns
        -------
        ndarray (N+1, 3)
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
        """Documented fallback: next input of the last plan, else K (dx - dx_s) + du_s saturated to Delta U_D.

        Parameters
        ----------
        dx : ndarray (3,)
            Measured deviation (m/s, rad/s, m/s).
        target : Target, optional
            Steady-state target (dx_s, du_s); None: the origin.

        Returns
        -------
        (ndarray (2,), str)
            The input (N) and ``"previous_plan"`` or ``"saturated_feedback"``.
        """
        if self._plan is not None and self._plan_index + 1 < len(self._plan):
            self._plan_index += 1
            return self._plan[self._plan_index].copy(), "previous_plan"
        self._plan = None
        du = self.K @ dx if target is None else self.K @ (dx - target.dx) + target.du
        return np.clip(du, self.input_set.lb, self.input_set.ub), "saturated_feedback"

    def solve(self, dx: np.ndarray, target: Target | None = None) -> ControlResult:
        """First input du*(k) of the optimal plan for the measured deviation and target, or the fallback.

        Parameters
        ----------
        dx : ndarray (3,)
            Measured deviation (m/s, rad/s, m/s).
        target : Target, optional
            Steady-state target and model disturbance (offset-free MPC); None or ``Target()``:
            the paper's problem.

        Returns
        -------
        ControlResult
            ``slack`` is the largest slack of the plan (0 for hard constraints).

        Raises
        ------
        ValueError
            ``dx`` is not a finite 3-vector, or ``target`` is not a Target.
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
