"""Real-time path of Problem 1, eqs. (18)-(19): a condensed exact-Hessian SQP with DAQP.

:class:`SQPNMPC` solves the program of the IPOPT :class:`drift.control.nmpc.NMPC` it is built from, and falls back to
it, visibly, whenever it cannot certify its own answer.  Each iteration evaluates f~ (15), its Jacobians and the stage
Hessians of the Lagrangian in one compiled function (:mod:`drift.realtime.functions`), convexifies an indefinite
Hessian (:attr:`SQPSettings.convexification`), condenses the QP onto the 2N inputs (kN; (18d) as bounds, (18e) at
tau = k+1..k+N-1 and the linearized (18f) as rows, the slacks of :class:`~drift.realtime.slack_qp.SlackQP` if soft),
solves it with DAQP (:mod:`drift.realtime.dense_qp`) and steps by a backtracking line search on the l1 merit function
J + rho (|defects|_1 + Delta X and (18f) violations), a second-order correction (the trial inputs simulated from
dx(k)) tried first.  It stops when the step is below ``step_tol`` and the point is feasible to ``feasibility_tol``;
each solve starts from the plan shifted by one step and the previous multipliers.  A step the SQP does not finish
(``max_iter``, an infeasible QP, a failed line search, a non-finite value) is solved by the reference, warm-started
from the last plan (``reference_fallback=True``, status ``"sqp:<reason> -> ipopt:<status>"``), or with
``cap_policy="best_iterate"`` answered by the SQP's best iterate (``capped=True``); with hard constraints a measured
state outside Delta X goes to the reference directly.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, fields
from typing import Literal

import numpy as np

from ..control.base import INPUT_UNIT, ControlResult, Target
from ..control.codegen import NumericFunction, compile_function
from ..control.nmpc import NMPC, require_target
from ..control.soft_constraints import box_centre_width
from ..control.validation import deviation_vector
from .dense_qp import DenseQPSolution, solve_dense_qp
from .functions import MeritTerms, problem_functions
from .slack_qp import SlackQP

__all__ = ["CAP_POLICIES", "CAP_STATUS", "CONVEXIFICATIONS", "SQPSettings", "SQPNMPC"]

_KN = INPUT_UNIT

CAP_POLICIES: tuple[str, ...] = ("reference", "best_iterate")
"""The values of :attr:`SQPSettings.cap_policy`."""

CAP_STATUS = {"max_iter": "sqp:iteration_cap", "line_search_failed": "sqp:backtrack_cap", "time_cap": "sqp:time_cap"}
"""Status of a step answered by the best iterate, by the cap that stopped the SQP."""

CONVEXIFICATIONS: tuple[str, ...] = ("saturated", "blockwise")
"""The values of :attr:`SQPSettings.convexification`."""


def _convexify_saturated(H: np.ndarray, saturated: np.ndarray, floor: float) -> np.ndarray | None:
    """H (n, n) made positive definite on its ``saturated`` block alone: with F free, B saturated and the Schur
    complement H_BB - H_BF H_FF^-1 H_FB = V diag(w) V', H_BB := H_BF H_FF^-1 H_FB + V diag(max(|w|, floor)) V'.
    A new array, or None if H_FF (H when nothing is saturated) is not positive definite."""
    sat = np.flatnonzero(saturated)
    if sat.size == 0:
        try:
            np.linalg.cholesky(H)
        except np.linalg.LinAlgError:
            return None
        return H.copy()
    free = np.flatnonzero(~saturated)
    nf = free.size
    order = np.concatenate([free, sat])
    Hp = H[order[:, None], order]  # [H_FF H_FB; H_BF H_BB]
    if nf:
        try:
            L = np.linalg.cholesky(Hp[:nf, :nf])
        except np.linalg.LinAlgError:  # H_FF is not positive definite
            return None
        Y = np.linalg.solve(L, Hp[:nf, nf:])  # L^-1 H_FB
        C = Y.T @ Y  # H_BF H_FF^-1 H_FB
    else:
        C = np.zeros((sat.size, sat.size))
    w, V = np.linalg.eigh(Hp[nf:, nf:] - C)
    Hm = H.copy()
    Hm[sat[:, None], sat] = C + (V * np.maximum(np.abs(w), floor)) @ V.T
    return Hm


@dataclass(frozen=True)
class SQPSettings:
    """Every constant of the SQP of :class:`SQPNMPC`, one validated field each (ValueError naming it); variants by
    :func:`dataclasses.replace`, e.g. ``replace(SQPSettings(), max_iter=10)``."""

    max_iter: int = 30
    """SQP iterations of a step before it goes to the reference (or to ``cap_policy``), >= 1.  Default: 30."""
    step_tol: float = 1e-5
    """Convergence: largest |step| of the inputs (kN) and of the states (m/s, rad/s), > 0.  Default: 1e-5
    (0.01 N; near the solution the convergence is quadratic, so the returned point is far closer)."""
    feasibility_tol: float = 1e-8
    """Largest accepted defect of (18b) (m/s, rad/s) and violation of Delta X and of (18f) (relative to alpha)
    at the returned point, > 0.  Default: 1e-8."""
    hessian_floor: float = 1e-6
    """Smallest eigenvalue kept in each stage block (dx_k, dU_k) of the Lagrangian Hessian and in the Schur
    complement of the ``"saturated"`` convexification (units of m/s, rad/s, kN), > 0.  Default: 1e-6."""
    convexification: Literal["saturated", "blockwise"] = "saturated"
    """How an indefinite Hessian is made positive definite: ``"saturated"`` changes the condensed exact Hessian only on
    the inputs at a bound of (18d), so that the step stays the Newton step on the free inputs (``"blockwise"`` where
    that fails), ``"blockwise"`` reflects the eigenvalues of every stage block.  One of ("saturated", "blockwise").
    Default: "saturated", which caps fewer transient steps: bench key ``nmpc.capped_steps`` (notebook 09, cell "The
    real-time iteration and the capped SQP")."""
    saturation_tol: float = 1e-9
    """Distance (kN) within which an input counts as at its bound of (18d), >= 0.  Default: 1e-9, far above the
    rounding with which a QP step lands on a bound."""
    max_backtracks: int = 12
    """Line-search trials per iteration before the line search fails, >= 1.  Default: 12."""
    backtrack_factor: float = 0.5
    """Factor by which a rejected step is shortened, in (0, 1).  Default: 0.5."""
    armijo: float = 1e-4
    """Sufficient-decrease constant of the line search, phi(t) <= phi(0) + armijo t D, in (0, 0.5).  Default: 1e-4."""
    merit_slack: float = 1e-12
    """Slack ``merit_slack * max(|phi(0)|, 1)`` (cost units) on the merit comparison, >= 0; the floor of 1 keeps the
    rounding of two evaluations of a tiny phi(0) at an equilibrium from rejecting converged steps.  Default: 1e-12."""
    penalty_growth: float = 1.5
    """The merit function's penalties rho are at least ``penalty_growth`` times the largest multiplier of their
    constraints plus ``penalty_offset``, > 1.  Default: 1.5."""
    penalty_offset: float = 1.0
    """See ``penalty_growth``, > 0.  Default: 1.0."""
    qp_primal_tol: float = 1e-9
    """DAQP's primal feasibility tolerance for each QP, > 0.  Default: 1e-9."""
    qp_iter_limit: int = 200
    """DAQP's iteration limit for each QP, >= 1.  An SQP QP that reaches it is solved once more, Jacobi-scaled
    (:func:`~drift.realtime.dense_qp.solve_dense_qp`; the step's status counts it); the RTI's feedback QP has the
    same limit without the second solve.  Default: 200."""
    compiled: bool = True
    """Evaluate the functions as compiled C (:mod:`drift.control.codegen`); False: CasADi's interpreter, with the
    same answers.  Default: True."""
    slack_regularization: float = 1e-2
    """Soft constraints only: diagonal of the slack block of the QP's Hessian (cost units per squared unit of
    relative slack), > 0, which DAQP needs (:mod:`drift.realtime.slack_qp`).  Default: 1e-2."""

    cap_policy: Literal["reference", "best_iterate"] = "reference"
    """What a step does when a cap (``max_iter``, ``max_backtracks``, ``time_budget``) stops the SQP: ``"reference"``
    hands it to IPOPT (the paper's path); ``"best_iterate"`` returns the iterate whose inputs, simulated from dx(k),
    give the least soft objective (when hard, only a plan inside Delta X and (18f); else the reference answers), with
    ``success=True``, ``capped=True`` and a status of :data:`CAP_STATUS`.  One of ("reference", "best_iterate").
    Default: "reference"."""
    hard_qp_first: bool = True
    """Soft constraints only: at an iterate that needs no slack, solve the QP without slacks first, and keep its
    solution when its multipliers are priced below the penalty weights (it is then the soft QP's,
    :meth:`~drift.realtime.slack_qp.SlackQP.is_exact`); at one that needs the terminal slack alone, the QP with that
    slack alone (:meth:`~drift.realtime.slack_qp.SlackQP.boxes_exact`).  Otherwise the soft QP.  Default: True."""

    time_budget: float | None = None
    """Wall time of a step (s) after which no further SQP iteration starts (at least one runs); the step then
    ends as at a cap, status ``"sqp:time_cap"``.  Needs ``cap_policy="best_iterate"``.  A plan then depends on
    the machine's speed, so the notebooks and the bench leave it unset.  Default: None, no budget."""

    def __post_init__(self) -> None:
        ints = {"max_iter": 1, "max_backtracks": 1, "qp_iter_limit": 1}
        positive = (
            "step_tol",
            "feasibility_tol",
            "hessian_floor",
            "penalty_offset",
            "qp_primal_tol",
            "slack_regularization",
        )
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in ("cap_policy", "convexification", "time_budget"):
                continue
            if f.name in ("compiled", "hard_qp_first"):
                if not isinstance(v, bool):
                    raise ValueError(f"SQPSettings.{f.name} must be a bool, got {v!r}")
            elif f.name in ints:
                if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < ints[f.name]:
                    raise ValueError(f"SQPSettings.{f.name} must be an integer >= {ints[f.name]}, got {v!r}")
            elif isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"SQPSettings.{f.name} must be a finite number, got {v!r}")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"SQPSettings.{name} must be > 0, got {getattr(self, name)!r}")
        if self.convexification not in CONVEXIFICATIONS:
            raise ValueError(
                f"SQPSettings.convexification must be one of {CONVEXIFICATIONS}, got {self.convexification!r}"
            )
        if not self.saturation_tol >= 0:
            raise ValueError(f"SQPSettings.saturation_tol must be >= 0, got {self.saturation_tol!r}")
        if self.cap_policy not in CAP_POLICIES:
            raise ValueError(f"SQPSettings.cap_policy must be one of {CAP_POLICIES}, got {self.cap_policy!r}")
        b = self.time_budget
        if b is not None:
            if isinstance(b, bool) or not isinstance(b, (int, float)) or not (math.isfinite(b) and b >= 0):
                raise ValueError(f"SQPSettings.time_budget must be None or a finite number >= 0 (s), got {b!r}")
            if self.cap_policy != "best_iterate":
                raise ValueError(
                    f"SQPSettings.time_budget={b!r} needs cap_policy='best_iterate', got {self.cap_policy!r}"
                )
        if not 0 < self.backtrack_factor < 1:
            raise ValueError(f"SQPSettings.backtrack_factor must lie in (0, 1), got {self.backtrack_factor!r}")
        if not 0 < self.armijo < 0.5:
            raise ValueError(f"SQPSettings.armijo must lie in (0, 0.5), got {self.armijo!r}")
        if not self.merit_slack >= 0:
            raise ValueError(f"SQPSettings.merit_slack must be >= 0, got {self.merit_slack!r}")
        if not self.penalty_growth > 1:
            raise ValueError(f"SQPSettings.penalty_growth must be > 1, got {self.penalty_growth!r}")


