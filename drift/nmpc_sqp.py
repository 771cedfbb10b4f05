"""Real-time path of Problem 1, eqs. (18)-(19): condensed exact-Hessian SQP with DAQP.

:class:`SQPNMPC` solves the same nonlinear program as the IPOPT reference
:class:`drift.nmpc.NMPC` it is built from (same prediction map f~ of (15),
horizon, weights Q, R, P, sets Delta U, Delta X, terminal constraint (18f))
and falls back to that reference, visibly, whenever it cannot certify its own
answer.  Each SQP iteration

1. evaluates, in one compiled CasADi function mapped over the N stages
   (:mod:`drift.codegen`, :mod:`drift.nmpc_sqp_functions`), the prediction f~(dx_k, dU_k), its Jacobians A_k,
   B_k and the Hessian of lambda_{k+1}' f~ with respect to (dx_k, dU_k);
2. builds the exact Hessian of the Lagrangian stage by stage (2Q, 2R, 2P and
   the terminal multiplier times 2P); a stage block that is not positive
   definite has its eigenvalues w replaced by max(|w|, ``hessian_floor``)
   (a convex QP; the converged point is a KKT point of Problem 1 whatever the
   modification, only the convergence rate changes);
3. condenses the multiple-shooting QP onto the inputs (2N variables, in kN):
   the input box (18d) as simple bounds, the state box (18e) at
   tau = k+1..k+N-1 and the linearized terminal constraint (18f) as general
   rows;
4. solves it with DAQP (dense dual active set), recovers the state steps and
   the dynamics multipliers by the backward recursion of the QP's KKT
   conditions;
5. takes the step with a backtracking line search on the l1 merit function
   J + rho (|defects|_1 + state-box and terminal violations); if the full
   step is rejected, a second-order correction is tried first: the trial
   inputs simulated from dx(k) (no defects), which avoids the short steps
   that a defect-dominated merit function forces on a curved constraint.

It stops when the step is below ``step_tol`` (kN on inputs, m/s and rad/s on
states) and the new point satisfies the dynamics, Delta X and (18f) to
``feasibility_tol``.  Each solve is warm-started from the previous solution
shifted by one step (the last input K dx(N), as the reference does), with
the previous multipliers.

Failure policy: if the SQP does not converge in ``max_iter`` iterations, a QP
is infeasible, the line search fails, or a value is not finite, the step is
solved by the reference IPOPT NMPC, warm-started from the last plan; the
result has ``reference_fallback=True`` and the status says why
(``"sqp:<reason> -> ipopt:<status>"``).  If IPOPT fails too, the reference's
documented fallback input is applied (``success=False``).  A measured state
outside Delta X goes to the reference directly (it reports the failure).
"""

from __future__ import annotations

import time
import daqp
import numpy as np

from .codegen import NumericFunction, compile_function
from .nmpc_sqp_functions import INPUT_UNIT as _KN, problem_functions
from .nmpc import NMPC, deviation_vector
from .simulation import ControlResult

__all__ = ["SQPNMPC"]




