"""Koopman-based MPC, Section 3.2: Problem 2 (33)-(34) and its condensed QP, Problem 3 (35).

The prediction model is the DMDc model (26), dx(k+1) = A_D dx(k) + B_D du(k).
:class:`KoopmanMPC` solves, at each step, either

* ``formulation="problem2"``: Problem 2 written once in cvxpy with the measured
  state as a :class:`cvxpy.Parameter` (DPP, compiled once, re-solved with
  Clarabel), or
* ``formulation="problem3"``: the condensed QP (35) of :func:`condensed_qp`,
  passed to Clarabel directly.

Without a terminal set and a terminal weight it is the "MPC without terminal
ingredients" of Figs. 12-15 (no (33f), no (34c)).

Failures: a solve whose status is not optimal is never applied.  The result
has ``success=False`` and the documented fallback input: the next input of the
last successful plan while one is left (``fallback="previous_plan"``), else
K_D dx saturated to Delta U_D (``fallback="saturated_feedback"``).

Numerics: the decision variables are the input deviations in kN
(``INPUT_SCALE``), which brings the weights R (1e-5 per N^2) and the state
weights to comparable magnitudes; all inputs and outputs are in N.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import clarabel
import numpy as np
import scipy.sparse as sp

from .constraints import Box
from .dmdc import DMDcModel, SnapshotData, fit_dmdc, generate_snapshots
from .model import VehicleModel
from .scenarios import KOOPMAN_REFERENCE, PAPER_HORIZON, PAPER_KAPPA, PAPER_Q, PAPER_R, reference_system
from .simulation import ControlResult, LinearFeedback
from .terminal import TerminalIngredients, lqr_terminal
from .terminal_set import Polytope, box_polytope, maximal_admissible_set
from .transformed import TransformedSystem

__all__ = [
    "INPUT_SCALE", "CondensedQP", "condensed_qp", "KoopmanMPC",
    "PAPER_Q", "PAPER_R", "PAPER_KAPPA", "PAPER_HORIZON", "KOOPMAN_REFERENCE",
    "koopman_reference_system", "KoopmanDesign", "design_koopman_mpc",
]

INPUT_SCALE = 1000.0
"""Newtons per unit of the internal decision variable (kN)."""


def _as_matrix(name: str, M, shape: tuple[int, int]) -> np.ndarray:
    M = np.asarray(M, dtype=float)
    if M.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {M.shape}")
    if not np.all(np.isfinite(M)):
        raise ValueError(f"{name} has non-finite entries")
    return M


@dataclass(frozen=True)
class CondensedQP:
    """Problem 3, eq. (35): minimize U'H U - G(dx)'U subject to C U >= b(dx).

    U stacks the N inputs du(k), ..., du(k+N-1) (N each).  With the stacked
    prediction X = S_x dx + S_u U of (26) (X = [dx(k+1); ...; dx(k+N)]),

    * H = S_u' Q_bar S_u + R_bar,             (Q_bar = diag(Q,...,Q,P), R_bar = diag(R,...,R))
    * G(dx) = G_x dx,  G_x = -2 S_u' Q_bar S_x,
    * C U >= b(dx) = b_0 + b_x dx collects the input box (33d), the state box
      (33e) at k+1..k+N-1 and the terminal set (33f).

    The constant term dx'(Q + S_x' Q_bar S_x) dx is ``cost_x``; the cost of
    Problem 2 equals U'HU - G'U + dx' cost_x dx.  The state constraint at
    tau = k is on dx itself: ``state_set`` is kept to check it.
    """

    H: np.ndarray
    G_x: np.ndarray
    C: np.ndarray
    b_0: np.ndarray
    b_x: np.ndarray
    S_x: np.ndarray
    S_u: np.ndarray
    cost_x: np.ndarray
    horizon: int
    state_set: Box

    def G(self, dx: np.ndarray) -> np.ndarray:
        """G_QP(k+1|k) of (35a) for the measured deviation dx (3,)."""
        return self.G_x @ np.asarray(dx, float)

    def b(self, dx: np.ndarray) -> np.ndarray:
        """b_QP(k+1|k) of (35b) for the measured deviation dx (3,)."""
        return self.b_0 + self.b_x @ np.asarray(dx, float)

    def cost(self, U: np.ndarray, dx: np.ndarray) -> float:
        """Cost (34a) of the stacked input U for the initial deviation dx."""
        U, dx = np.asarray(U, float).reshape(-1), np.asarray(dx, float)
        return float(U @ self.H @ U - self.G(dx) @ U + dx @ self.cost_x @ dx)


def condensed_qp(
    A_D: np.ndarray,
    B_D: np.ndarray,
    Q: np.ndarray,
    R: np.ndarray,
    horizon: int,
    state_set: Box,
    input_set: Box,
    terminal_set: Polytope | None = None,
    P: np.ndarray | None = None,
) -> CondensedQP:
    """Matrices H_QP, G_QP, C_QP, b_QP of Problem 3 (35), derived from Problem 2 (33)-(34).

    Parameters as for :class:`KoopmanMPC`; ``P=None`` drops the terminal
    penalty (34c), ``terminal_set=None`` drops (33f).
    """
    n, m = np.asarray(A_D).shape[0], np.asarray(B_D).shape[1]
    A = _as_matrix("A_D", A_D, (n, n))
    B = _as_matrix("B_D", B_D, (n, m))
    Q = _as_matrix("Q", Q, (n, n))
    R = _as_matrix("R", R, (m, m))
    N = int(horizon)
    if N < 1:
        raise ValueError(f"horizon N must be >= 1, got {horizon}")
    P = np.zeros((n, n)) if P is None else _as_matrix("P", P, (n, n))
    # prediction dx(k+i) = A^i dx + sum_{j<i} A^(i-1-j) B du(k+j), i = 1..N
    powers = [np.eye(n)]
    for _ in range(N):
        powers.append(A @ powers[-1])
    S_x = np.vstack(powers[1:])
    S_u = np.zeros((N * n, N * m))
    for i in range(1, N + 1):
        for j in range(i):
            S_u[(i - 1) * n:i * n, j * m:(j + 1) * m] = powers[i - 1 - j] @ B
    Q_bar = np.kron(np.eye(N), Q)
    Q_bar[-n:, -n:] = P
    R_bar = np.kron(np.eye(N), R)
    H = S_u.T @ Q_bar @ S_u + R_bar
    H = 0.5 * (H + H.T)
    G_x = -2.0 * S_u.T @ Q_bar @ S_x
    cost_x = Q + S_x.T @ Q_bar @ S_x
    # constraints in the form C U >= b_0 + b_x dx
    rows_C, rows_b0, rows_bx = [], [], []
    U_poly = box_polytope(input_set)  # Hu du <= bu for each stage
    rows_C.append(-np.kron(np.eye(N), U_poly.H))
    rows_b0.append(-np.tile(U_poly.b, N))
    rows_bx.append(np.zeros((N * len(U_poly.b), n)))
    X_poly = box_polytope(state_set)
    for i in range(1, N):  # (33e) at tau = k+1 .. k+N-1
        Si_x, Si_u = S_x[(i - 1) * n:i * n], S_u[(i - 1) * n:i * n]
        rows_C.append(-X_poly.H @ Si_u)
        rows_b0.append(-X_poly.b)
        rows_bx.append(X_poly.H @ Si_x)
    if terminal_set is not None:  # (33f)
        if terminal_set.dim != n:
            raise ValueError(f"terminal set has dimension {terminal_set.dim}, expected {n}")
        SN_x, SN_u = S_x[-n:], S_u[-n:]
        rows_C.append(-terminal_set.H @ SN_u)
        rows_b0.append(-terminal_set.b)
        rows_bx.append(terminal_set.H @ SN_x)
    return CondensedQP(H=H, G_x=G_x, C=np.vstack(rows_C), b_0=np.concatenate(rows_b0), b_x=np.vstack(rows_bx),
                       S_x=S_x, S_u=S_u, cost_x=cost_x, horizon=N, state_set=state_set)


class KoopmanMPC:
    """Koopman-based MPC, Problem 2 (33)-(34) or Problem 3 (35), in deviation coordinates.

    Parameters
    ----------
    A_D, B_D : ndarray (3, 3), (3, 2)
        DMDc model (26).
    Q, R : ndarray (3, 3), (2, 2)
        Weights Q_bar, R_bar of (34b) (eq. (39) in the paper).
    horizon : int
        Prediction horizon N (15).
    state_set, input_set : Box
        Delta X_D and Delta U_D of (44) (m/s, rad/s, m/s; N).
    terminal_set : Polytope, optional
        X_f of (33f); omitted for the MPC without terminal ingredients.
    P : ndarray (3, 3), optional
        Terminal weight P_bar of (34c); omitted means no terminal penalty.
    K : ndarray (2, 3), optional
        Gain of the fallback input K dx (saturated to ``input_set``); zero if omitted.
    solver : str
        cvxpy solver name for Problem 2 ("CLARABEL").
    formulation : {"problem2", "problem3"}
        Which of the two equivalent problems to solve.
    solver_options : dict, optional
        Clarabel settings (e.g. ``{"tol_gap_rel": 1e-10}``), used by both formulations.
    """

    def __init__(self, A_D: np.ndarray, B_D: np.ndarray, Q: np.ndarray, R: np.ndarray, horizon: int,
                 state_set: Box, input_set: Box, terminal_set: Polytope | None = None, P: np.ndarray | None = None,
                 K: np.ndarray | None = None, solver: str = "CLARABEL", formulation: str = "problem2",
                 solver_options: dict | None = None) -> None:
        self.A_D = _as_matrix("A_D", A_D, (3, 3))
        self.B_D = _as_matrix("B_D", B_D, (3, 2))
        self.Q = _as_matrix("Q", Q, (3, 3))
        self.R = _as_matrix("R", R, (2, 2))
        self.P = None if P is None else _as_matrix("P", P, (3, 3))
        self.K = np.zeros((2, 3)) if K is None else _as_matrix("K", K, (2, 3))
        if formulation not in ("problem2", "problem3"):
            raise ValueError(f"formulation must be 'problem2' or 'problem3', got {formulation!r}")
        if int(horizon) < 1:
            raise ValueError(f"horizon N must be >= 1, got {horizon}")
        if state_set.dim != 3 or input_set.dim != 2:
            raise ValueError(f"state_set must be 3-D and input_set 2-D, got {state_set.dim}, {input_set.dim}")
        self.horizon = int(horizon)
        self.state_set, self.input_set, self.terminal_set = state_set, input_set, terminal_set
        self.solver, self.formulation = solver, formulation
        self.solver_options = dict(solver_options or {})
        self.qp = condensed_qp(self.A_D, self.B_D, self.Q, self.R, self.horizon, state_set, input_set, terminal_set, self.P)
        if formulation == "problem2":
            self._build_problem2()
        self._plan: np.ndarray | None = None
        self._plan_index = 0
        self.last_solver_time: float | None = None
        """Time (s) the solver reported for its last solve (Clarabel's own, without cvxpy's layer); None if none."""

    # ---------------------------------------------------------------- problem 2
    def _build_problem2(self) -> None:
        import cvxpy as cp  # here, not at module level: the other formulations do not need it (import ~1 s)

        N, s = self.horizon, INPUT_SCALE
        x = cp.Variable((N + 1, 3), name="dx")
        v = cp.Variable((N, 2), name="du_kN")
        self.x0 = cp.Parameter(3, name="dx_k")
        Bs = self.B_D * s
        cons = [x[0] == self.x0]
        cons += [x[1:].T == self.A_D @ x[:-1].T + Bs @ v.T]                           # (33b)
        tile = lambda a: np.tile(a, (N, 1))  # noqa: E731  (explicit shapes keep cvxpy's fast CPP backend)
        cons += [v >= tile(self.input_set.lb / s), v <= tile(self.input_set.ub / s)]   # (33d)
        cons += [x[:N] >= tile(self.state_set.lb), x[:N] <= tile(self.state_set.ub)]   # (33e), tau = k..k+N-1
        if self.terminal_set is not None:
            cons += [self.terminal_set.H @ x[N] <= self.terminal_set.b]                # (33f)
        Lq = np.linalg.cholesky(self.Q)
        cost = cp.sum_squares(x[:N] @ Lq) + cp.sum_squares(v @ np.linalg.cholesky(self.R * s * s))  # (34b)
        if self.P is not None:
            cost += cp.sum_squares(x[N] @ np.linalg.cholesky(self.P))                 # (34c)
        self.problem = cp.Problem(cp.Minimize(cost), cons)
        if not self.problem.is_dpp():
            raise RuntimeError("Problem 2 is not DPP")
        self._x, self._v = x, v

    def _solve_problem2(self, dx: np.ndarray) -> tuple[bool, str, int, np.ndarray | None, float]:
        import cvxpy as cp

        self.x0.value = dx
        self.last_solver_time = None
        try:
            self.problem.solve(solver=self.solver, warm_start=True, **self.solver_options)
        except cp.error.SolverError as exc:
            return False, f"solver_error: {exc}", 0, None, float("inf")
        status = str(self.problem.status)
        stats = self.problem.solver_stats
        iters = stats.num_iters if stats else 0
        self.last_solver_time = float(stats.solve_time) if stats and stats.solve_time is not None else None
        if status != cp.OPTIMAL or self._v.value is None:
            return False, status, int(iters or 0), None, float("inf")
        return True, status, int(iters or 0), self._v.value * INPUT_SCALE, float(self.problem.value)

    # ---------------------------------------------------------------- problem 3
    def solve_condensed(self, dx: np.ndarray) -> tuple[bool, str, int, np.ndarray | None, float]:
        """Solve Problem 3 (35) with Clarabel: (success, status, iterations, U (N, 2) in N, cost (34a)).

        Clarabel's own solve time (s) is left in ``last_solver_time``.
        """
        dx = np.asarray(dx, float).reshape(3)
        self.last_solver_time = None
        if not self.state_set.contains(dx):
            return False, "infeasible_initial_state", 0, None, float("inf")
        qp, s = self.qp, INPUT_SCALE
        # scaled variable V = U / s:  min V'(s^2 H)V - s G'V  s.t. s C V >= b  <=>  -s C V + slack = -b, slack >= 0
        Pm = sp.csc_matrix(np.triu(2.0 * s * s * qp.H))
        q = -s * qp.G(dx)
        rows = np.linalg.norm(qp.C, axis=1) * s  # unit-norm rows: input rows (~1e3) and state rows (~1e-3) alike
        Am = sp.csc_matrix(-s * qp.C / rows[:, None])
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        for key, value in self.solver_options.items():
            setattr(settings, key, value)
        solver = clarabel.DefaultSolver(Pm, q, Am, -qp.b(dx) / rows, [clarabel.NonnegativeConeT(Am.shape[0])], settings)
        sol = solver.solve()
        self.last_solver_time = float(sol.solve_time)
        status = str(sol.status)
        if sol.status != clarabel.SolverStatus.Solved:
            return False, status, int(sol.iterations), None, float("inf")
        U = np.asarray(sol.x) * s
        return True, status, int(sol.iterations), U.reshape(self.horizon, 2), qp.cost(U, dx)

    # --------------------------------------------------------------- controller
    def reset(self) -> None:
        """Forget the stored plan (used by the fallback)."""
        self._plan, self._plan_index = None, 0

    def predict(self, dx: np.ndarray, du_plan: np.ndarray) -> np.ndarray:
        """Predicted states (N+1, 3) of (26) under a plan (N, 2)."""
        xs = [np.asarray(dx, float)]
        for u in du_plan:
            xs.append(self.A_D @ xs[-1] + self.B_D @ u)
        return np.array(xs)

    def fallback(self, dx: np.ndarray) -> tuple[np.ndarray, str]:
        """Documented fallback: next input of the last plan, else K dx saturated to Delta U_D."""
        if self._plan is not None and self._plan_index + 1 < len(self._plan):
            self._plan_index += 1
            return self._plan[self._plan_index].copy(), "previous_plan"
        self._plan = None
        return np.clip(self.K @ dx, self.input_set.lb, self.input_set.ub), "saturated_feedback"

    def solve(self, dx: np.ndarray) -> ControlResult:
        """First input du*(k) of the optimal plan for the measured deviation dx (3,), or the fallback."""
        dx = np.asarray(dx, dtype=float).reshape(3)
        if not np.all(np.isfinite(dx)):
            raise ValueError(f"state deviation dx must be finite, got {dx}")
        t0 = time.perf_counter()
        if self.formulation == "problem2":
            ok, status, iters, plan, cost = self._solve_problem2(dx)
        else:
            ok, status, iters, plan, cost = self.solve_condensed(dx)
        elapsed = time.perf_counter() - t0
        if ok:
            self._plan, self._plan_index = plan, 0
            return ControlResult(du=plan[0].copy(), success=True, status=status, solve_time=elapsed, iterations=iters,
                                 dx_pred=self.predict(dx, plan), du_pred=plan, cost=cost,
                                 solver_time=self.last_solver_time)
        du, how = self.fallback(dx)
        return ControlResult(du=du, success=False, status=status, solve_time=elapsed, iterations=iters, fallback=how,
                             solver_time=self.last_solver_time)


# ------------------------------------------------------------------- design
def koopman_reference_system(model: VehicleModel | None = None) -> TransformedSystem:
    """Transformed system (15) at the delta_f = -10 deg, v_x = 30 m/s drift equilibrium (43)."""
    return reference_system(KOOPMAN_REFERENCE, model)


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
        Weights (39); ``horizon`` is N.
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

    def controller(self, terminal: bool = True, formulation: str = "problem2", solver_options: dict | None = None) -> KoopmanMPC:
        """A fresh Koopman-MPC (``terminal=True``) or the MPC without (33f) and (34c).

        ``formulation="daqp"`` gives the real-time path of :mod:`drift.kmpc_daqp`
        (Problem 3 with DAQP; ``solver_options`` then set its Clarabel reference path).
        """
        if formulation == "daqp":
            from .kmpc_daqp import daqp_controller
            return daqp_controller(self, terminal, solver_options)
        return KoopmanMPC(self.dmdc.A_D, self.dmdc.B_D, self.Q, self.R, self.horizon, self.state_set, self.input_set,
                          terminal_set=self.terminal_set if terminal else None,
                          P=self.terminal.P if terminal else None, K=self.terminal.K, formulation=formulation,
                          solver_options=solver_options)

    def lqr(self) -> LinearFeedback:
        """Unconstrained LQR dU = K_D dx of Fig. 18."""
        return LinearFeedback(self.terminal.K)


def design_koopman_mpc(
    system: TransformedSystem | None = None,
    seed: int = 0,
    rank: int | None = None,
    n_trajectories: int = 200,
    n_snapshots: int = 80,
    input_mode: str = "per_step",
    Q: np.ndarray = PAPER_Q,
    R: np.ndarray = PAPER_R,
    kappa: float = PAPER_KAPPA,
    horizon: int = PAPER_HORIZON,
    symmetric_sets: bool = False,
) -> KoopmanDesign:
    """Data (Section 4.2) -> DMDc (27)-(32) -> K_D, P_bar (23) -> X_f (C3)-(C5), with the paper's settings.

    Parameters
    ----------
    system : TransformedSystem, optional
        Defaults to :func:`koopman_reference_system`.
    seed : int
        Seed of the training data.
    rank : int, optional
        DMDc truncation p~; default full rank 5 (see notebook 06 for why not 3).
    symmetric_sets : bool
        Use the symmetric boxes of Remark 4 for Delta X_D, Delta U_D instead
        of (44).  Default False: the maximal admissible set needs no symmetry.
    """
    system = koopman_reference_system() if system is None else system
    data = generate_snapshots(system, n_trajectories, n_snapshots, seed=seed, input_mode=input_mode)
    dmdc = fit_dmdc(data.X, data.Xp, data.U, rank=rank)
    ti = lqr_terminal(dmdc.A_D, dmdc.B_D, Q, R, kappa)
    xs, us = system.state_set, system.input_set
    if symmetric_sets:
        xs, us = xs.symmetric(), us.symmetric()
    X_f = maximal_admissible_set(ti.A_k, ti.K, xs, us)
    return KoopmanDesign(system, data, dmdc, ti, xs, us, X_f, np.asarray(Q, float), np.asarray(R, float), int(horizon))
