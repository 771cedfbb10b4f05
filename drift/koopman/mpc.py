"""Koopman-based MPC, Section 3.2: Problem 2 (33)-(34) in cvxpy, or Problem 3 (35) with Clarabel.

The prediction model is the DMDc model (26), dx(k+1) = A_D dx(k) + B_D du(k).
:class:`KoopmanMPC` solves, at each step, with ``solver``

* ``"cvxpy"``: Problem 2 written once in cvxpy with the measured state as a
  :class:`cvxpy.Parameter` (DPP, compiled once, re-solved with Clarabel), or
* ``"clarabel"``: the condensed QP (35) of :func:`drift.koopman.qp.condensed_qp`,
  passed to Clarabel directly.

The third solver, ``"daqp"``, is the real-time path
:class:`drift.koopman.daqp_mpc.DaqpKoopmanMPC`, which holds a ``KoopmanMPC`` as
its reference.  Without a terminal set and a terminal weight the controller is
the "MPC without terminal ingredients" of Figs. 12-15 (no (33f), no (34c)).

Failures: a solve whose status is not optimal is never applied.  The result
has ``success=False`` and the documented fallback input: the next input of the
last successful plan while one is left (``fallback="previous_plan"``), else
K_D dx saturated to Delta U_D (``fallback="saturated_feedback"``).

Numerics: the decision variables are the input deviations in kN
(:data:`~drift.control.base.INPUT_UNIT`), which brings the weights R (1e-5 per
N^2) and the state weights to comparable magnitudes; all inputs and outputs are in N.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import clarabel
import numpy as np
import scipy.sparse as sp

from ..control.base import INPUT_UNIT, ControlResult
from ..control.validation import require_horizon, require_matrix, require_spd
from ..vehicle.constraints import Box
from .qp import condensed_qp
from .terminal_set import Polytope

__all__ = ["KOOPMAN_SOLVERS", "KoopmanSolver", "QPSolve", "KoopmanMPC", "clarabel_settings"]

KoopmanSolver = Literal["cvxpy", "clarabel", "daqp"]
"""Solvers of the Koopman-MPC: Problem 2 in cvxpy + Clarabel, Problem 3 with Clarabel, Problem 3 with DAQP."""

KOOPMAN_SOLVERS: tuple[str, ...] = ("cvxpy", "clarabel", "daqp")
"""The values of :data:`KoopmanSolver`, in that order."""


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
        Cost (34a) of the plan (``inf`` on failure).
    solver_time : float or None
        Time (s) the solver reported for itself (without cvxpy's layer); None if none.
    """

    success: bool
    status: str
    iterations: int
    plan: np.ndarray | None
    cost: float
    solver_time: float | None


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
        Gain of the fallback input K dx (saturated to ``input_set``); zero if omitted.
    solver : {"cvxpy", "clarabel"}
        Problem 2 in cvxpy with Clarabel, or Problem 3 with Clarabel directly
        (``"daqp"`` is :class:`drift.koopman.daqp_mpc.DaqpKoopmanMPC`).
    clarabel : mapping, optional
        Clarabel settings (e.g. ``{"tol_gap_rel": 1e-10}``, checked by
        :func:`clarabel_settings`), used by both solvers.

    Raises
    ------
    ValueError
        A matrix of the wrong shape, not finite or (Q, R, P) not positive
        definite; a horizon that is not an integer >= 1; sets of the wrong
        dimension; an unknown solver or Clarabel setting.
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
        self.horizon = require_horizon(horizon)
        if state_set.dim != 3 or input_set.dim != 2:
            raise ValueError(f"state_set must be 3-D and input_set 2-D, got {state_set.dim}, {input_set.dim}")
        self.state_set, self.input_set, self.terminal_set = state_set, input_set, terminal_set
        self.solver = solver
        self.clarabel = clarabel_settings(clarabel)
        self.qp = condensed_qp(
            self.A_D, self.B_D, self.Q, self.R, self.horizon, state_set, input_set, terminal_set, self.P
        )
        if solver == "cvxpy":
            self._build_problem2()
        self._plan: np.ndarray | None = None
        self._plan_index = 0

    # ---------------------------------------------------------------- problem 2
    def _build_problem2(self) -> None:
        import cvxpy as cp  # here, not at module level: the other solvers do not need it (import ~1 s)

        N, s = self.horizon, INPUT_UNIT
        x = cp.Variable((N + 1, 3), name="dx")
        v = cp.Variable((N, 2), name="du_kN")
        self.x0 = cp.Parameter(3, name="dx_k")
        Bs = self.B_D * s
        cons = [x[0] == self.x0]
        cons += [x[1:].T == self.A_D @ x[:-1].T + Bs @ v.T]  # (33b)
        tile = lambda a: np.tile(a, (N, 1))  # noqa: E731  (explicit shapes keep cvxpy's fast CPP backend)
        cons += [v >= tile(self.input_set.lb / s), v <= tile(self.input_set.ub / s)]  # (33d)
        cons += [x[:N] >= tile(self.state_set.lb), x[:N] <= tile(self.state_set.ub)]  # (33e), tau = k..k+N-1
        if self.terminal_set is not None:
            cons += [self.terminal_set.H @ x[N] <= self.terminal_set.b]  # (33f)
        Lq = np.linalg.cholesky(self.Q)
        cost = cp.sum_squares(x[:N] @ Lq) + cp.sum_squares(v @ np.linalg.cholesky(self.R * s * s))  # (34b)
        if self.P is not None:
            cost += cp.sum_squares(x[N] @ np.linalg.cholesky(self.P))  # (34c)
        self.problem = cp.Problem(cp.Minimize(cost), cons)
        if not self.problem.is_dpp():
            raise RuntimeError("Problem 2 is not DPP")
        self._x, self._v = x, v

    def _solve_problem2(self, dx: np.ndarray) -> QPSolve:
        import cvxpy as cp

        self.x0.value = dx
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
        return QPSolve(True, status, iters, self._v.value * INPUT_UNIT, float(self.problem.value), solver_time)

    # ---------------------------------------------------------------- problem 3
    def solve_condensed(self, dx: np.ndarray) -> QPSolve:
        """Solve Problem 3 (35) with Clarabel for the measured deviation.

        Parameters
        ----------
        dx : ndarray (3,)
            Measured deviation (m/s, rad/s, m/s).

        Returns
        -------
        QPSolve
            Status ``"infeasible_initial_state"`` (no solve) if dx lies outside Delta X_D.
        """
        dx = np.asarray(dx, float).reshape(3)
        if not self.state_set.contains(dx):
            return QPSolve(False, "infeasible_initial_state", 0, None, float("inf"), None)
        qp, s = self.qp, INPUT_UNIT
        # scaled variable V = U / s:  min V'(s^2 H)V - s G'V  s.t. s C V >= b  <=>  -s C V + slack = -b, slack >= 0
        Pm = sp.csc_matrix(np.triu(2.0 * s * s * qp.H))
        q = -s * qp.G(dx)
        rows = np.linalg.norm(qp.C, axis=1) * s  # unit-norm rows: input rows (~1e3) and state rows (~1e-3) alike
        Am = sp.csc_matrix(-s * qp.C / rows[:, None])
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        for key, value in self.clarabel.items():
            setattr(settings, key, value)
        solver = clarabel.DefaultSolver(Pm, q, Am, -qp.b(dx) / rows, [clarabel.NonnegativeConeT(Am.shape[0])], settings)
        sol = solver.solve()
        status = str(sol.status)
        if sol.status != clarabel.SolverStatus.Solved:
            return QPSolve(False, status, int(sol.iterations), None, float("inf"), float(sol.solve_time))
        U = np.asarray(sol.x) * s
        return QPSolve(
            True, status, int(sol.iterations), U.reshape(self.horizon, 2), qp.cost(U, dx), float(sol.solve_time)
        )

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

    def predict(self, dx: np.ndarray, du_plan: np.ndarray) -> np.ndarray:
        """Predicted states of (26) under a plan.

        Parameters
        ----------
        dx : ndarray (3,)
            Initial deviation (m/s, rad/s, m/s).
        du_plan : ndarray (N, 2)
            Input deviations (N).

        Returns
        -------
        ndarray (N+1, 3)
        """
        xs = [np.asarray(dx, float)]
        for u in du_plan:
            xs.append(self.A_D @ xs[-1] + self.B_D @ u)
        return np.array(xs)

    def fallback(self, dx: np.ndarray) -> tuple[np.ndarray, str]:
        """Documented fallback: next input of the last plan, else K dx saturated to Delta U_D.

        Parameters
        ----------
        dx : ndarray (3,)
            Measured deviation (m/s, rad/s, m/s).

        Returns
        -------
        (ndarray (2,), str)
            The input (N) and ``"previous_plan"`` or ``"saturated_feedback"``.
        """
        if self._plan is not None and self._plan_index + 1 < len(self._plan):
            self._plan_index += 1
            return self._plan[self._plan_index].copy(), "previous_plan"
        self._plan = None
        return np.clip(self.K @ dx, self.input_set.lb, self.input_set.ub), "saturated_feedback"

    def solve(self, dx: np.ndarray) -> ControlResult:
        """First input du*(k) of the optimal plan for the measured deviation, or the fallback.

        Parameters
        ----------
        dx : ndarray (3,)
            Measured deviation (m/s, rad/s, m/s).

        Returns
        -------
        ControlResult

        Raises
        ------
        ValueError
            ``dx`` is not a finite 3-vector.
        """
        dx = np.asarray(dx, dtype=float).reshape(3)
        if not np.all(np.isfinite(dx)):
            raise ValueError(f"state deviation dx must be finite, got {dx}")
        t0 = time.perf_counter()
        res = self._solve_problem2(dx) if self.solver == "cvxpy" else self.solve_condensed(dx)
        elapsed = time.perf_counter() - t0
        if res.success:
            self._plan, self._plan_index = res.plan, 0
            return ControlResult(
                du=res.plan[0].copy(),
                success=True,
                status=res.status,
                solve_time=elapsed,
                iterations=res.iterations,
                dx_pred=self.predict(dx, res.plan),
                du_pred=res.plan,
                cost=res.cost,
                solver_time=res.solver_time,
            )
        du, how = self.fallback(dx)
        return ControlResult.failed(du, how, res.status, elapsed, res.iterations, res.solver_time)

    def __repr__(self) -> str:
        term = "none" if self.terminal_set is None else f"X_f with {len(self.terminal_set.b)} rows"
        return f"KoopmanMPC(N={self.horizon}, terminal={term}, solver={self.solver!r})"