@dataclass(frozen=True)
class _SQPOutcome:
    """One step's SQP: converged or why not, the last iterate (X, U in kN), the inputs of every iterate, the merit."""

    converged: bool
    reason: str
    iterations: int
    X: np.ndarray
    U: np.ndarray
    iterates: tuple = ()
    merit: MeritTerms | None = None


def _merit(m: np.ndarray) -> MeritTerms:
    return MeritTerms._make(m.tolist())


class SQPNMPC:
    """Problem 1 solved by the SQP of the module docstring, with the IPOPT NMPC as reference and fallback; ValueError
    for arguments of another type.

    Parameters
    ----------
    reference : NMPC
        The problem (model, horizon, weights, terminal ingredients, input margin, constraint mode) and the fallback.
    settings : SQPSettings, default SQPSettings()
    """

    def __init__(self, reference: NMPC, settings: SQPSettings = SQPSettings()) -> None:
        if not isinstance(reference, NMPC):
            raise ValueError(f"reference must be an NMPC, got {type(reference).__name__}")
        if not isinstance(settings, SQPSettings):
            raise ValueError(f"settings must be SQPSettings, got {type(settings).__name__}")
        self.reference = reference
        self.settings = st = settings
        self.N = N = reference.N
        funcs = problem_functions(reference, st.hessian_floor)
        if st.compiled:
            built = {k: compile_function(fn) for k, fn in funcs.items()}
            self.compiled = all(b.compiled for b in built.values())
            num = {k: b.numeric for k, b in built.items()}
        else:
            self.compiled = False
            num = {k: NumericFunction(fn) for k, fn in funcs.items()}
        self._lin, self._recover, self._merit, self._f, self._rollout = (
            num[k] for k in ("linearize", "recover", "merit", "step", "rollout")
        )
        self.has_terminal = reference.terminal is not None
        self._alpha = reference.alpha if self.has_terminal else 1.0
        self.soft = reference.constraints == "soft"
        self._slack_qp = None
        if self.soft:
            self._box_c, self._box_h = box_centre_width(reference.state_box)
            h = np.tile(self._box_h, N - 1)
            self._slack_qp = SlackQP(2 * N, h, self.has_terminal, reference.penalty, st.slack_regularization)
        U = reference.input_box
        self._lbU, self._ubU = np.tile(U.lb / _KN, N), np.tile(U.ub / _KN, N)
        self._n_state_rows = 3 * (N - 1)
        self._M = np.zeros((N, 5, 2 * N + 1))  # rows (dx_k, du_k) = M_k [dU; 1]
        for k in range(N):
            self._M[k, 3:, 2 * k : 2 * k + 2] = np.eye(2)
        self._LP = np.linalg.cholesky(2.0 * reference.terminal.P) if self.has_terminal else np.zeros((3, 3))
        self._P2 = self._LP @ self._LP.T  # 2P
        self.reset()

    # ------------------------------------------------------------ bookkeeping
    def reset(self) -> None:
        """Forget the warm start, the multipliers and the reference's plan."""
        self._X: np.ndarray | None = None  # (N+1, 3)
        self._U: np.ndarray | None = None  # (N, 2), kN
        self._lam = np.zeros((self.N, 3))
        self._mu = 0.0
        self._age = 0
        self._rescaled = 0  # QPs of the current step answered Jacobi-scaled (see solve)
        self._target = Target()
        self._theta = self._target.vector
        self.reference.reset()

    def _shifted_guess(self, dx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        X, U, ref = self._X, self._U, self.reference
        u_last = ref.feedback(X[-1], self._target) / _KN if self.has_terminal else U[-1]
        x_last = self._f(X[-1], u_last).dx_next + self._target.d
        if not math.isfinite(x_last.sum()):
            x_last = X[-1]
        lam = np.empty_like(self._lam)
        lam[:-1], lam[-1] = self._lam[1:], self._lam[-1]
        self._lam = lam
        Xs, Us = np.empty_like(X), np.empty_like(U)
        Xs[0], Xs[1:-1], Xs[-1] = dx, X[2:], x_last
        Us[:-1], Us[-1] = U[1:], u_last
        return Xs, Us

    # ------------------------------------------------------------------ SQP
    def _solve_qp(self, H, q, A, bu, bl) -> DenseQPSolution:
        st = self.settings
        qp = solve_dense_qp(H, q, A, bu, bl, primal_tol=st.qp_primal_tol, iter_limit=st.qp_iter_limit)
        self._rescaled += qp.rescaled
        return qp

    def _noted(self, status: str) -> str:
        """``status``, and how many of the step's QPs DAQP failed on as given and solved Jacobi-scaled."""
        n = self._rescaled
        return f"{status}; {n} QP{'s' if n > 1 else ''} rescaled" if n else status

    def _stage_rows(self, Gf: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(G (3N, 2N+1), M (N, 5, 2N+1)): dx_1..dx_N = G [dU; 1] and (dx_k, du_k) = M_k [dU; 1]."""
        N, n = self.N, 2 * self.N
        G = Gf.reshape(n + 1, 3 * N).T
        M = self._M
        M[1:, :3, :] = G[: 3 * (N - 1)].reshape(N - 1, 3, n + 1)
        return G, M

    def _convexify_inputs(self, H: np.ndarray, Uf: np.ndarray) -> np.ndarray | None:
        """H (2N, 2N) convexified on the inputs within ``saturation_tol`` of a bound; None if "blockwise" or failed."""
        st = self.settings
        if st.convexification != "saturated":
            return None
        saturated = (Uf >= self._ubU - st.saturation_tol) | (Uf <= self._lbU + st.saturation_tol)
        return _convexify_saturated(H, saturated, st.hessian_floor)

    def _convexified(self, Gf: np.ndarray, blocks: np.ndarray, Uf: np.ndarray) -> np.ndarray | None:
        """The augmented condensed Hessian (2N+1, 2N+1), convexified by :meth:`_convexify_inputs`, or None."""
        if self.settings.convexification != "saturated":
            return None
        N, n = self.N, 2 * self.N
        G, M = self._stage_rows(Gf)
        Mf = M.reshape(5 * N, n + 1)
        H = Mf.T @ np.matmul(blocks.reshape(N, 5, 5), M).reshape(5 * N, n + 1)
        if self.has_terminal:
            GN = G[3 * (N - 1) :]
            H += (1.0 + self._mu) * (GN.T @ self._P2 @ GN)
        H = 0.5 * (H + H.T)
        Hc = self._convexify_inputs(H[:n, :n], Uf)
        if Hc is None:
            return None
        H[:n, :n] = Hc
        return H

    def _clipped_square_root(self, Gf: np.ndarray, blocks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(S, blocks (N, 5, 5)): H = S'S from the stage blocks, eigenvalues reflected to |w| >= ``hessian_floor``."""
        N, n = self.N, 2 * self.N
        G, M = self._stage_rows(Gf)
        w, V = np.linalg.eigh(blocks.reshape(N, 5, 5))
        L = V * np.sqrt(np.maximum(np.abs(w), self.settings.hessian_floor))[:, None, :]  # block = L L'
        S = np.matmul(L.transpose(0, 2, 1), M).reshape(5 * N, n + 1)
        if self.has_terminal:
            S = np.vstack([S, np.sqrt(1.0 + self._mu) * (self._LP.T @ G[3 * (N - 1) :])])
        return S, np.matmul(L, L.transpose(0, 2, 1))

    def _phi(self, m: MeritTerms, rho: np.ndarray) -> float:
        """The l1 merit function at a point: cost + rho . (defects, box term, terminal violation)."""
        box = m.box_slack if self.soft else m.box_l1
        return m.cost + rho[0] * m.defect_l1 + rho[1] * box + rho[2] * m.terminal_violation

    def _iterate(self, X: np.ndarray, U: np.ndarray, deadline: float = math.inf) -> _SQPOutcome:
        """Run the SQP from (X (N+1, 3), U (N, 2) in kN); no iteration after the first starts past ``deadline``."""
        N, n, ns, st, soft, th = self.N, 2 * self.N, self._n_state_rows, self.settings, self.soft, self._theta
        rho = np.ones(3)
        if soft:  # the box and terminal terms of the soft objective, priced at the penalty weights
            rho[1:] = self.reference.penalty.state, self.reference.penalty.terminal
        lin, seen = None, [U]
        for it in range(1, st.max_iter + 1):
            if it > 1 and time.perf_counter() >= deadline:
                return _SQPOutcome(False, "time_cap", it - 1, X, U, tuple(seen))
            if lin is None:
                lin = self._lin(X.ravel(), U.ravel(), self._lam.ravel(), float(self._mu), th)
            blocks = lin.blocks
            if not math.isfinite(lin.G.sum() + blocks.sum() + lin.hi.sum()):  # a NaN or inf in any of them
                return _SQPOutcome(False, "non_finite_model", it, X, U)
            S = lin.S.reshape(n + 1, -1).T
            Uf = U.ravel()
            if math.isfinite(S.sum()):
                Haug = S.T @ S
            else:  # a stage block is not positive definite enough for its Cholesky factor
                Haug = self._convexified(lin.G, blocks, Uf)
                if Haug is None:
                    S, blocks = self._clipped_square_root(lin.G, blocks)
                    blocks = blocks.ravel()
                    Haug = S.T @ S
            q = Haug[:n, n] + lin.q[:n]
            A = lin.A.reshape(n, -1).T
            m0 = _merit(lin.merit)
            Hc = np.ascontiguousarray(Haug[:n, :n])
            if soft:
                # The slacks the iterate needs are box_slacks of X[1:N], then s_f.  The merit terms are their
                # sums, computed in the linearization by the same operations: a zero sum is a zero vector,
                # and the vector is formed only when a QP with slacks needs it.
                dU = None
                if st.hard_qp_first and m0.box_slack == 0.0 and m0.terminal_violation == 0.0:
                    # the hard QP answers if its multipliers are priced below w
                    qp = self._solve_qp(
                        Hc,
                        q,
                        np.ascontiguousarray(A),
                        np.concatenate([self._ubU - Uf, lin.hi]),
                        np.concatenate([self._lbU - Uf, lin.lo]),
                    )
                    if qp.optimal and self._slack_qp.is_exact(qp.lam[n:]):
                        dU, nu, lam_t = qp.x, qp.lam[n : n + ns], float(qp.lam[-1]) if self.has_terminal else 0.0
                        slacks = np.zeros(self._slack_qp.m)
                if dU is None and st.hard_qp_first and self.has_terminal and m0.box_slack == 0.0:
                    # the terminal slack alone, kept if the state rows are priced below their weight
                    qp = self._solve_qp(
                        *self._slack_qp.assemble_terminal(
                            Hc, q, A, lin.lo, lin.hi, self._lbU - Uf, self._ubU - Uf, m0.terminal_violation
                        )
                    )
                    if qp.optimal and self._slack_qp.boxes_exact(qp.lam[n + 1 :]):
                        dU, nu, lam_t, slacks = self._slack_qp.split_terminal(qp.x, qp.lam)
                if dU is None:
                    s_k = np.empty(self._slack_qp.m)
                    s_k[:ns] = np.maximum(np.abs(X[1:N] - self._box_c) / self._box_h - 1.0, 0.0).ravel()
                    if self.has_terminal:
                        s_k[ns] = m0.terminal_violation
                    qp = self._solve_qp(
                        *self._slack_qp.assemble(Hc, q, A, lin.lo, lin.hi, self._lbU - Uf, self._ubU - Uf, s_k)
                    )
                    if not qp.optimal:
                        return _SQPOutcome(False, f"qp_{qp.status}", it, X, U)
                    dU, nu, lam_t, slacks = self._slack_qp.split(qp.x, qp.lam)
            else:
                qp = self._solve_qp(
                    Hc,
                    q,
                    np.ascontiguousarray(A),
                    np.concatenate([self._ubU - Uf, lin.hi]),
                    np.concatenate([self._lbU - Uf, lin.lo]),
                )
                if not qp.optimal:
                    return _SQPOutcome(False, f"qp_{qp.status}", it, X, U)
                dU, nu, lam_t = qp.x, qp.lam[n : n + ns], float(qp.lam[-1])
            mu_new = max(0.0, lam_t) / self._alpha if self.has_terminal else 0.0
            rec = self._recover(X.ravel(), lin.G, dU, nu, float(mu_new), float(self._mu), lin.jac, blocks, th)
            dX, lam_new = rec.dX.reshape(N, 3), rec.lam.reshape(N, 3)
            # line search on the l1 merit function J + rho . (defects, Delta X violation, (18f) violation)
            if soft:  # only the defects' price adapts; the slack terms are part of the objective
                rho[0] = max(rho[0], st.penalty_growth * np.abs(lam_new).max() + st.penalty_offset)
                viol0 = rho[0] * m0.defect_l1 + rho[1] * m0.box_slack + rho[2] * m0.terminal_violation
                # directional derivative: the slack terms go from their value to the QP's slacks (convexity)
                slope = min(float(q @ dU) + float(self._slack_qp.weights @ slacks) - viol0, 0.0)
            else:
                rho = np.maximum(
                    rho,
                    st.penalty_growth
                    * np.array([np.abs(lam_new).max(), np.abs(nu).max(initial=0.0), mu_new * self._alpha])
                    + st.penalty_offset,
                )
                viol0 = rho[0] * m0.defect_l1 + rho[1] * m0.box_l1 + rho[2] * m0.terminal_violation
                slope = min(float(q @ dU) - viol0, 0.0)
            phi0 = m0.cost + viol0
            small = np.abs(dU).max() <= st.step_tol and np.abs(dX).max() <= st.step_tol
            step, lam_prev, mu_prev = 1.0, self._lam.copy(), self._mu
            for _ in range(st.max_backtracks):
                Xt = X.copy()
                Xt[1:] += step * dX
                Ut = U + step * dU.reshape(N, 2)
                self._lam = lam_prev + step * (lam_new - lam_prev)
                self._mu = mu_prev + step * (mu_new - mu_prev)
                if small and step == 1.0:  # converged unless the point is infeasible: merit only
                    lin, mt = None, self._merit(Xt.ravel(), Ut.ravel(), th).merit
                else:
                    lin = self._lin(Xt.ravel(), Ut.ravel(), self._lam.ravel(), float(self._mu), th)
                    mt = lin.merit
                if math.isfinite(mt.sum()):
                    phit = self._phi(_merit(mt), rho)
                    if phit <= phi0 + st.armijo * step * slope + st.merit_slack * max(abs(phi0), 1.0):
                        break
                if step == 1.0:  # second-order correction: the trial inputs simulated from dx_0
                    roll = self._rollout(X[0], Ut.ravel(), th)
                    if np.isfinite(roll.merit.sum()):
                        r = _merit(roll.merit)
                        phir = r.cost + rho[1] * (r.box_slack if soft else r.box_l1) + rho[2] * r.terminal_violation
                        if phir <= phi0 + st.armijo * slope + st.merit_slack * max(abs(phi0), 1.0):
                            Xt = roll.X.reshape(N + 1, 3).copy()
                            lin = None
                            mt = roll.merit
                            small = False
                            break
                step *= st.backtrack_factor
                small = False
            else:
                return _SQPOutcome(False, "line_search_failed", it, X, U, tuple(seen))
            X, U = Xt, Ut
            seen.append(U)
            m, tol = _merit(mt), st.feasibility_tol
            feasible = soft or (m.box_l1 <= tol and m.terminal_violation <= tol)
            if small and step == 1.0 and m.defect_max <= tol and feasible:
                return _SQPOutcome(True, "converged", it, X, U, merit=m)
        return _SQPOutcome(False, "max_iter", st.max_iter, X, U, tuple(seen))

    # ------------------------------------------------------------ interface
    def solve(self, dx: np.ndarray, target: Target | None = None) -> ControlResult:
        """Solve Problem 1 for the measured deviation dx(k), as :meth:`drift.control.nmpc.NMPC.solve` does; but
        ``iterations`` are SQP iterations, ``solver_time`` their time, ``reference_fallback`` True if IPOPT answered,
        ``capped`` True if the best iterate answered after a cap (:attr:`SQPSettings.cap_policy`), and ``status`` ends
        with ``"; <n> QP(s) rescaled"`` when n of the step's QPs were answered Jacobi-scaled.

        Parameters
        ----------
        dx, target
            As for :meth:`drift.control.nmpc.NMPC.solve`.
        """
        t_start = time.perf_counter()
        self._rescaled = 0
        dx = deviation_vector(dx)
        self._target = target = require_target(target)
        self._theta = target.vector
        ref = self.reference
        if not self.soft and not bool(ref.state_box.contains(dx)):
            return self._from_reference(dx, "initial_state_outside_state_set", 0, 0.0, t_start)
        if self._X is not None:
            X, U = self._shifted_guess(dx)
        else:
            dxs, dus = ref.initial_guess(dx, target)
            X, U = dxs, dus / _KN
            self._lam[:] = 0.0
            self._mu = 0.0
        t0 = time.perf_counter()
        budget = self.settings.time_budget
        out = self._iterate(X, U, math.inf if budget is None else t_start + budget)
        t_sqp = time.perf_counter() - t0
        status, capped = "sqp:converged", False
        if not out.converged and out.reason in CAP_STATUS and self.settings.cap_policy == "best_iterate":
            best = self._best_iterate(dx, out.iterates)
            if best is not None:
                out = _SQPOutcome(False, out.reason, out.iterations, *best)
                status, capped = CAP_STATUS[out.reason], True
                t_sqp = time.perf_counter() - t0
        if not out.converged and not capped:
            return self._from_reference(dx, out.reason, out.iterations, t_sqp, t_start)
        X, U = out.X, out.U
        self._X, self._U, self._age = X, U, 0
        du_pred = U * _KN
        m = out.merit if out.merit is not None else _merit(self._merit(X.ravel(), U.ravel(), self._theta).merit)
        e0 = dx - target.dx
        cost = float(e0 @ ref.Q @ e0) + float(m.cost)
        slack = 0.0  # a plan without a relative box violation and inside (18f) needs no slack (the merit terms say so)
        if self.soft:
            cost += ref.penalty.state * m.box_slack + (ref.penalty.terminal * m.terminal_violation)
            if m.box_slack > 0.0 or m.terminal_violation > 0.0:
                slack = ref.plan_slack(X, target)
        return ControlResult(
            du=du_pred[0].copy(),
            success=True,
            status=self._noted(status),
            iterations=out.iterations,
            solve_time=time.perf_counter() - t_start,
            solver_time=t_sqp,
            dx_pred=X.copy(),
            du_pred=du_pred,
            cost=cost,
            slack=slack,
            capped=capped,
        )

    def _best_iterate(self, dx: np.ndarray, iterates: tuple) -> tuple[np.ndarray, np.ndarray] | None:
        """(X, U) of the iterate whose inputs, simulated from dx, give the least objective (cap_policy), or None."""
        ref, tol, best, best_phi = self.reference, self.settings.feasibility_tol, None, math.inf
        for U in iterates:
            roll = self._rollout(dx, U.ravel(), self._theta)
            r = _merit(roll.merit)
            if not math.isfinite(sum(r)):
                continue
            if self.soft:
                phi = r.cost + ref.penalty.state * r.box_slack + ref.penalty.terminal * r.terminal_violation
            elif r.box_l1 <= tol and r.terminal_violation <= tol:
                phi = r.cost
            else:
                continue
            if phi < best_phi:
                best, best_phi = (roll.X.reshape(self.N + 1, 3).copy(), U), phi
        return best

    def _from_reference(self, dx: np.ndarray, reason: str, iters: int, t_sqp: float, t_start: float) -> ControlResult:
        """Solve the step with the reference IPOPT NMPC, warm-started from the last plan."""
        ref = self.reference
        if self._X is not None:
            ref.set_plan(self._X, self._U * _KN, age=self._age)
        res = ref.solve(dx, self._target)
        self._age += 1
        if res.success:
            self._X, self._U, self._age = res.dx_pred.copy(), res.du_pred / _KN, 0
            self._lam[:] = 0.0
            self._mu = 0.0
        else:
            self._X = self._U = None
        inner = t_sqp + (res.solver_time if res.solver_time is not None else res.solve_time)
        return ControlResult(
            du=res.du,
            success=res.success,
            status=self._noted(f"sqp:{reason} -> ipopt:{res.status}"),
            solve_time=time.perf_counter() - t_start,
            iterations=iters + res.iterations,
            fallback=res.fallback,
            dx_pred=res.dx_pred,
            du_pred=res.du_pred,
            cost=res.cost,
            solver_time=inner,
            reference_fallback=reason != "initial_state_outside_state_set",
            slack=res.slack,
        )

    def __repr__(self) -> str:
        return f"SQPNMPC(N={self.N}, reference={self.reference!r}, compiled={self.compiled})"
