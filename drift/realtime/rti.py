"""Real-time iteration (RTI) of Problem 1, eqs. (18)-(19): one QP per sample with the measured state.

:class:`RTINMPC` runs the QP of :class:`drift.realtime.sqp.SQPNMPC` (same compiled functions, convexification and soft
constraints) in the two phases of acados' ``SQP_RTI`` and ACADO's RTI (Diehl, Bock & Schloeder, 2005).  The
**preparation**, after the input of step k is returned, linearizes a plan whose first state is the predicted dx(k+1)
and condenses the QP into DAQP's workspace with d0 = dx(k+1) - X[0] as a parameter, q(d0) = q_0 + H_ux d0 and
lo - A_x d0 <= A dU <= hi - A_x d0 (:attr:`RTINMPC.preparation_times`).  The **feedback**, once dx(k+1) is measured,
is two matrix-vector products and one DAQP update and solve, the step's latency (``ControlResult.solve_time``); the
new plan is the linear prediction X + dX.  The preparation linearizes around the capped SQP's solution for the predicted
state (``"advanced_step"``, Nurkanovic, Zanelli, Albin & Diehl, 2019, level D) or the shifted plan (``"shift"``).

:meth:`RTINMPC.initialize` (called by :func:`drift.simulation.simulate`) solves Problem 1 at dx(0) with the SQP and
prepares the first QP, outside the steps' latency.  A step without a prepared QP is solved by the SQP (status
``"rti:initial_sqp -> <SQP status>"``); a QP that DAQP does not solve or a non-finite linearization hands the step to
the SQP (and with it, if needed, to IPOPT) with ``reference_fallback=True`` and status
``"rti:<reason> -> <SQP status>"``; a failed preparation shows as ``"rti:preparation_<SQP status>"`` next step.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Literal, get_args

import numpy as np

from ..control.base import INPUT_UNIT, ControlResult, Target
from ..control.nmpc import NMPC, require_target
from ..control.soft_constraints import box_slacks
from ..control.validation import deviation_vector
from .dense_qp import DAQP_OPTIMAL, DaqpWorkspace
from .sqp import SQPNMPC, SQPSettings, _merit

__all__ = ["RTINMPC", "RTIPreparation", "RTI_PREPARATIONS"]

RTIPreparation = Literal["advanced_step", "shift"]
"""What the preparation of :class:`RTINMPC` linearizes around (module docstring)."""

RTI_PREPARATIONS: tuple[str, ...] = get_args(RTIPreparation)
"""The values of :data:`RTIPreparation`."""

_KN = INPUT_UNIT


class RTINMPC:
    """Problem 1 with one real-time SQP iteration per sample (module docstring); ValueError as
    :class:`~drift.realtime.sqp.SQPNMPC` or for a ``preparation`` not in :data:`RTI_PREPARATIONS`.

    Parameters
    ----------
    reference : NMPC
        The problem, as for :class:`~drift.realtime.sqp.SQPNMPC`.
    settings : SQPSettings
        Of the SQP that initializes the RTI, runs the advanced-step preparation and answers the steps it cannot;
        its QP tolerances are the RTI's.  Default: ``SQPSettings()``.
    preparation : {"advanced_step", "shift"}
        What the preparation linearizes around (module docstring).  Default: "advanced_step".
    """

    def __init__(
        self, reference: NMPC, settings: SQPSettings = SQPSettings(), preparation: RTIPreparation = "advanced_step"
    ) -> None:
        if preparation not in RTI_PREPARATIONS:
            raise ValueError(f"preparation must be one of {RTI_PREPARATIONS}, got {preparation!r}")
        self.preparation = preparation
        self.sqp = SQPNMPC(reference, settings)
        self.reference = reference
        self.settings = settings
        self.N = reference.N
        self.soft = self.sqp.soft
        qp_settings = {"primal_tol": settings.qp_primal_tol, "iter_limit": settings.qp_iter_limit}
        self._hard_ws = DaqpWorkspace(qp_settings)  # set up in the preparation, updated in the feedback
        self._soft_ws = DaqpWorkspace(qp_settings) if self.soft else None
        self.preparation_times: list[float] = []
        """Wall time of each preparation phase since the last :meth:`reset` (s)."""
        self.preparation_status: list[str] = []
        """Status of each preparation since the last :meth:`reset`: ``"shift"``, or the status of the SQP
        that solved the predicted state (``"sqp:converged"``, a cap, or a fallback to IPOPT)."""
        self.initialization_time: float | None = None
        """Wall time of the last :meth:`initialize` since the last :meth:`reset` (s); None if none ran."""
        self.reset()

    @property
    def compiled(self) -> bool:
        """True if the iteration's functions run as compiled C."""
        return self.sqp.compiled

    def reset(self) -> None:
        """Forget the plan, the prepared QP and the preparation times."""
        self.sqp.reset()
        self._prep: dict | None = None
        self._status = ""
        self._prepared_by: ControlResult | None = None
        self.preparation_times = []
        self.preparation_status = []
        self.initialization_time = None

    def initialize(self, dx0: np.ndarray, target: Target | None = None) -> ControlResult:
        """Before the first sample: the SQP's answer at dx(0), with the first QP prepared around it (both timed in
        :attr:`initialization_time`).

        Parameters
        ----------
        dx0, target : ndarray (3,), Target or None
            Initial deviation x(0) - x_ref and the target of the first sample, as for :meth:`solve`.
        """
        t0 = time.perf_counter()
        self.reset()
        res = self.sqp.solve(deviation_vector(dx0), require_target(target))
        self._prepared_by = res
        if res.success and self.sqp._X is not None:
            self._prepare_around(self.sqp._X, self.sqp._U)
        else:
            self._status = f"preparation_{res.status}"
        self.initialization_time = time.perf_counter() - t0
        return res

    # ---------------------------------------------------------------- preparation
    def _prepare(self, dx: np.ndarray, du: np.ndarray, target: Target) -> None:
        """After the input du (kN) for dx(k): prepare the QP of the next sample (module docstring)."""
        t0 = time.perf_counter()
        s = self.sqp
        self._prepared_by = None
        if self.preparation == "shift":
            self._prepare_around(*s._shifted_guess(s._X[1]))
            self.preparation_status.append("shift")
        else:
            predicted = s._f(dx, du).dx_next + target.d
            res = s.solve(predicted, target) if np.all(np.isfinite(predicted)) else None
            self._prepared_by = res
            status = "non_finite_prediction" if res is None else res.status
            self.preparation_status.append(status)
            if res is None or not res.success or s._X is None:
                self._prep = None
                self._status = f"preparation_{status}"
                s._X = s._U = None
            else:
                self._prepare_around(s._X, s._U)
        self.preparation_times.append(time.perf_counter() - t0)

    def _prepare_around(self, X: np.ndarray, U: np.ndarray) -> None:
        """The prepared QP around the plan (X, U); its status ``"non_finite_model"`` if it cannot be built."""
        self._prep = self._condense(X, U)
        self._status = "non_finite_model" if self._prep is None else ""

    def _condense(self, X: np.ndarray, U: np.ndarray) -> dict | None:
        s, N, n = self.sqp, self.N, 2 * self.N
        lin = s._lin(X.ravel(), U.ravel(), s._lam.ravel(), np.array([s._mu]), s._theta)
        if not (np.isfinite(lin.G.sum()) and np.isfinite(lin.blocks.sum()) and np.isfinite(lin.hi.sum())):
            return None
        blocks = lin.blocks.copy()
        indefinite = not np.isfinite(lin.S.sum())  # a stage block is not positive definite enough
        G = lin.G.reshape(n + 1, 3 * N).T.copy()  # dx_1..dx_N = G [dU; 1]
        jac = lin.jac.reshape(5 * N, 3).T  # [A_k B_k]
        Gx = np.empty((N, 3, 3))  # d dx_{k+1} / d dx_0
        Gx[0] = jac[:, :3]
        for k in range(1, N):
            Gx[k] = jac[:, 5 * k : 5 * k + 3] @ Gx[k - 1]
        # M_k [dU; d0; 1] = (dx_k, du_k) for every stage, the initial value d0 included
        M = np.zeros((N, 5, n + 4))
        M[0, :3, n : n + 3] = np.eye(3)
        for k in range(N):
            M[k, 3:, 2 * k : 2 * k + 2] = np.eye(2)
        M[1:, :3, :n] = G[: 3 * (N - 1), :n].reshape(N - 1, 3, n)
        M[1:, :3, n : n + 3] = Gx[:-1]
        M[1:, :3, n + 3] = G[: 3 * (N - 1), n].reshape(N - 1, 3)
        Mf = M.reshape(5 * N, n + 4)
        GN = np.hstack([G[3 * (N - 1) :, :n], Gx[-1], G[3 * (N - 1) :, n : n + 1]]) if s.has_terminal else None

        def hessian(blocks: np.ndarray) -> np.ndarray:  # of [dU; d0; 1], from the stage blocks
            B = blocks.reshape(5 * N, 5).T.reshape(5, N, 5).transpose(1, 0, 2)  # stage blocks (N, 5, 5)
            H = Mf.T @ np.matmul(B, M).reshape(5 * N, n + 4)
            if GN is not None:
                H += (2.0 * (1.0 + s._mu)) * (GN.T @ s.reference.terminal.P @ GN)
            return H

        H = hessian(blocks)
        Uf = U.ravel()
        if indefinite:  # convexified as in the SQP: on the saturated inputs, else block by block
            Hc = s._convexify_inputs(0.5 * (H[:n, :n] + H[:n, :n].T), Uf)
            if Hc is None:
                _, blocks = s._clipped_square_root(lin.G, blocks)
                blocks = blocks.ravel()
                H = hessian(blocks)
            else:
                H[:n, :n] = Hc
        A = lin.A.reshape(n, -1).T.copy()
        Ax = Gx[:-1].reshape(3 * (N - 1), 3)
        if s.has_terminal:
            gN = 2.0 * s.reference.terminal.P @ (X[-1] - s._target.dx)
            Ax = np.vstack([Ax, (gN @ Gx[-1]) / s._alpha])
        Huu = np.ascontiguousarray(H[:n, :n])
        q0 = H[:n, -1] + lin.q[:n]
        lbu, ubu = s._lbU - Uf, s._ubU - Uf
        prep = dict(
            X=X, U=U, G=G, Gx=Gx.reshape(3 * N, 3), Hux=H[:n, n : n + 3].copy(), q0=q0, Ax=Ax,
            lo=lin.lo.copy(), hi=lin.hi.copy(), lbu=lbu, ubu=ubu, jac=lin.jac.copy(), blocks=blocks,
        )  # fmt: skip
        ok = self._hard_ws.setup(
            Huu, q0.copy(), A, np.concatenate([ubu, prep["hi"]]), np.concatenate([lbu, prep["lo"]])
        )  # the workspace keeps f, bupper, blower as DAQP's buffers: q0 stays the prepared QP's
        prep["hard_ok"] = ok
        if self.soft:
            m0 = _merit(lin.merit)
            s_k = box_slacks(X[1:N], s.reference.state_box).ravel()
            if s.has_terminal:
                s_k = np.append(s_k, m0.terminal_violation)
            prep["s_k"] = s_k
            Hs, fs, As, bus, bls = s._slack_qp.assemble(Huu, q0, A, prep["lo"], prep["hi"], lbu, ubu, s_k)
            prep["soft_f0"], prep["soft_bu0"], prep["soft_bl0"] = fs.copy(), bus.copy(), bls.copy()
            if not self._soft_ws.setup(Hs, fs, As, bus, bls):  # fs, bus, bls: new arrays, kept as DAQP's buffers
                return None
        elif not ok:
            return None
        return prep

    # ---------------------------------------------------------------- feedback
    def _feedback(self, dx: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, np.ndarray, str] | None:
        """One QP with the measured state: (dU, d0, nu, lam_terminal, slacks, DAQP status) or None on failure."""
        p, s, n = self._prep, self.sqp, 2 * self.N
        ns = s._n_state_rows
        d0 = dx - p["X"][0]
        q = p["q0"] + p["Hux"] @ d0
        shift = p["Ax"] @ d0
        hi, lo = p["hi"] - shift, p["lo"] - shift
        if not self.soft or (s.settings.hard_qp_first and not p["s_k"].any()):
            if p["hard_ok"]:
                self._hard_ws.update(q, np.concatenate([p["ubu"], hi]), np.concatenate([p["lbu"], lo]))
                sol = self._hard_ws.solve()
                lam = sol.lam
                if sol.flag == DAQP_OPTIMAL and (not self.soft or s._slack_qp.is_exact(lam[n:])):
                    lt = float(lam[-1]) if s.has_terminal else 0.0
                    slacks = np.zeros(s._slack_qp.m) if self.soft else np.zeros(0)
                    return sol.x, d0, lam[n : n + ns], lt, slacks, "optimal"
                self._status = sol.status
            if not self.soft:
                return None
        qp = s._slack_qp
        f = p["soft_f0"].copy()
        f[:n] = q
        bu, bl = p["soft_bu0"].copy(), p["soft_bl0"].copy()
        r = n + qp.m
        bu[r : r + ns], bu[r + 2 * ns :] = hi[:ns], hi[ns:]
        bl[r + ns : r + 2 * ns], bl[r + 2 * ns :] = lo[:ns], lo[ns:]
        self._soft_ws.update(f, bu, bl)
        sol = self._soft_ws.solve()
        if sol.flag != DAQP_OPTIMAL:
            self._status = sol.status
            return None
        dU, nu, lt, slacks = qp.split(sol.x, sol.lam)
        return dU, d0, nu, lt, slacks, "optimal"

    # ---------------------------------------------------------------- interface
    def solve(self, dx: np.ndarray, target: Target | None = None) -> ControlResult:
        """Input for the measured deviation dx(k): the feedback phase on the prepared QP, then the next preparation.

        Status ``"rti:feedback"``, ``"rti:feedback <- <SQP status>"`` when the SQP that prepared the QP did not
        converge (``reference_fallback`` True if IPOPT answered it, ``capped`` True if its best iterate after a cap
        did: the QP is linearized around a plan the SQP did not finish), or one of the module docstring;
        ``solve_time`` and ``solver_time`` are the feedback phase's wall time (s), ``iterations`` 1.

        Parameters
        ----------
        dx, target
            As for :meth:`drift.control.nmpc.NMPC.solve`.
        """
        t0 = time.perf_counter()
        dx = deviation_vector(dx)
        target = require_target(target)
        s = self.sqp
        same_target = np.array_equal(target.vector, s._theta)
        if self._prep is None or not same_target:
            failed = self._prep is None and bool(self._status)  # the last preparation failed
            tag = f"rti:{self._status}" if failed else "rti:initial_sqp"
            res = self._tagged(s.solve(dx, target), tag, t0, fallback=failed)
            self._after_sqp(dx, res, target)
            return res
        fb = self._feedback(dx)
        if fb is None:
            reason = self._status
            s._X = s._U = None  # no warm start from the failed preparation
            res = self._tagged(s.solve(dx, target), f"rti:qp_{reason}", t0, fallback=True)
            self._after_sqp(dx, res, target)
            return res
        dU, d0, nu, lam_t, slacks, _ = fb
        p = self._prep
        U = p["U"] + dU.reshape(self.N, 2)
        du = U[0] * _KN
        t_feedback = time.perf_counter() - t0
        # the new plan (linear prediction from the measured state) and the QP's multipliers
        G = p["G"].copy()
        G[:, -1] += p["Gx"] @ d0
        mu_new = max(0.0, lam_t) / s._alpha if s.has_terminal else 0.0
        rec = s._recover(
            p["X"].ravel(), G.T.ravel(), dU, nu, float(mu_new), float(s._mu), p["jac"], p["blocks"], s._theta
        )
        X = np.vstack([dx, p["X"][1:] + rec.dX.reshape(self.N, 3)])
        s._X, s._U, s._lam, s._mu, s._age = X, U, rec.lam.reshape(self.N, 3).copy(), mu_new, 0
        m = _merit(s._merit(X.ravel(), U.ravel(), s._theta).merit)
        e0 = dx - target.dx
        cost = float(e0 @ self.reference.Q @ e0) + float(m.cost)
        if self.soft:
            cost += self.reference.penalty.state * m.box_slack + self.reference.penalty.terminal * m.terminal_violation
        by = self._prepared_by  # the SQP that prepared this QP (advanced step, initialization), if any
        prepared = "" if by is None or by.status == "sqp:converged" else f" <- {by.status}"
        result = ControlResult(
            du=du.copy(),
            success=True,
            status=f"rti:feedback{prepared}",
            solve_time=t_feedback,
            iterations=1,
            dx_pred=X.copy(),
            du_pred=U * _KN,
            cost=cost,
            solver_time=t_feedback,
            slack=self.reference.plan_slack(X, target),
            reference_fallback=by is not None and by.reference_fallback,
            capped=by is not None and by.capped,
        )
        self._prepare(dx, U[0], target)
        return result

    def _after_sqp(self, dx: np.ndarray, res: ControlResult, target: Target) -> None:
        """After a step answered by the converged SQP: prepare the next QP around its plan, if it left one."""
        if self.sqp._X is not None and res.success:
            self._prepare(dx, res.du / _KN, target)
        else:
            self._prep = None

    @staticmethod
    def _tagged(res: ControlResult, tag: str, t0: float, fallback: bool) -> ControlResult:
        """``res`` of the converged SQP, with the RTI's status prefix and the latency of the call so far."""
        return replace(
            res,
            status=f"{tag} -> {res.status}",
            solve_time=time.perf_counter() - t0,
            reference_fallback=fallback or res.reference_fallback,
        )

    def __repr__(self) -> str:
        return f"RTINMPC(N={self.N}, reference={self.reference!r}, compiled={self.compiled})"