class SQPNMPC:
    """Fast solver of Problem 1 with the IPOPT NMPC as reference and fallback.

    Parameters
    ----------
    reference : NMPC
        The problem (and the fallback solver).  Its prediction model, horizon,
        weights, terminal ingredients, alpha and the input margin of its NLP
        are used as they are.
    max_iter : int
        SQP iterations before falling back (>= 1).
    step_tol : float
        Convergence: max |step| of the inputs (kN) and of the states (m/s,
        rad/s).  The default 1e-5 kN is 0.01 N; the convergence is quadratic
        near the solution, so the returned point is far closer than that.
    feasibility_tol : float
        Largest accepted defect of (18b) (m/s, rad/s) and violation of Delta X
        and of (18f) (relative to alpha) at the returned point.
    hessian_floor : float
        Smallest eigenvalue kept in each stage block (dx_k, dU_k) of the
        Lagrangian Hessian, units of (m/s, rad/s, kN); indefinite blocks are
        made positive definite so that every QP is strictly convex.
    compiled : bool
        Evaluate the iteration's functions as compiled C (:mod:`drift.codegen`);
        False uses CasADi's interpreter (same answers, slower).

    Raises
    ------
    ValueError
        ``reference`` is not an :class:`~drift.nmpc.NMPC`, or a tolerance or
        ``max_iter`` is not positive.
    """

    def __init__(self, reference: NMPC, max_iter: int = 30, step_tol: float = 1e-5, feasibility_tol: float = 1e-8,
                 hessian_floor: float = 1e-6, compiled: bool = True) -> None:
        if not isinstance(reference, NMPC):
            raise ValueError(f"reference must be an NMPC, got {type(reference).__name__}")
        for name, val in (("step_tol", step_tol), ("feasibility_tol", feasibility_tol),
                          ("hessian_floor", hessian_floor)):
            if not (np.isfinite(val) and val > 0):
                raise ValueError(f"{name} must be > 0, got {val!r}")
        if isinstance(max_iter, bool) or int(max_iter) != max_iter or max_iter < 1:
            raise ValueError(f"max_iter must be an integer >= 1, got {max_iter!r}")
        self.reference = reference
        self.max_iter, self.step_tol, self.feasibility_tol = int(max_iter), float(step_tol), float(feasibility_tol)
        self.hessian_floor = float(hessian_floor)
        self.N = N = reference.N
        funcs = problem_functions(reference, self.hessian_floor)
        if compiled:
            built = {k: compile_function(fn) for k, fn in funcs.items()}
            self.compiled = all(b.compiled for b in built.values())
            num = {k: b.numeric for k, b in built.items()}
        else:
            self.compiled = False
            num = {k: NumericFunction(fn) for k, fn in funcs.items()}
        self._lin, self._recover, self._merit, self._f, self._rollout = (
            num[k] for k in ("linearize", "recover", "merit", "step", "rollout"))
        self.has_terminal = reference.terminal is not None
        self._alpha = reference.alpha if self.has_terminal else 1.0
        U = reference.input_box
        self._lbU, self._ubU = np.tile(U.lb / _KN, N), np.tile(U.ub / _KN, N)
        self._n_state_rows = 3 * (N - 1)
        self._M = np.zeros((N, 5, 2 * N + 1))          # rows (dx_k, du_k) = M_k [dU; 1]
        for k in range(N):
            self._M[k, 3:, 2 * k:2 * k + 2] = np.eye(2)
        self._LP = np.linalg.cholesky(2.0 * reference.terminal.P) if self.has_terminal else np.zeros((3, 3))
        self.qp_settings = {"primal_tol": 1e-9, "iter_limit": 2000}
        self.reset()

    # ------------------------------------------------------------ bookkeeping
    def reset(self) -> None:
        """Forget the warm start, the multipliers and the reference's plan."""
        self._X: np.ndarray | None = None   # (N+1, 3)
        self._U: np.ndarray | None = None   # (N, 2), kN
        self._lam = np.zeros((self.N, 3))
        self._mu = 0.0
        self._age = 0
        self.reference.reset()

    def _shifted_guess(self, dx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        X, U, ref = self._X, self._U, self.reference
        u_last = ref.saturate(ref.K @ X[-1]) / _KN if self.has_terminal else U[-1]
        x_last = self._f(X[-1], u_last)[0]
        if not np.all(np.isfinite(x_last)):
            x_last = X[-1]
        self._lam = np.vstack([self._lam[1:], self._lam[-1]])
        return np.vstack([dx, X[2:], x_last]), np.vstack([U[1:], u_last])

    # ------------------------------------------------------------------ SQP
    def _solve_qp(self, H, q, A, bu, bl) -> tuple[np.ndarray, np.ndarray, int]:
        x, _, flag, info = daqp.solve(H, q, A, bu, bl, **self.qp_settings)
        return np.asarray(x), np.asarray(info["lam"]), int(flag)

    def _clipped_square_root(self, Gf: np.ndarray, blocks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """S with H = S'S from the stage blocks with their eigenvalues reflected, |w| >= ``hessian_floor``.

        Used when a block is not positive definite enough for the compiled
        Cholesky factor; returns S and the clipped blocks (N, 5, 5).
        """
        N, n = self.N, 2 * self.N
        G = Gf.reshape(n + 1, 3 * N).T
        M = self._M
        M[1:, :3, :] = G[:3 * (N - 1)].reshape(N - 1, 3, n + 1)
        w, V = np.linalg.eigh(blocks.reshape(N, 5, 5))
        L = V * np.sqrt(np.maximum(np.abs(w), self.hessian_floor))[:, None, :]  # block = L L'
        S = np.matmul(L.transpose(0, 2, 1), M).reshape(5 * N, n + 1)
        if self.has_terminal:
            S = np.vstack([S, np.sqrt(1.0 + self._mu) * (self._LP.T @ G[3 * (N - 1):])])
        return S, np.matmul(L, L.transpose(0, 2, 1))

    def _iterate(self, X: np.ndarray, U: np.ndarray) -> tuple[bool, str, int, np.ndarray, np.ndarray]:
        """Run the SQP from (X, U); returns (converged, reason, iterations, X, U)."""
        N, n, ns = self.N, 2 * self.N, self._n_state_rows
        rho = np.ones(3)
        lin = None
        for it in range(1, self.max_iter + 1):
            if lin is None:
                lin = self._lin(X.ravel(), U.ravel(), self._lam.ravel(), np.array([self._mu]))
            Gf, Af, lo, hi, Sf, qaug, jac, blocks, merit = lin
            if not (np.isfinite(Gf.sum()) and np.isfinite(blocks.sum()) and np.isfinite(hi.sum())):
                return False, "non_finite_model", it, X, U
            S = Sf.reshape(n + 1, -1).T
            if not np.isfinite(S.sum()):
                S, blocks = self._clipped_square_root(Gf, blocks)
                blocks = blocks.ravel()
            Haug = S.T @ S
            q = Haug[:n, n] + qaug[:n]
            A = Af.reshape(n, -1).T
            Uf = U.ravel()
            dU, lam_qp, flag = self._solve_qp(np.ascontiguousarray(Haug[:n, :n]), q, np.ascontiguousarray(A), np.concatenate([self._ubU - Uf, hi]),
                                              np.concatenate([self._lbU - Uf, lo]))
            if flag < 1:
                return False, f"qp_exitflag_{flag}", it, X, U
            nu = lam_qp[n:n + ns]
            mu_new = max(0.0, float(lam_qp[-1])) / self._alpha if self.has_terminal else 0.0
            dXf, lamf = self._recover(X.ravel(), Gf, dU, nu, np.array([mu_new]), np.array([self._mu]), jac, blocks)
            dX, lam_new = dXf.reshape(N, 3), lamf.reshape(N, 3)
            # line search on the l1 merit function J + rho . (defects, Delta X violation, (18f) violation)
            J0, d0, b0, t0 = merit[0], merit[1], merit[2], merit[3]
            rho = np.maximum(rho, 1.5 * np.array([np.abs(lam_new).max(), np.abs(nu).max(initial=0.0),
                                                  mu_new * self._alpha]) + 1.0)
            viol0 = rho[0] * d0 + rho[1] * b0 + rho[2] * t0
            phi0 = J0 + viol0
            slope = min(float(q @ dU) - viol0, 0.0)
            small = np.max(np.abs(dU)) <= self.step_tol and np.max(np.abs(dX)) <= self.step_tol
            step, lam_prev, mu_prev = 1.0, self._lam.copy(), self._mu
            for _ in range(12):
                Xt = X.copy()
                Xt[1:] += step * dX
                Ut = U + step * dU.reshape(N, 2)
                self._lam = lam_prev + step * (lam_new - lam_prev)
                self._mu = mu_prev + step * (mu_new - mu_prev)
                if small and step == 1.0:  # converged unless the point is infeasible: merit only
                    lin, mt = None, self._merit(Xt.ravel(), Ut.ravel())[0]
                else:
                    lin = self._lin(Xt.ravel(), Ut.ravel(), self._lam.ravel(), np.array([self._mu]))
                    mt = lin[-1]
                if np.isfinite(mt.sum()):
                    phit = mt[0] + rho[0] * mt[1] + rho[1] * mt[2] + rho[2] * mt[3]
                    if phit <= phi0 + 1e-4 * step * slope + 1e-12 * abs(phi0):
                        break
                if step == 1.0:  # second-order correction: the trial inputs simulated from dx_0
                    Xr, mr = self._rollout(X[0], Ut.ravel())
                    if np.isfinite(mr.sum()):
                        phir = mr[0] + rho[1] * mr[2] + rho[2] * mr[3]
                        if phir <= phi0 + 1e-4 * slope + 1e-12 * abs(phi0):
                            Xt = Xr.reshape(N + 1, 3).copy()
                            lin = None
                            mt = mr
                            small = False
                            break
                step *= 0.5
                small = False
            else:
                return False, "line_search_failed", it, X, U
            X, U = Xt, Ut
            tol = self.feasibility_tol
            if small and step == 1.0 and mt[4] <= tol and mt[2] <= tol and mt[3] <= tol:
                return True, "converged", it, X, U
        return False, "max_iter", self.max_iter, X, U

    # ------------------------------------------------------------ interface
    def solve(self, dx: np.ndarray) -> ControlResult:
        """Solve Problem 1 for the measured deviation dx(k) (m/s, rad/s, m/s).

        Returns
        -------
        ControlResult
            As :meth:`drift.nmpc.NMPC.solve`; ``iterations`` counts SQP
            iterations, ``solver_time`` is the time of the SQP iterations
            (function evaluations, condensing, DAQP) and ``solve_time`` the
            wall time of the call.  ``reference_fallback`` is True if the
            reference IPOPT answered (see the module docstring).

        Raises
        ------
        ValueError
            dx is not a finite 3-vector.
        """
        t_start = time.perf_counter()
        dx = deviation_vector(dx)
        if not bool(self.reference.state_box.contains(dx)):
            return self._from_reference(dx, "initial_state_outside_state_set", 0, 0.0, t_start)
        if self._X is not None:
            X, U = self._shifted_guess(dx)
        else:
            dxs, dus = self.reference.initial_guess(dx)
            X, U = dxs, dus / _KN
            self._lam[:] = 0.0
            self._mu = 0.0
        t0 = time.perf_counter()
        ok, reason, iters, X, U = self._iterate(X, U)
        t_sqp = time.perf_counter() - t0
        if not ok:
            return self._from_reference(dx, reason, iters, t_sqp, t_start)
        self._X, self._U, self._age = X, U, 0
        du_pred = U * _KN
        cost = float(dx @ self.reference.Q @ dx) + float(self._merit(X.ravel(), U.ravel())[0][0])
        return ControlResult(du=du_pred[0].copy(), success=True, status="sqp:converged", iterations=iters,
                             solve_time=time.perf_counter() - t_start, solver_time=t_sqp, dx_pred=X.copy(),
                             du_pred=du_pred, cost=cost)

    def _from_reference(self, dx: np.ndarray, reason: str, iters: int, t_sqp: float, t_start: float) -> ControlResult:
        """Solve the step with the reference IPOPT NMPC, warm-started from the last plan."""
        ref = self.reference
        if self._X is not None:
            ref.set_plan(self._X, self._U * _KN, age=self._age)
        res = ref.solve(dx)
        self._age += 1
        if res.success:
            self._X, self._U, self._age = res.dx_pred.copy(), res.du_pred / _KN, 0
            self._lam[:] = 0.0
            self._mu = 0.0
        else:
            self._X = self._U = None
        inner = t_sqp + (res.solver_time if res.solver_time is not None else res.solve_time)
        return ControlResult(du=res.du, success=res.success, status=f"sqp:{reason} -> ipopt:{res.status}",
                             solve_time=time.perf_counter() - t_start, iterations=iters + res.iterations,
                             fallback=res.fallback, dx_pred=res.dx_pred, du_pred=res.du_pred, cost=res.cost,
                             solver_time=inner, reference_fallback=reason != "initial_state_outside_state_set")

    def __repr__(self) -> str:
        return f"SQPNMPC(N={self.N}, reference={self.reference!r}, compiled={self.compiled})"
