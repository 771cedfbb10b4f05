"""Quasi-infinite-horizon NMPC, Problem 1, eqs. (18)-(19), with CasADi and IPOPT.

:class:`NMPC` builds the nonlinear program once, with the measured state
deviation dx(k) as a parameter, and solves it at every sampling instant:

* multiple shooting on the RK4 transformed map f~ of (15)
  (:attr:`drift.transformed.TransformedSystem.casadi_step`), decision
  variables dx(0..N) and dU(0..N-1), dynamics (18b) and initial condition
  (18c) as equality constraints;
* input constraints (18d) dU in Delta U (17a) and state constraints (18e)
  dx in Delta X (17b) for tau = k..k+N-1, as simple bounds;
* with terminal ingredients (:mod:`drift.terminal`): terminal constraint
  (18f) dx(N)'P dx(N) <= alpha and terminal penalty (19c);
* cost (19): sum dx'Q dx + dU'R dU (+ dx(N)'P dx(N)).

Variables are scaled (forces by 1e3 N) so that IPOPT sees O(1) numbers.
Each solve is warm-started from the previous plan shifted by one step.

Failure policy (documented, never silent): if IPOPT does not report
success, or the measured state lies outside Delta X, :meth:`NMPC.solve`
returns ``success=False`` with the IPOPT status and applies the **fallback**:
the next input of the last successful plan, shifted by the number of steps
since that plan (``fallback="shifted_plan"``); once that plan is used up, the
LQR input K dx saturated to Delta U (``fallback="lqr_saturated"``), with K
the terminal gain or, without terminal ingredients, the LQR gain of the
linearization (22) for the same Q and R.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any, Mapping, Sequence

import casadi as ca
import numpy as np

from .constraints import Box
from .simulation import ClosedLoopResult, ControlResult
from .terminal import TerminalIngredients, _require_spd, lqr_terminal
from .transformed import TransformedSystem

__all__ = ["NMPC", "deviation_vector", "FeasibilityResult", "feasibility_scan", "min_feasible_horizon", "reachable_terminal_value",
           "run_verdict"]

_X_SCALE = np.array([1.0, 0.1, 1.0])   # m/s, rad/s, m/s
_U_SCALE = np.array([1e3, 1e3])        # N

_IPOPT_DEFAULTS: dict[str, Any] = {
    "ipopt.print_level": 0,
    "print_time": False,
    "ipopt.sb": "yes",
    "ipopt.max_iter": 200,
    "ipopt.tol": 1e-8,
    "record_time": True,  # IPOPT's own time, ControlResult.solver_time
}


def deviation_vector(dx: Any) -> np.ndarray:
    """dx as a float 3-vector (m/s, rad/s, m/s); ValueError if it is not a finite 3-vector."""
    dx = np.asarray(dx, dtype=float)
    if dx.shape != (3,) or not np.all(np.isfinite(dx)):
        raise ValueError(f"state deviation dx must be a finite 3-vector, got {dx!r}")
    return dx


class NMPC:
    """NMPC of Problem 1 for any equilibrium, horizon and weights.

    Parameters
    ----------
    system : TransformedSystem
        Prediction model f~ (15), its reference and its sets Delta X, Delta U.
    Q : ndarray (3, 3)
        State weight of (19b), symmetric positive definite.
    R : ndarray (2, 2)
        Input weight of (19b) (1/N^2 units), symmetric positive definite.
    horizon : int
        Prediction horizon N >= 1.
    terminal : TerminalIngredients, optional
        Terminal penalty P (19c) and gain K; if given, ``alpha`` is required
        and the terminal constraint (18f) is imposed.
    alpha : float, optional
        Level of the terminal region Omega (24); only with ``terminal``.
    solver : str
        CasADi ``nlpsol`` plugin; ``"ipopt"`` is the reference.
    solver_options : mapping, optional
        Options merged over the defaults (``ipopt.print_level`` 0,
        ``print_time`` False, ``ipopt.max_iter`` 200, ``ipopt.tol`` 1e-8).
    warm_start : bool
        Start each solve from the previous plan shifted by one step (primal
        warm start; the last input is K dx(N) with terminal ingredients, else
        repeated).  After a failed solve the next one starts cold, from the
        saturated LQR feedback simulated over the horizon.
    input_margin : float
        Relative tightening of U (12a) in the NLP: |F_yf| <= (1 - margin) mu F_zf
        and |F_xr| <= (1 - margin) mu F_zr.  At the friction limits the inverse
        tire (5a) and the friction circle (4c) have infinite derivatives, which
        IPOPT cannot use; 1e-3 (7 N and 6 N) keeps them finite.  Applies to
        symmetric U centred at 0, as (12a).
    smooth_rear_clip : bool
        If the system's model uses the ``"clip"`` reading of (4c), predict
        with ``"smooth_clip"`` (corners rounded over 100 N, see
        :mod:`drift.tire`): IPOPT's Newton steps stall on the kink of the
        exact clip (measured: no convergence in 1000 iterations from the
        paper's initial state, while the smooth one mostly converges in < 30).  The
        prediction map is shifted so that f~(0, 0) = 0 exactly (A1); the
        plant and the reference are unchanged.

    Raises
    ------
    ValueError
        horizon < 1, Q or R of the wrong shape or not positive definite,
        ``terminal`` without ``alpha`` (or the reverse), alpha <= 0.
    """

    def __init__(
        self,
        system: TransformedSystem,
        Q: np.ndarray,
        R: np.ndarray,
        horizon: int,
        terminal: TerminalIngredients | None = None,
        alpha: float | None = None,
        solver: str = "ipopt",
        solver_options: Mapping[str, Any] | None = None,
        warm_start: bool = True,
        input_margin: float = 1e-3,
        smooth_rear_clip: bool = True,
    ) -> None:
        if not isinstance(system, TransformedSystem):
            raise ValueError(f"system must be a TransformedSystem, got {type(system).__name__}")
        if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or horizon < 1:
            raise ValueError(f"horizon must be an integer >= 1, got {horizon!r}")
        self.system = system
        self.Q = _require_spd("Q", Q, 3)
        self.R = _require_spd("R", R, 2)
        self.N = int(horizon)
        if (terminal is None) != (alpha is None):
            raise ValueError(f"terminal ingredients and alpha go together: got terminal={terminal is not None}, "
                             f"alpha={alpha!r}")
        if alpha is not None and not (np.isfinite(alpha) and alpha > 0):
            raise ValueError(f"alpha must be > 0, got {alpha!r}")
        self.terminal = terminal
        self.alpha = None if alpha is None else float(alpha)
        self.solver_name = solver
        self.warm_start = bool(warm_start)
        self.smooth_rear_clip = bool(smooth_rear_clip)
        user = dict(solver_options or {})
        self.options = {**_IPOPT_DEFAULTS, **user} if solver == "ipopt" else user
        if not 0.0 <= input_margin < 0.1:
            raise ValueError(f"input_margin must lie in [0, 0.1), got {input_margin!r}")
        self.input_margin = float(input_margin)
        self._X = system.state_set
        self._U = system.input_set
        # Delta U (17a) of the NLP: U shrunk by input_margin around its centre, then shifted.
        shrink = 1.0 - input_margin
        u_abs = Box(shrink * (self._U.lb + system.u_ref), shrink * (self._U.ub + system.u_ref), self._U.names)
        self._U_nlp = u_abs.shifted(system.u_ref)
        if terminal is not None:
            self.K = np.asarray(terminal.K, dtype=float)
        else:
            A, B = system.linearize()
            self.K = lqr_terminal(A, B, self.Q, self.R).K
        self._build()
        self.reset()

    # ----------------------------------------------------------------- NLP
    @property
    def state_box(self) -> Box:
        """Delta X (17b) imposed on dx(k..k+N-1) (m/s, rad/s, m/s)."""
        return self._X

    @property
    def input_box(self) -> Box:
        """Delta U (17a) of the NLP, tightened by ``input_margin`` (N)."""
        return self._U_nlp

    @property
    def variable_scaling(self) -> tuple[np.ndarray, np.ndarray]:
        """Scales of the NLP variables: states (m/s, rad/s, m/s) and inputs (N) per unit."""
        return _X_SCALE.copy(), _U_SCALE.copy()

    def prediction_step(self) -> ca.Function:
        """CasADi function dx_next = f~(dx, du) of (15) used in the NLP (smoothed clip if requested).

        Deviations in (m/s, rad/s, m/s) and N; f~(0, 0) = 0 (A1).
        """
        model = self.system.model
        if not (self.smooth_rear_clip and model.rear_limit == "clip"):
            return self.system.casadi_step
        F = replace(model, rear_limit="smooth_clip").casadi_step(self.system.Ts)
        xr, ur = ca.DM(self.system.x_ref), ca.DM(self.system.u_ref)
        dx, du = ca.SX.sym("dx", 3), ca.SX.sym("du", 2)
        offset = F(xr, ur)  # = x_ref up to the rounding of the corner (< 1e-6 m/s at the paper's reference)
        return ca.Function("f_tilde_pred", [dx, du], [F(xr + dx, ur + du) - offset], ["dx", "du"], ["dx_next"])

    def _build(self) -> None:
        N, f = self.N, self.prediction_step()
        xs, us = ca.DM(_X_SCALE), ca.DM(_U_SCALE)
        Z = ca.SX.sym("z", 3 * (N + 1) + 2 * N)
        p = ca.SX.sym("dx0", 3)
        X = [xs * Z[3 * k:3 * k + 3] for k in range(N + 1)]
        off = 3 * (N + 1)
        U = [us * Z[off + 2 * k:off + 2 * k + 2] for k in range(N)]
        Q, R = ca.DM(self.Q), ca.DM(self.R)
        J = 0
        g = [(X[0] - p) / xs]  # (18c)
        for k in range(N):
            J += ca.bilin(Q, X[k], X[k]) + ca.bilin(R, U[k], U[k])  # (19b)
            g.append((f(X[k], U[k]) - X[k + 1]) / xs)             # (18b)
        lbg = [0.0] * (3 * (N + 1))
        ubg = [0.0] * (3 * (N + 1))
        if self.terminal is not None:
            P = ca.DM(self.terminal.P)
            J += ca.bilin(P, X[N], X[N])                            # (19c)
            g.append(ca.bilin(P, X[N], X[N]) / self.alpha)          # (18f), scaled to <= 1
            lbg.append(-ca.inf)
            ubg.append(1.0)
        nlp = {"x": Z, "p": p, "f": J, "g": ca.vertcat(*g)}
        self._solver = ca.nlpsol("nmpc", self.solver_name, nlp, self.options)
        lbx = np.full(Z.shape[0], -np.inf)
        ubx = np.full(Z.shape[0], np.inf)
        for k in range(N):  # (18e) for tau = k..k+N-1
            lbx[3 * k:3 * k + 3] = self._X.lb / _X_SCALE
            ubx[3 * k:3 * k + 3] = self._X.ub / _X_SCALE
        for k in range(N):  # (18d)
            lbx[off + 2 * k:off + 2 * k + 2] = self._U_nlp.lb / _U_SCALE
            ubx[off + 2 * k:off + 2 * k + 2] = self._U_nlp.ub / _U_SCALE
        self._lbx, self._ubx = lbx, ubx
        self._lbg, self._ubg = np.array(lbg), np.array(ubg)
        self._off = off

    # ------------------------------------------------------------ interface
    def reset(self) -> None:
        """Forget the warm start and the last successful plan."""
        self._z = None
        self._z_shift = True
        self._plan: np.ndarray | None = None
        self._plan_age = 0

    def saturate(self, du: np.ndarray) -> np.ndarray:
        """``du`` (N) clipped to the input box of the NLP."""
        return np.clip(du, self._U_nlp.lb, self._U_nlp.ub)

    def initial_guess(self, dx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Cold-start plan (dx (N+1, 3), dU (N, 2) in N): the saturated LQR feedback simulated from dx."""
        return self._unpack(self._rollout_guess(np.asarray(dx, dtype=float)))

    def set_plan(self, dx_pred: np.ndarray, du_pred: np.ndarray, age: int = 0, shift: bool = True) -> None:
        """Adopt a plan (dx (N+1, 3), dU (N, 2) in N) as if this controller had found it.

        It becomes the warm start of the next :meth:`solve` and the plan of the
        ``"shifted_plan"`` fallback; used by solvers that share this problem
        (:mod:`drift.nmpc_sqp`).  ``age`` is the number of sampling instants
        between the plan and the previous one of the next solve (0: the plan
        was made at the previous instant).  With ``shift=False`` the next solve
        starts from the plan itself, unshifted (a solve at the same instant,
        e.g. to check that the plan is a local solution).
        """
        dxs, dus = np.asarray(dx_pred, dtype=float), np.asarray(du_pred, dtype=float)
        if dxs.shape != (self.N + 1, 3) or dus.shape != (self.N, 2):
            raise ValueError(f"plan must have shapes ({self.N + 1}, 3) and ({self.N}, 2), got {dxs.shape}, {dus.shape}")
        self._z = self._pack(dxs, dus)
        self._z_shift = bool(shift)
        self._plan, self._plan_age = dus.copy(), int(age) - (0 if shift else 1)

    def _rollout_guess(self, dx: np.ndarray) -> np.ndarray:
        """Cold start: the saturated LQR feedback simulated over the horizon."""
        xs, us = [dx], []
        for _ in range(self.N):
            du = self.saturate(self.K @ xs[-1])
            try:
                nxt = self.system.step(xs[-1], du)
            except ValueError:
                nxt = xs[-1]
            if not np.all(np.isfinite(nxt)) or not np.all(self._X.contains(nxt)):
                nxt = xs[-1]
            us.append(du)
            xs.append(nxt)
        return self._pack(np.array(xs), np.array(us))

    def _pack(self, dxs: np.ndarray, dus: np.ndarray) -> np.ndarray:
        return np.concatenate([(dxs / _X_SCALE).ravel(), (dus / _U_SCALE).ravel()])

    def _unpack(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        dxs = z[:self._off].reshape(self.N + 1, 3) * _X_SCALE
        dus = z[self._off:].reshape(self.N, 2) * _U_SCALE
        return dxs, dus

    def _shifted_guess(self, dx: np.ndarray) -> np.ndarray:
        dxs, dus = self._unpack(self._z)
        last_u = self.saturate(self.K @ dxs[-1]) if self.terminal is not None else dus[-1]
        try:
            last_x = self.system.step(dxs[-1], last_u)
        except ValueError:
            last_x = dxs[-1]
        new_x = np.vstack([dx, dxs[2:], last_x])
        new_u = np.vstack([dus[1:], last_u])
        return self._pack(new_x, new_u)

    def fallback_input(self, dx: np.ndarray, plan: np.ndarray | None, age: int) -> tuple[np.ndarray, str]:
        """The documented fallback (module docstring) for dx, given the last plan (N, 2) made ``age`` steps ago.

        Returns the input (N) and its name, ``"shifted_plan"`` or ``"lqr_saturated"``;
        shared by the solvers of this problem (:mod:`drift.peers`).
        """
        if plan is not None and age < len(plan):
            return plan[age].copy(), "shifted_plan"
        return self.saturate(self.K @ dx), "lqr_saturated"

    def _fallback(self, dx: np.ndarray) -> tuple[np.ndarray, str]:
        return self.fallback_input(dx, self._plan, self._plan_age)

    def outside_state_set(self, dx: np.ndarray, plan: np.ndarray | None, age: int) -> ControlResult | None:
        """The failure result for a measured dx outside Delta X (with the fallback of ``plan``), else None."""
        if bool(self._X.contains(dx)):
            return None
        du, fb = self.fallback_input(dx, plan, age)
        return ControlResult(du=du, success=False, status="initial_state_outside_state_set", solve_time=0.0,
                             iterations=0, fallback=fb)

    def solve(self, dx: np.ndarray) -> ControlResult:
        """Solve Problem 1 for the measured deviation dx(k) (m/s, rad/s, m/s).

        Returns
        -------
        ControlResult
            The first optimal input dU*(k) (N) with the predicted trajectories,
            IPOPT status, iteration count, wall-clock solve time (s) and cost;
            on failure ``success=False`` and the fallback input of the module
            docstring.

        Raises
        ------
        ValueError
            dx is not a finite 3-vector.
        """
        dx = deviation_vector(dx)
        self._plan_age += 1
        outside = self.outside_state_set(dx, self._plan, self._plan_age)
        if outside is not None:
            return outside
        if self.warm_start and self._z is not None:
            z0 = self._shifted_guess(dx) if self._z_shift else self._z
            self._z_shift = True
        else:
            z0 = self._rollout_guess(dx)
        args = dict(x0=z0, p=dx, lbx=self._lbx, ubx=self._ubx, lbg=self._lbg, ubg=self._ubg)
        t0 = time.perf_counter()
        try:
            sol = self._solver(**args)
            error = ""
        except RuntimeError as exc:  # CasADi raises on evaluation errors (NaN in the model)
            sol, error = None, str(exc)
        solve_time = time.perf_counter() - t0
        stats = self._solver.stats()
        inner = stats.get("t_wall_total")
        inner = float(inner) if inner is not None and np.isfinite(inner) else None
        status = str(stats.get("return_status", error or "unknown"))
        iters = int(stats.get("iter_count", 0))
        ok = sol is not None and bool(stats.get("success", False))
        if ok:
            z = np.asarray(sol["x"]).ravel()
            ok = bool(np.all(np.isfinite(z)))
        if not ok:
            du, fb = self._fallback(dx)
            self._z = None  # do not warm-start from a failed iterate
            return ControlResult(du=du, success=False, status=status, solve_time=solve_time, iterations=iters,
                                 fallback=fb, solver_time=inner)
        self._z = z
        dxs, dus = self._unpack(z)
        self._plan, self._plan_age = dus, 0
        return ControlResult(du=dus[0].copy(), success=True, status=status, solve_time=solve_time, iterations=iters,
                             fallback="", dx_pred=dxs, du_pred=dus, cost=float(sol["f"]),
                             solver_time=inner)

    def __repr__(self) -> str:
        term = "none" if self.terminal is None else f"alpha={self.alpha:g}"
        return f"NMPC(N={self.N}, terminal={term}, solver={self.solver_name!r})"


# --------------------------------------------------------------- studies
@dataclass(frozen=True)
class FeasibilityResult:
    """Outcome of one solve of Problem 1 at a given horizon (notebook 04).

    Attributes
    ----------
    horizon : int
        N.
    feasible : bool
        IPOPT reported success (a failure is not a proof of infeasibility;
        ``status`` tells which: ``Infeasible_Problem_Detected`` or a limit).
    status : str
        IPOPT return status.
    iterations : int
        IPOPT iterations.
    terminal_value : float
        dx(N)'P dx(N) of the solution (``inf`` if none).
    """

    horizon: int
    feasible: bool
    status: str
    iterations: int
    terminal_value: float


def feasibility_scan(system: TransformedSystem, Q: np.ndarray, R: np.ndarray, terminal: TerminalIngredients,
                     alpha: float, dx0: np.ndarray, horizons: Sequence[int],
                     solver_options: Mapping[str, Any] | None = None, n_jobs: int = 1) -> tuple[FeasibilityResult, ...]:
    """Solve Problem 1 once from ``dx0`` for each horizon N (cold start), with Omega of level alpha.

    The solves are independent; ``n_jobs > 1`` runs them in that many joblib
    processes (same results, in the order of ``horizons``).
    """
    if isinstance(n_jobs, bool) or int(n_jobs) != n_jobs or n_jobs < 1:
        raise ValueError(f"n_jobs must be an integer >= 1, got {n_jobs!r}")
    args = (system, Q, R, terminal, alpha, np.asarray(dx0, dtype=float), solver_options)
    if n_jobs == 1 or len(horizons) < 2:
        return tuple(_feasibility_point(int(N), *args) for N in horizons)
    import joblib

    return tuple(joblib.Parallel(n_jobs=int(n_jobs))(joblib.delayed(_feasibility_point)(int(N), *args) for N in horizons))


def _feasibility_point(N: int, system: TransformedSystem, Q: np.ndarray, R: np.ndarray, terminal: TerminalIngredients,
                       alpha: float, dx0: np.ndarray, solver_options: Mapping[str, Any] | None) -> FeasibilityResult:
    ctrl = NMPC(system, Q, R, N, terminal, alpha, solver_options=solver_options)
    res = ctrl.solve(dx0)
    tv = float(terminal.V(res.dx_pred[-1])) if res.dx_pred is not None else float("inf")
    return FeasibilityResult(N, bool(res.success), res.status, int(res.iterations), tv)


def min_feasible_horizon(scan: Sequence[FeasibilityResult]) -> int | None:
    """Smallest horizon of ``scan`` whose solve succeeded, or None."""
    ok = [r.horizon for r in scan if r.feasible]
    return min(ok) if ok else None


def run_verdict(run: ClosedLoopResult, terminal: TerminalIngredients | None = None,
                alpha: float | None = None) -> dict[str, Any]:
    """Divergence and terminal-region verdicts of a closed-loop run (results.json ``nmpc.*``).

    ``diverged`` is True if the run stopped because the plant left its
    domain (v_x <= 0), or a state left Delta X (17b), or the final deviation
    is larger than the initial one, |dx(end)| > |dx(0)| (Euclidean norm of
    [m/s, rad/s, m/s]).  With ``terminal`` and ``alpha``:
    ``entered_terminal_region_step`` is the first step with dx'P dx <= alpha
    (None if never) and ``stays_in_terminal_region`` is True if every later
    state satisfies it too.
    """
    left_X = bool(np.any(run.system.state_set.violation(run.dx) > 0))
    grew = bool(np.linalg.norm(run.dx[-1]) > np.linalg.norm(run.dx[0]))
    out: dict[str, Any] = {"diverged": bool(run.terminated) or left_X or grew, "left_state_set": left_X}
    if terminal is not None and alpha is not None:
        inside = terminal.V(run.dx) <= alpha
        first = int(np.argmax(inside)) if np.any(inside) else None
        out["entered_terminal_region_step"] = first
        out["stays_in_terminal_region"] = bool(first is not None and np.all(inside[first:]))
    return out


def reachable_terminal_value(system: TransformedSystem, terminal: TerminalIngredients, dx0: np.ndarray, horizon: int,
                             solver_options: Mapping[str, Any] | None = None) -> FeasibilityResult:
    """Smallest dx(N)'P dx(N) reachable from ``dx0`` in N steps under (18b)-(18e) (no terminal constraint).

    Problem 1 with terminal level alpha is feasible iff this value is <= alpha,
    so it measures how far the first step is from feasibility.  Solved as the
    NMPC with negligible stage weights (Q = 1e-8 I, R = 1e-14 I) and an
    inactive terminal constraint; ``feasible`` reports whether IPOPT solved it.
    """
    ctrl = NMPC(system, 1e-8 * np.eye(3), 1e-14 * np.eye(2), horizon, terminal, alpha=1e12,
                solver_options=solver_options)
    res = ctrl.solve(np.asarray(dx0, dtype=float))
    tv = float(terminal.V(res.dx_pred[-1])) if res.dx_pred is not None else float("inf")
    return FeasibilityResult(int(horizon), bool(res.success), res.status, int(res.iterations), tv)
