"""Real-time Koopman-MPC: Problem 3 (35) solved by DAQP with a persistent workspace and warm start.

:class:`DaqpKoopmanMPC` solves the condensed QP (35) of a reference :class:`drift.koopman.mpc.KoopmanMPC` (hard, or
soft by :func:`drift.koopman.soft.soften`) with DAQP, in the form of :func:`drift.koopman.qp.daqp_form` (``du_pred``,
``dx_pred`` and ``cost`` computed when first read).  DAQP's answer is used only with exit flag 1 and a finite
solution; otherwise the reference (Clarabel) solves the step (``reference_fallback=True``, status
``"daqp:<exit flag> -> <reference solver>:<status>"``).  A hard Problem 3 that DAQP calls infeasible is settled by a
phase-1 certificate checked in the original constraints (:class:`~drift.realtime.dense_qp.InfeasibilityCheck`): a
proof applies the reference's fallback input with status ``"daqp:infeasible_certified"``.  With hard constraints a
state outside Delta X_D goes to the reference directly.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..control.base import ControlResult, SoftPenalty, Target
from ..realtime.dense_qp import (
    DAQP_INFEASIBLE,
    DAQP_OPTIMAL,
    DaqpWorkspace,
    DenseQPSolution,
    InfeasibilityCertificate,
    InfeasibilityCheck,
)
from .mpc import KoopmanMPC
from .qp import daqp_form
from .soft import calibrate_penalty

__all__ = ["DaqpKoopmanMPC"]


class _Computed:
    """A field of :class:`_DaqpResult` computed from the stored solution on first access, then kept."""

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, result: _DaqpResult | None, owner: type | None = None) -> Any:
        if result is None:
            return self
        fields = result.__dict__
        if self.name not in fields:
            controller, *solution = fields.pop("_solution")
            fields.update(controller._complete(*solution))
        return fields[self.name]


class _DaqpResult(ControlResult):
    """A ControlResult whose ``dx_pred``, ``du_pred`` and ``cost`` are computed when first read (pickled plain)."""

    du_pred = _Computed()
    dx_pred = _Computed()
    cost = _Computed()

    def __reduce__(self) -> tuple:
        return ControlResult, tuple(getattr(self, f.name) for f in dataclasses.fields(ControlResult))


class DaqpKoopmanMPC:
    """Koopman-MPC, Problem 3 (35), solved by DAQP with a persistent, warm-started workspace; ValueError for a
    ``reference`` that is not a KoopmanMPC, a flag that is not a bool or an unknown DAQP setting, RuntimeError if
    DAQP's setup fails.

    Parameters
    ----------
    reference : KoopmanMPC
        The problem (its ``qp``, sets, constraint mode and fallback gain) and the solver of the steps DAQP
        cannot answer.
    warm_start : bool
        Start each DAQP solve from the active set of the previous one; False: from the empty set.  Default: True.
    daqp_settings : mapping, optional
        DAQP settings (keys of :data:`~drift.realtime.dense_qp.DAQP_SETTINGS`).  Default: DAQP's own (primal
        tolerance 1e-6 on the unit rows, 1 mN).
    certify_infeasibility : bool
        With hard constraints, settle DAQP's verdict "infeasible" by a checked certificate when one is found;
        False has the reference confirm every such verdict.  Default: True.
    """

    def __init__(
        self,
        reference: KoopmanMPC,
        warm_start: bool = True,
        daqp_settings: Mapping[str, Any] | None = None,
        certify_infeasibility: bool = True,
    ) -> None:
        if not isinstance(reference, KoopmanMPC):
            raise ValueError(f"reference must be a KoopmanMPC, got {type(reference).__name__}")
        for name, flag in (("warm_start", warm_start), ("certify_infeasibility", certify_infeasibility)):
            if not isinstance(flag, (bool, np.bool_)):
                raise ValueError(f"{name} must be a bool, got {flag!r}")
        self.reference = reference
        self.constraints = reference.constraints
        self._hard = reference.penalty is None
        self.horizon = N = reference.horizon
        self.qp = reference.qp
        self.warm_start = bool(warm_start)
        self.form = form = daqp_form(self.qp)
        n, m, nu = len(form.lb), len(form.lower_0), self.qp.n_inputs
        self._nu = nu
        self._hard_form_cost = self.qp.n_slack == 0  # DAQP's fval is accurate for the hard QP (see solve)
        self._D = np.concatenate([np.full(nu, form.scale), np.ones(self.qp.n_slack)])  # z = D V
        # z = [dx; 1; V] holds the step's data; [f | lb, lower | ub, upper] = R z[:4] (+ R_t t with a target)
        self._z = np.zeros(4 + n)
        self._z[3] = 1.0
        self._zx, self._zx1, self._zV = self._z[:3], self._z[:4], self._z[4:]
        R = np.zeros((n + 2 * (n + m), 4))
        R[:n, :3], R[:n, 3] = form.f_x, form.f_0
        R[n:, 3] = np.concatenate([form.lb, form.lower_0, form.ub, form.upper_0])
        R[2 * n : 2 * n + m, :3] = form.lower_x
        R[3 * n + m :, :3] = form.upper_x
        self._R = R
        R_t = np.zeros((n + 2 * (n + m), form.f_t.shape[1]))
        R_t[:n], R_t[2 * n : 2 * n + m], R_t[3 * n + m :] = form.f_t, form.lower_t, form.upper_t
        self._R_t = R_t
        self._rhs = R @ self._zx1  # DAQP reads f and the bounds from these views of one buffer
        self._f, self._blower, self._bupper = self._rhs[:n], self._rhs[n : 2 * n + m], self._rhs[2 * n + m :]
        # W z = [dx(k); dx(k+1); ...; dx(k+N)] of (26) = [dx; S_x dx + S_u U]  (+ S_d d with a target)
        W = np.zeros((3 * (N + 1), 4 + n))
        W[:3, :3] = np.eye(3)
        W[3:, :3], W[3:, 4 : 4 + nu] = self.qp.S_x, self.qp.S_u * form.scale
        self._W = W
        self._cost_x = tuple(tuple(float(v) for v in row) for row in self.qp.cost_x)
        self._xlo, self._xhi = tuple(reference.state_set.lower), tuple(reference.state_set.upper)
        self._daqp = DaqpWorkspace(daqp_settings)
        self._daqp.setup(form.H, self._f, form.A, self._bupper, self._blower, name="Problem 3")
        self._reads_buffers = self._daqp.bounds_read_in_place()  # then an update of f alone refreshes the bounds
        self._scale, self._du_scale = form.scale, np.full(2, form.scale)
        self._success_fields = dict(success=True, status="optimal", fallback="", reference_fallback=False, slack=0.0)
        self._pending_plan: np.ndarray | None = None  # DAQP's last solution, not yet handed to the reference
        self._daqp.reset()
        self.certify_infeasibility = bool(certify_infeasibility)
        self._check = InfeasibilityCheck(form.A, form.lb, form.ub) if self._hard and certify_infeasibility else None
        self.last_certificate: InfeasibilityCertificate | None = None
        """The certificate of the last step DAQP reported infeasible (None before one)."""

    def reset(self) -> None:
        """Forget the reference's plan and the warm-start active sets (of Problem 3 and of the infeasibility
        certificate's phase-1 QP): a reset controller repeats its work step by step."""
        self.reference.reset()
        self._pending_plan = None
        self._daqp.reset()
        if self._check is not None:
            self._check.reset()

    @property
    def daqp_settings(self) -> dict:
        """DAQP's current settings."""
        return self._daqp.settings

    def solve(self, dx: np.ndarray, target: Target | None = None) -> ControlResult:
        """First input du*(k) (N) of the optimal plan of (35), or the fallback, as the reference's ``solve``;
        ``solver_time`` is DAQP's own (the reference solver's when it answered).

        Parameters
        ----------
        dx, target
            As for :meth:`drift.koopman.mpc.KoopmanMPC.solve`.
        """
        t0 = time.perf_counter()
        if not (type(dx) is np.ndarray and dx.shape == (3,)):
            dx = np.reshape(np.asarray(dx, dtype=float), -1)
            if dx.size != 3:
                raise ValueError(f"state deviation dx must have 3 entries, got {dx.size}")
        x0, x1, x2 = x = dx.tolist()
        if not math.isfinite(x0 + x1 + x2):
            raise ValueError(f"state deviation dx must be finite, got {dx}")
        if target is not None:
            if not isinstance(target, Target):
                raise ValueError(f"target must be a drift.control.base.Target or None, got {type(target).__name__}")
            target = None if target.is_zero else target
        z = self._z
        z[0], z[1], z[2] = x
        (lo0, lo1, lo2), (hi0, hi1, hi2) = self._xlo, self._xhi
        if self._hard and not (lo0 <= x0 <= hi0 and lo1 <= x1 <= hi1 and lo2 <= x2 <= hi2):
            self._hand_plan_to_reference()
            res = self.reference.solve(self._zx.copy(), target)  # reports the failure and applies the fallback
            return res.with_fields(solve_time=time.perf_counter() - t0)
        self._R.dot(self._zx1, out=self._rhs)  # [f; bounds] of this step, in the buffers DAQP reads
        if target is not None:
            self._rhs += self._R_t @ target.vector
        ws = self._daqp
        if not self.warm_start:
            ws.reset()
        if self._reads_buffers and not ws.cold:  # the bounds are read in place (see __init__): f marks them new
            ws.update(f=self._f)
        else:
            ws.update(f=self._f, bupper=self._bupper, blower=self._blower)
        sol = ws.solve()
        V, fval, flag = sol.x, sol.fval, sol.flag
        if flag != DAQP_OPTIMAL:
            if flag == DAQP_INFEASIBLE and self._check is not None:
                return self._certified(t0, target, sol)
            return self._from_reference(sol.status, t0, target)
        if not (math.isfinite(fval) and math.isfinite(V.dot(V))):
            return self._from_reference("non_finite_solution", t0, target)
        self._pending_plan = V
        res = _DaqpResult.__new__(_DaqpResult)  # the fields of a success, filled without __init__ (module text)
        fields = res.__dict__
        fields.update(self._success_fields)
        fields["du"] = V[:2] * self._du_scale
        fields["iterations"] = sol.iterations
        fields["solver_time"] = sol.solve_time
        fields["_solution"] = (self, V, x, fval, target)
        if not self._hard:
            fields["slack"] = max(float(V[self._nu :].max()), 0.0)
        fields["solve_time"] = time.perf_counter() - t0
        return res

    def _plan_of(self, V: np.ndarray) -> np.ndarray:
        """The input plan (N, 2) (N) of DAQP's variable V."""
        return (V[: self._nu] * self._scale).reshape(self.horizon, 2)

    def _complete(self, V: np.ndarray, x: list[float], fval: float, target: Target | None) -> dict[str, Any]:
        """``du_pred``, ``dx_pred`` (26) and ``cost`` (34a) of the solution V at the deviation x."""
        plan = self._plan_of(V)
        z = np.concatenate([x, (1.0,), V])
        pred = (self._W @ z).reshape(self.horizon + 1, 3)
        if target is not None:
            pred[1:] += (self.qp.S_d @ target.d).reshape(self.horizon, 3)
        if self._hard_form_cost and target is None:
            x0, x1, x2 = x
            (c00, c01, c02), (c10, c11, c12), (c20, c21, c22) = self._cost_x
            cost = (
                fval
                + x0 * (c00 * x0 + c01 * x1 + c02 * x2)
                + x1 * (c10 * x0 + c11 * x1 + c12 * x2)
                + x2 * (c20 * x0 + c21 * x1 + c22 * x2)
            )  # (34a) = 0.5 V'HV + f'V + dx' cost_x dx (+ the penalty of soft constraints)
        else:  # DAQP's fval of a soft QP cancels the large unconstrained slack optimum: recompute the cost
            cost = self.qp.cost(V * self._D, np.array(x), target)
        return {"du_pred": plan, "dx_pred": pred, "cost": cost}

    def _hand_plan_to_reference(self) -> None:
        """Give the reference DAQP's last plan (found one step ago) before it answers a step."""
        if self._pending_plan is not None:
            self.reference.set_plan(self._plan_of(self._pending_plan), 0)
            self._pending_plan = None

    def _certified(self, t0: float, target: Target | None, sol: DenseQPSolution) -> ControlResult:
        """After DAQP's "infeasible": the fallback if the phase-1 certificate proves it, else the reference."""
        n = len(self.form.lb)
        self.last_certificate = cert = self._check.certify(self._blower[n:], self._bupper[n:])
        if not cert.infeasible:
            return self._from_reference(sol.status, t0, target)
        self._daqp.reset()
        self._hand_plan_to_reference()
        du, how = self.reference.fallback(self._zx.copy(), target)
        return ControlResult.failed(
            du,
            how,
            "daqp:infeasible_certified",
            time.perf_counter() - t0,
            sol.iterations + cert.iterations,
            sol.solve_time + cert.solve_time,
        )

    def _from_reference(self, daqp_reason: str, t0: float, target: Target | None) -> ControlResult:
        """Solve the step with the reference after a DAQP failure (its fallback if that fails too)."""
        self._daqp.reset()  # the active set of a failed solve is no start for the next one
        self._hand_plan_to_reference()
        res = self.reference.solve(self._zx.copy(), target)
        return res.with_fields(
            status=f"daqp:{daqp_reason} -> {self.reference.solver}:{res.status}",
            solve_time=time.perf_counter() - t0,
            reference_fallback=True,
        )

    def exact_penalty(
        self, states: np.ndarray, factor: float = 2.0, floor: float = 1.0, target: Target | None = None
    ) -> SoftPenalty:
        """Weights of an exact l1 penalty, as :meth:`drift.koopman.mpc.KoopmanMPC.exact_penalty` (also its errors), from
        DAQP's multipliers with each state solved from a cold start; states without an optimum are skipped, and the
        warm start is forgotten afterwards.

        Parameters
        ----------
        states, factor, floor, target
            As for :meth:`drift.koopman.mpc.KoopmanMPC.exact_penalty`.
        """
        if not self._hard:
            raise ValueError("exact_penalty needs the hard controller (constraints='hard'); this one is soft")
        t = None if target is None or target.is_zero else target.vector

        def multipliers_at(dx: np.ndarray) -> np.ndarray | None:
            if not self.reference.state_set.contains(dx):
                return None
            self._zx[...] = dx
            np.matmul(self._R, self._zx1, out=self._rhs)
            if t is not None:
                self._rhs += self._R_t @ t
            self._daqp.reset()
            self._daqp.update(f=self._f, bupper=self._bupper, blower=self._blower)
            sol = self._daqp.solve()
            return self.form.row_multipliers(sol.lam) if sol.flag == DAQP_OPTIMAL else None

        try:
            return calibrate_penalty(self.qp, multipliers_at, states, factor, floor)
        finally:
            self._daqp.reset()

    def __repr__(self) -> str:
        return (
            f"DaqpKoopmanMPC(N={self.horizon}, reference={self.reference!r}, warm_start={self.warm_start}, "
            f"certify_infeasibility={self.certify_infeasibility})"
        )
