"""Real-time Koopman-MPC: Problem 3 (35) solved by DAQP with a persistent workspace and warm start.

:class:`DaqpKoopmanMPC` solves the same condensed QP (35) as
:class:`drift.kmpc.KoopmanMPC` (built by :func:`drift.kmpc.condensed_qp`), with
the dense dual active-set solver DAQP (Arnström, Bemporad & Axehill, 2022).
Everything that does not depend on the measured deviation dx(k) is computed
once, in :func:`daqp_form`:

* the decision variable is V = U / ``INPUT_SCALE`` (kN), so that the Hessian
  2 s^2 H_QP and the linear term f = -s G_x dx are well scaled;
* the input box (33d) becomes DAQP's simple bounds lb <= V <= ub (constant);
* the other rows of C_QP U >= b_QP(dx) (state box (33e) at k+1..k+N-1 and the
  terminal set X_f (33f)) are normalized to unit length, and opposite rows
  a'V >= l, -a'V >= l' are merged into one two-sided row l <= a'V <= -l'.

A step then costs one matrix-vector product for all dx-dependent data
([f; bounds] = R [dx; 1], into a preallocated buffer that DAQP reads), one
``daqp.Model.update`` (DAQP's ``update_ldp``), one ``daqp.Model.solve``
and one product for the prediction X = S_x dx + S_u U of (26).  The
workspace keeps the active set of the last solve, and the next solve starts
from it (warm start).

Reliability: DAQP's answer is used only if its exit flag is 1 (optimal) and
the solution is finite.  Otherwise the step is solved again by the reference
path, Problem 3 with Clarabel (:meth:`KoopmanMPC.solve_condensed`), and the
result says so (``reference_fallback=True``, status
``"daqp:<exit flag> -> clarabel:<status>"``); if that fails too, the result
carries the documented fallback input of :meth:`KoopmanMPC.fallback` with
``success=False``.  A state outside Delta X_D is handled as by
:class:`KoopmanMPC` (``"infeasible_initial_state"``, no solve).

Timing: ``ControlResult.solve_time`` is the wall time of
:meth:`DaqpKoopmanMPC.solve` up to the construction of its result;
``solver_time`` is DAQP's own reported solve time (without the LDP update),
or Clarabel's when the reference path answered.  ``iterations`` are those of the
solver whose answer is returned.

Obtain one from a design with ``design.controller(formulation="daqp")`` or
:func:`daqp_controller`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import daqp
import numpy as np

from .constraints import Box
from .kmpc import INPUT_SCALE, CondensedQP, KoopmanDesign, KoopmanMPC
from .simulation import ControlResult
from .terminal_set import Polytope

__all__ = ["DAQP_EXITFLAGS", "DAQP_INF", "DaqpKoopmanMPC", "DaqpQP", "daqp_controller", "daqp_form"]

DAQP_INF = 1e30
"""DAQP's infinity: a bound of this magnitude is inactive."""

DAQP_EXITFLAGS = {2: "soft_optimal", 1: "optimal", -1: "infeasible", -2: "cycling", -3: "unbounded",
                  -4: "iteration_limit", -5: "nonconvex", -6: "overdetermined_initial", -7: "time_limit"}
"""Names of DAQP's exit flags (its ``constants.h``)."""

_OPTIMAL = 1


@dataclass(frozen=True)
class DaqpQP:
    """Problem 3 (35) in DAQP's form, in the scaled variable V = U / s (kN).

    minimize 0.5 V'H V + f(dx)'V subject to lb <= V <= ub (33d) and
    lower(dx) <= A V <= upper(dx) ((33e) at k+1..k+N-1, (33f)), with
    f(dx) = f_x dx, lower(dx) = lower_0 + lower_x dx, upper(dx) = upper_0 + upper_x dx.
    Its cost equals that of (35) in N: 0.5 V'HV + f'V = U'H_QP U - G_QP'U.

    Attributes
    ----------
    H : ndarray (n, n)
        2 s^2 H_QP (per kN^2).
    f_x : ndarray (n, 3)
        -s G_x.
    lb, ub : ndarray (n,)
        Simple bounds on V (kN) from (33d); +-``DAQP_INF`` where there is none.
    A : ndarray (m, n)
        General rows, unit norm.
    lower_0, upper_0 : ndarray (m,)
        Constant parts of the row bounds (+-``DAQP_INF`` for a one-sided row).
    lower_x, upper_x : ndarray (m, 3)
        Their dependence on dx.
    scale : float
        s, newtons per unit of V.
    """

    H: np.ndarray
    f_x: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    A: np.ndarray
    lower_0: np.ndarray
    lower_x: np.ndarray
    upper_0: np.ndarray
    upper_x: np.ndarray
    scale: float


