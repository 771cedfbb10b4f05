"""Real-time Koopman-MPC: Problem 3 (35) solved by DAQP with a persistent workspace and warm start.

:class:`DaqpKoopmanMPC` solves the condensed QP (35) of a reference
:class:`drift.koopman.mpc.KoopmanMPC` (its ``qp``, built by
:func:`drift.koopman.qp.condensed_qp`, soft by :func:`drift.koopman.soft.soften` if the
reference's constraints are) with the dense dual active-set solver
DAQP (Arnstroem, Bemporad & Axehill, 2022).  Everything that does not depend on
the measured deviation dx(k) is computed once, in
:func:`drift.koopman.qp.daqp_form`.  Only the linear term f and the bounds change per step, and they
are affine in dx: a step costs one matrix-vector product ([f; bounds] = R [dx; 1], written into the
preallocated buffers that DAQP was set up with and reads in place; a steady-state target adds one
product R_t t), one ``daqp.Model.update`` of f (DAQP's ``update_ldp``, which recomputes the bounds of
its LDP from those buffers as well; the constructor checks that DAQP reads them, and otherwise every
step passes the bounds too) and one ``daqp.Model.solve``.  The workspace keeps the active set of the
last solve, and the next solve starts from it (warm start).

What a step does not need is not done in it.  The input dx is checked (3 finite entries, inside
Delta X_D) on Python floats, without copies.  The result of a step DAQP answers is filled without
the dataclass constructor, and its plan ``du_pred``, prediction ``dx_pred`` = S_x dx + S_u U
(+ S_d d) of (26) and ``cost`` (34a) are computed from the stored solution when first read
(:class:`_DaqpResult`); the input du, status, slack, iterations and times are set at once.  The
plan is handed to the reference (for its fallback) only when the reference next answers a step.

Reliability: DAQP's answer is used only if its exit flag is 1 (optimal) and
the solution is finite.  Otherwise the step is solved by the reference
(usually Problem 3 with Clarabel), which also holds the plan of the documented
fallback input; the result says so (``reference_fallback=True``, status
``"daqp:<exit flag> -> <reference solver>:<status>"``).  One verdict is settled without the
reference: when DAQP reports the hard Problem 3 infeasible, a phase-1 QP on a second DAQP
workspace (:class:`~drift.control.daqp_solver.InfeasibilityCheck`) looks for a Farkas certificate
and checks it in the original constraint space.  If it proves that every input plan of Delta U_D
violates a state or terminal row by more than DAQP's primal tolerance, the step fails with status
``"daqp:infeasible_certified"`` and the reference's documented fallback input
(``reference_fallback=False``: the reference did not solve it); the proved margin is kept in
:attr:`DaqpKoopmanMPC.last_certificate`.  Without a proof the reference solves the step as before.
With hard constraints a state outside Delta X_D goes to the reference directly, which reports the
failure (``"infeasible_initial_state"``) and applies its fallback; with soft ones it is solved like
any other.  This is the way :class:`drift.control.sqp.SQPNMPC` holds
its IPOPT reference.

Soft constraints: the slacks are the last entries of DAQP's variable, with simple bounds 0 <= s and
a small Hessian block (:mod:`drift.koopman.soft`), so a step has the same structure, on a larger QP.
The unconstrained optimum of the slacks is far below 0 (-1/rho), so a cold start takes about one
iteration per slack to put their bounds in the working set; warm starts keep them there.  The
reported cost is then recomputed from the plan (DAQP's own objective value cancels that large
unconstrained optimum and loses ~1e-4 in absolute accuracy); the hard path uses DAQP's value.

Timing: ``ControlResult.solve_time`` is the wall time of
:meth:`DaqpKoopmanMPC.solve` up to the construction of its result (the lazy fields are computed
outside it, when read: they are not needed to apply the input);
``solver_time`` is DAQP's own reported solve time (without the LDP update; with the phase-1 QP's
for a certified infeasible step), or the reference solver's when the reference answered.
``iterations`` are those of the solver whose answer is returned (both QPs' for a certified step).

Obtain one from a design with ``design.controller(solver="daqp")``
(:meth:`drift.koopman.design.KoopmanDesign.controller`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping
from typing import Any

import daqp
import numpy as np

from ..control.base import ControlResult, SoftPenalty, Target
from ..control.daqp_solver import (
    DAQP_INFEASIBLE,
    DAQP_OPTIMAL,
    InfeasibilityCertificate,
    InfeasibilityCheck,
    daqp_status,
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
    """The :class:`~drift.control.base.ControlResult` of a step DAQP answered: plan, prediction and cost lazily.

    A result with its ``dx_pred``, ``du_pred`` and ``cost`` computed from the stored solution when first read
    (:meth:`DaqpKoopmanMPC._complete`); every other field is set when the step is solved.  Copies and
    pickles are plain ControlResults, :func:`dataclasses.replace` sets every field, and
    :meth:`~drift.control.base.ControlResult.with_fields` keeps the pending ones pending.
    """

    du_pred = _Computed()
    dx_pred = _Computed()
    cost = _Computed()

    def __reduce__(self) -> tuple:
        return ControlResult, tuple(getattr(self, f.name) for f in dataclasses.fields(ControlResult))


class DaqpKoopmanMPC:
    """Koopman-MPC, Problem 3 (35), solved by DAQP with a persistent, warm-started workspace.

    Parameters
    ----------
    reference : KoopmanMPC
        The problem (its ``qp``, sets, constraint mode and fallback gain) and the solver of the
        steps DAQP cannot answer; ``KoopmanMPC(..., solver="clarabel")`` solves
        the same Problem 3.
    warm_start : bool
        Start each DAQP solve from the active set of the previous one
        (default True); False starts every solve from the empty set.
    daqp_settings : mapping, optional
        DAQP settings (e.g. ``{"iter_limit": 100, "primal_tol": 1e-8}``), keys
        of ``daqp.Model().settings``; default DAQP's own (primal tolerance
        1e-6 on the unit rows, i.e. 1e-6 kN = 1 mN).
    certify_infeasibility : bool
        With hard constraints, settle DAQP's verdict "infeasible" by a checked certificate when one
        is found (default True; see the module docstring); False has the reference confirm every
        such verdict.  Soft constraints make Problem 3 feasible, and the setting has no effect.

    Attributes
    ----------
    last_certificate : InfeasibilityCertificate or None
        The certificate of the last step DAQP reported infeasible (None before one).

    Raises
    ------
    ValueError
        ``reference`` is not a KoopmanMPC, ``warm_start`` or ``certify_infeasibility`` is not a bool,
        or a DAQP setting is unknown.
    RuntimeError
        DAQP's setup fails.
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
        self._cold_sense = np.zeros(n + m, dtype=np.intc)
        # W z = [dx(k); dx(k+1); ...; dx(k+N)] of (26) = [dx; S_x dx + S_u U]  (+ S_d d with a target)
        W = np.zeros((3 * (N + 1), 4 + n))
        W[:3, :3] = np.eye(3)
        W[3:, :3], W[3:, 4 : 4 + nu] = self.qp.S_x, self.qp.S_u * form.scale
        self._W = W
        self._cost_x = tuple(tuple(float(v) for v in row) for row in self.qp.cost_x)
        self._xlo, self._xhi = tuple(reference.state_set.lower), tuple(reference.state_set.upper)
        self._model = daqp.Model()
        flag, _ = self._model.setup(
            np.ascontiguousarray(form.H), self._f, np.ascontiguousarray(form.A), self._bupper, self._blower
        )
        if flag < 0:
            raise RuntimeError(f"DAQP setup failed with exit flag {flag} ({daqp_status(flag)})")
        if daqp_settings:
            unknown = sorted(set(daqp_settings) - set(self._model.settings))
            if unknown:
                raise ValueError(f"unknown DAQP settings {unknown}; known: {sorted(self._model.settings)}")
            self._model.settings = dict(daqp_settings)
        self._reads_buffers = self._probe_buffers()
        self._scale, self._du_scale = form.scale, np.full(2, form.scale)
        self._success_fields = dict(success=True, status="optimal", fallback="", reference_fallback=False, slack=0.0)
        self._pending_plan: np.ndarray | None = None  # DAQP's last solution, not yet handed to the reference
        self._cold = True
        self.certify_infeasibility = bool(certify_infeasibility)
        self._check = InfeasibilityCheck(form.A, form.lb, form.ub) if self._hard and certify_infeasibility else None
        self.last_certificate: InfeasibilityCertificate | None = None

    def _probe_buffers(self) -> bool:
        """Whether DAQP reads the bounds from this controller's buffers, so that updating f alone refreshes them.

        DAQP's ``Model`` keeps pointers to the (contiguous) arrays given to ``setup``, and an update of f
        recomputes the bounds of its LDP from them.  The probe makes one bound pair crossed in the buffer:
        DAQP reports the trivial infeasibility only if it reads the buffer.
        """
        row, lower = 0, self._blower[0]
        self._blower[row] = self._bupper[row] + 1.0
        try:
            reads = self._model.update(f=self._f) < 0
        finally:
            self._blower[row] = lower
            self._model.update(f=self._f, blower=self._blower, bupper=self._bupper)
        return bool(reads)

    def reset(self) -> None:
        """Forget the reference's plan and the warm-start active sets (of Problem 3 and of the infeasibility
        certificate's phase-1 QP): a reset controller repeats its work step by step."""
        self.reference.reset()
        self._pending_plan = None
        self._cold = True
        if self._check is not None:
            self._check.reset()

    @property
    def daqp_settings(self) -> dict:
        """DAQP's current settings."""
        return dict(self._model.settings)

    def solve(self, dx: np.ndarray, target: Target | None = None) -> ControlResult:
        """First input du*(k) (N) of the optimal plan of (35) for the measured deviation and target, or the fallback.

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
            ``slack`` is the largest slack of the plan (0 for hard constraints).  When DAQP answers,
            ``dx_pred``, ``du_pred`` and ``cost`` are computed on first access (see the module docstring).

        Raises
        ------
        ValueError
            ``dx`` does not have 3 entries or is not finite, or ``target`` is not a Target.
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
        model = self._model
        if self._cold or not self.warm_start:
            model.update(f=self._f, blower=self._blower, bupper=self._bupper, sense=self._cold_sense)
        elif self._reads_buffers:  # the bounds are read in place (see __init__): f marks them as new too
            model.update(f=self._f)
        else:
            model.update(f=self._f, blower=self._blower, bupper=self._bupper)
        V, fval, flag, info = model.solve()
        if flag != DAQP_OPTIMAL:
            if flag == DAQP_INFEASIBLE and self._check is not None:
                return self._certified(t0, target, info)
            return self._from_reference(daqp_status(flag), t0, target)
        if not (math.isfinite(fval) and math.isfinite(V.dot(V))):
            return self._from_reference("non_finite_solution", t0, target)
        self._cold = False
        self._pending_plan = V
        res = _DaqpResult.__new__(_DaqpResult)  # the fields of a success, filled without __init__ (module text)
        fields = res.__dict__
        fields.update(self._success_fields)
        fields["du"] = V[:2] * self._du_scale
        fields["iterations"] = info["iterations"]
        fields["solver_time"] = info["solve_time"]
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
        else:  # DAQP's fval of a soft QP cancels the large unconstrained slack optimum -1/rho: recompute it
            cost = self.qp.cost(V * self._D, np.array(x), target)
        return {"du_pred": plan, "dx_pred": pred, "cost": cost}

    def _hand_plan_to_reference(self) -> None:
        """Give the reference DAQP's last plan (found one step ago) before it answers a step."""
        if self._pending_plan is not None:
            self.reference.set_plan(self._plan_of(self._pending_plan), 0)
            self._pending_plan = None

    def _certified(self, t0: float, target: Target | None, info: Mapping[str, Any]) -> ControlResult:
        """After DAQP's "infeasible": the fallback if the phase-1 certificate proves it, else the reference."""
        n = len(self.form.lb)
        self.last_certificate = cert = self._check.certify(self._blower[n:], self._bupper[n:])
        if not cert.infeasible:
            return self._from_reference(daqp_status(DAQP_INFEASIBLE), t0, target)
        self._cold = True
        self._hand_plan_to_reference()
        du, how = self.reference.fallback(self._zx.copy(), target)
        return ControlResult.failed(
            du,
            how,
            "daqp:infeasible_certified",
            time.perf_counter() - t0,
            info["iterations"] + cert.iterations,
            info["solve_time"] + cert.solve_time,
        )

    def _from_reference(self, daqp_reason: str, t0: float, target: Target | None) -> ControlResult:
        """Solve the step with the reference after a DAQP failure (its fallback if that fails too)."""
        self._cold = True  # the active set of a failed solve is no start for the next one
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
        """Weights of an exact l1 penalty from DAQP's multipliers of this hard controller's Problem 3.

        As :meth:`drift.koopman.mpc.KoopmanMPC.exact_penalty`, with DAQP's ``lam`` (each state solved
        from a cold start) instead of Clarabel's dual; states where DAQP reports no optimum are skipped.
        The warm start is forgotten afterwards.

        Parameters
        ----------
        states : ndarray (M, 3)
            Measured deviations to calibrate on (m/s, rad/s, m/s).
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
            A soft controller, ``states`` not a finite (M, 3) array, no state with an optimum, or bad
            ``factor``, ``floor``.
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
            self._model.update(f=self._f, blower=self._blower, bupper=self._bupper, sense=self._cold_sense)
            _, _, flag, info = self._model.solve()
            return self.form.row_multipliers(info["lam"]) if flag == DAQP_OPTIMAL else None

        try:
            return calibrate_penalty(self.qp, multipliers_at, states, factor, floor)
        finally:
            self._cold = True

    def __repr__(self) -> str:
        return (
            f"DaqpKoopmanMPC(N={self.horizon}, reference={self.reference!r}, warm_start={self.warm_start}, "
            f"certify_infeasibility={self.certify_infeasibility})"
        )