def _simple_bounds(C: np.ndarray, b_0: np.ndarray, simple: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounds lb <= V <= ub from the rows C_i V >= b_i that have a single non-zero entry."""
    n = C.shape[1]
    lb, ub = np.full(n, -DAQP_INF), np.full(n, DAQP_INF)
    for i in np.flatnonzero(simple):
        j = int(np.flatnonzero(C[i])[0])
        v = b_0[i] / C[i, j]
        if C[i, j] > 0:
            lb[j] = max(lb[j], v)
        else:
            ub[j] = min(ub[j], v)
    return lb, ub


def daqp_form(qp: CondensedQP, scale: float = INPUT_SCALE) -> DaqpQP:
    """Problem 3 (35) of ``qp`` in DAQP's form: scaled, simple bounds split off, rows normalized and paired.

    Parameters
    ----------
    qp : CondensedQP
        From :func:`drift.kmpc.condensed_qp`.
    scale : float
        s (N per unit of V), default ``INPUT_SCALE`` (kN).
    """
    if not (np.isfinite(scale) and scale > 0):
        raise ValueError(f"scale must be positive and finite, got {scale}")
    s = float(scale)
    C = s * qp.C
    simple = (np.count_nonzero(C, axis=1) == 1) & ~np.any(qp.b_x, axis=1)  # the input box (33d)
    lb, ub = _simple_bounds(C, qp.b_0, simple)
    G, b_0, b_x = C[~simple], qp.b_0[~simple], qp.b_x[~simple]
    norms = np.linalg.norm(G, axis=1)
    if np.any(norms == 0):
        raise ValueError("the condensed QP has a constraint row without decision variables")
    G, b_0, b_x = G / norms[:, None], b_0 / norms, b_x / norms[:, None]
    # merge opposite rows a'V >= l_i, -a'V >= l_j (both sides of a state bound) into l_i <= a'V <= -l_j
    rows, lo0, lox, up0, upx, used = [], [], [], [], [], np.zeros(len(b_0), dtype=bool)
    for i in range(len(b_0)):
        if used[i]:
            continue
        used[i] = True
        opposite = np.flatnonzero(~used & (np.max(np.abs(G + G[i]), axis=1) <= 1e-12))
        rows.append(G[i])
        lo0.append(b_0[i])
        lox.append(b_x[i])
        if len(opposite):
            j = opposite[0]
            used[j] = True
            up0.append(-b_0[j])
            upx.append(-b_x[j])
        else:
            up0.append(DAQP_INF)
            upx.append(np.zeros(3))
    n = C.shape[1]
    return DaqpQP(H=2.0 * s * s * qp.H, f_x=-s * qp.G_x, lb=lb, ub=ub, A=np.array(rows).reshape(-1, n),
                  lower_0=np.array(lo0), lower_x=np.array(lox).reshape(-1, 3), upper_0=np.array(up0),
                  upper_x=np.array(upx).reshape(-1, 3), scale=s)


class DaqpKoopmanMPC(KoopmanMPC):
    """Koopman-MPC, Problem 3 (35), solved by DAQP with a persistent, warm-started workspace.

    The same controller as ``KoopmanMPC(..., formulation="problem3")``, which
    is also its reference path (Clarabel) when DAQP fails; see the module text.

    Parameters
    ----------
    A_D, B_D, Q, R, horizon, state_set, input_set, terminal_set, P, K
        As for :class:`drift.kmpc.KoopmanMPC`.
    solver_options : dict, optional
        Clarabel settings of the reference path.
    warm_start : bool
        Start each DAQP solve from the active set of the previous one
        (default True); False starts every solve from the empty set.
    daqp_settings : dict, optional
        DAQP settings (e.g. ``{"iter_limit": 100, "primal_tol": 1e-8}``), keys
        of ``daqp.Model().settings``; default DAQP's own (primal tolerance
        1e-6 on the unit rows, i.e. 1e-6 kN = 1 mN).
    """

    def __init__(self, A_D: np.ndarray, B_D: np.ndarray, Q: np.ndarray, R: np.ndarray, horizon: int,
                 state_set: Box, input_set: Box, terminal_set: Polytope | None = None, P: np.ndarray | None = None,
                 K: np.ndarray | None = None, solver_options: dict | None = None, warm_start: bool = True,
                 daqp_settings: dict | None = None) -> None:
        super().__init__(A_D, B_D, Q, R, horizon, state_set, input_set, terminal_set=terminal_set, P=P, K=K,
                         formulation="problem3", solver_options=solver_options)
        if not isinstance(warm_start, (bool, np.bool_)):
            raise ValueError(f"warm_start must be a bool, got {warm_start!r}")
        self.warm_start = bool(warm_start)
        self.form = form = daqp_form(self.qp, INPUT_SCALE)
        n, m, N = len(form.lb), len(form.lower_0), self.horizon
        # z = [dx; 1; V] holds the step's data; [f | lb, lower | ub, upper] = R z[:4]
        self._z = np.zeros(4 + n)
        self._z[3] = 1.0
        self._zx, self._zx1, self._zV = self._z[:3], self._z[:4], self._z[4:]
        R = np.zeros((n + 2 * (n + m), 4))
        R[:n, :3] = form.f_x
        R[n:, 3] = np.concatenate([form.lb, form.lower_0, form.ub, form.upper_0])
        R[2 * n:2 * n + m, :3] = form.lower_x
        R[3 * n + m:, :3] = form.upper_x
        self._R = R
        self._rhs = R @ self._zx1  # DAQP reads f and the bounds from these views of one buffer
        self._f, self._blower, self._bupper = self._rhs[:n], self._rhs[n:2 * n + m], self._rhs[2 * n + m:]
        self._cold_sense = np.zeros(n + m, dtype=np.intc)
        # W z = [dx(k); dx(k+1); ...; dx(k+N)] of (26) = [dx; S_x dx + S_u U]
        W = np.zeros((3 * (N + 1), 4 + n))
        W[:3, :3] = np.eye(3)
        W[3:, :3], W[3:, 4:] = self.qp.S_x, self.qp.S_u * form.scale
        self._W = W
        self._cost_x = tuple(tuple(float(v) for v in row) for row in self.qp.cost_x)
        self._xlo, self._xhi = tuple(state_set.lower), tuple(state_set.upper)
        self._model = daqp.Model()
        flag, _ = self._model.setup(np.ascontiguousarray(form.H), self._f, np.ascontiguousarray(form.A),
                                    self._bupper, self._blower)
        if flag < 0:
            raise RuntimeError(f"DAQP setup failed with exit flag {flag} ({DAQP_EXITFLAGS.get(flag, 'unknown')})")
        if daqp_settings:
            unknown = sorted(set(daqp_settings) - set(self._model.settings))
            if unknown:
                raise ValueError(f"unknown DAQP settings {unknown}; known: {sorted(self._model.settings)}")
            self._model.settings = dict(daqp_settings)
        self._cold = True

    def reset(self) -> None:
        """Forget the stored plan and the warm-start active set."""
        super().reset()
        self._cold = True

    @property
    def daqp_settings(self) -> dict:
        """DAQP's current settings."""
        return dict(self._model.settings)

    def solve(self, dx: np.ndarray) -> ControlResult:
        """First input du*(k) (N) of the optimal plan of (35) for the measured deviation dx (3,), or the fallback."""
        t0 = time.perf_counter()
        if not (type(dx) is np.ndarray and dx.shape == (3,)):
            dx = np.reshape(np.asarray(dx, dtype=float), -1)
            if dx.size != 3:
                raise ValueError(f"state deviation dx must have 3 entries, got {dx.size}")
        self._zx[...] = dx
        x0, x1, x2 = self._zx.tolist()
        if not math.isfinite(x0 + x1 + x2):
            raise ValueError(f"state deviation dx must be finite, got {self._zx}")
        (lo0, lo1, lo2), (hi0, hi1, hi2) = self._xlo, self._xhi
        if not (lo0 <= x0 <= hi0 and lo1 <= x1 <= hi1 and lo2 <= x2 <= hi2):
            x = self._zx.copy()
            du, how = self.fallback(x)
            return ControlResult(du=du, success=False, status="infeasible_initial_state",
                                 solve_time=time.perf_counter() - t0, fallback=how)
        np.matmul(self._R, self._zx1, out=self._rhs)
        if self._cold or not self.warm_start:
            self._model.update(f=self._f, blower=self._blower, bupper=self._bupper, sense=self._cold_sense)
        else:
            self._model.update(f=self._f, blower=self._blower, bupper=self._bupper)
        V, fval, flag, info = self._model.solve()
        if flag != _OPTIMAL:
            return self._reference(DAQP_EXITFLAGS.get(flag, f"exitflag_{flag}"), t0)
        if not (math.isfinite(V.dot(V)) and math.isfinite(fval)):
            return self._reference("non_finite_solution", t0)
        self._zV[...] = V
        (c00, c01, c02), (c10, c11, c12), (c20, c21, c22) = self._cost_x
        cost = fval + x0 * (c00 * x0 + c01 * x1 + c02 * x2) + x1 * (c10 * x0 + c11 * x1 + c12 * x2) \
            + x2 * (c20 * x0 + c21 * x1 + c22 * x2)  # (34a) = 0.5 V'HV + f'V + dx' cost_x dx
        plan = (V * self.form.scale).reshape(self.horizon, 2)
        pred = (self._W @ self._z).reshape(self.horizon + 1, 3)
        self._plan, self._plan_index, self._cold = plan, 0, False
        return ControlResult(du=plan[0].copy(), success=True, status="optimal", solve_time=time.perf_counter() - t0,
                             iterations=info["iterations"], dx_pred=pred, du_pred=plan, cost=cost,
                             solver_time=info["solve_time"])

    def _reference(self, daqp_status: str, t0: float) -> ControlResult:
        """Solve (35) with Clarabel after a DAQP failure; the documented fallback if that fails too."""
        self._cold = True  # the active set of a failed solve is no start for the next one
        dx = self._zx.copy()
        ok, status, iters, plan, cost = self.solve_condensed(dx)
        status = f"daqp:{daqp_status} -> clarabel:{status}"
        if ok:
            self._plan, self._plan_index = plan, 0
            return ControlResult(du=plan[0].copy(), success=True, status=status, solve_time=time.perf_counter() - t0,
                                 iterations=iters, dx_pred=self.predict(dx, plan), du_pred=plan, cost=cost,
                                 reference_fallback=True, solver_time=self.last_solver_time)
        du, how = self.fallback(dx)
        return ControlResult(du=du, success=False, status=status, solve_time=time.perf_counter() - t0,
                             iterations=iters, fallback=how, reference_fallback=True,
                             solver_time=self.last_solver_time)


def daqp_controller(design: KoopmanDesign, terminal: bool = True, solver_options: dict | None = None,
                    **options) -> DaqpKoopmanMPC:
    """A fresh :class:`DaqpKoopmanMPC` for ``design`` (``terminal=False``: without (33f) and (34c)).

    ``solver_options`` are the Clarabel settings of the reference path;
    further keyword ``options`` (``warm_start``, ``daqp_settings``) go to
    :class:`DaqpKoopmanMPC`.  Also reached as ``design.controller(formulation="daqp")``.
    """
    d = design
    return DaqpKoopmanMPC(d.dmdc.A_D, d.dmdc.B_D, d.Q, d.R, d.horizon, d.state_set, d.input_set,
                          terminal_set=d.terminal_set if terminal else None, P=d.terminal.P if terminal else None,
                          K=d.terminal.K, solver_options=solver_options, **options)
