"""Real-time Koopman-MPC: Problem 3 (35) solved by DAQP with a persistent workspace and warm start.

:class:`DaqpKoopmanMPC` solves the condensed QP (35) of a reference
:class:`drift.koopman.mpc.KoopmanMPC` (its ``qp``, built by
:func:`drift.koopman.qp.condensed_qp`) with the dense dual active-set solver
DAQP (Arnstroem, Bemporad & Axehill, 2022).  Everything that does not depend on
the measured deviation dx(k) is computed once, in
:func:`drift.koopman.qp.daqp_form`.  A step then costs one matrix-vector
product for all dx-dependent data ([f; bounds] = R [dx; 1], into a
preallocated buffer that DAQP reads), one ``daqp.Model.update`` (DAQP's
``update_ldp``), one ``daqp.Model.solve`` and one product for the prediction
X = S_x dx + S_u U of (26).  The workspace keeps the active set of the last
solve, and the next solve starts from it (warm start).

Reliability: DAQP's answer is used only if its exit flag is 1 (optimal) and
the solution is finite.  Otherwise the step is solved by the reference
(usually Problem 3 with Clarabel), which also holds the plan of the documented
fallback input; the result says so (``reference_fallback=True``, status
``"daqp:<exit flag> -> <reference solver>:<status>"``).  A state outside
Delta X_D goes to the reference directly, which reports the failure
(``"infeasible_initial_state"``) and applies its fallback.  This is the way
:class:`drift.control.sqp.SQPNMPC` holds its IPOPT reference.

Timing: ``ControlResult.solve_time`` is the wall time of
:meth:`DaqpKoopmanMPC.solve` up to the construction of its result;
``solver_time`` is DAQP's own reported solve time (without the LDP update),
or the reference solver's when the reference answered.  ``iterations`` are
those of the solver whose answer is returned.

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

from ..control.base import ControlResult
from ..control.daqp_solver import DAQP_OPTIMAL, daqp_status
from .mpc import KoopmanMPC
from .qp import daqp_form

__all__ = ["DaqpKoopmanMPC"]


class DaqpKoopmanMPC:
    """Koopman-MPC, Problem 3 (35), solved by DAQP with a persistent, warm-started workspace.

    Parameters
    ----------
    reference : KoopmanMPC
        The problem (its ``qp``, sets and fallback gain) and the solver of the
        steps DAQP cannot answer; ``KoopmanMPC(..., solver="clarabel")`` solves
        the same Problem 3.
    warm_start : bool
        Start each DAQP solve from the active set of the previous one
        (default True); False starts every solve from the empty set.
    daqp_settings : mapping, optional
        DAQP settings (e.g. ``{"iter_limit": 100, "primal_tol": 1e-8}``), keys
        of ``daqp.Model().settings``; default DAQP's own (primal tolerance
        1e-6 on the unit rows, i.e. 1e-6 kN = 1 mN).

    Raises
    ------
    ValueError
        ``reference`` is not a KoopmanMPC, ``warm_start`` is not a bool, or a
        DAQP setting is unknown.
    RuntimeError
        DAQP's setup fails.
    """

    def __init__(
        self, reference: KoopmanMPC, warm_start: bool = True, daqp_settings: Mapping[str, Any] | None = None
    ) -> None:
        if not isinstance(reference, KoopmanMPC):
            raise ValueError(f"reference must be a KoopmanMPC, got {type(reference).__name__}")
        if not isinstance(warm_start, (bool, np.bool_)):
            raise ValueError(f"warm_start must be a bool, got {warm_start!r}")
        self.reference = reference
        self.horizon = N = reference.horizon
        self.qp = reference.qp
        self.warm_start = bool(warm_start)
        self.form = form = daqp_form(self.qp)
        n, m = len(form.lb), len(form.lower_0)
        # z = [dx; 1; V] holds the step's data; [f | lb, lower | ub, upper] = R z[:4]
        self._z = np.zeros(4 + n)
        self._z[3] = 1.0
        self._zx, self._zx1, self._zV = self._z[:3], self._z[:4], self._z[4:]
        R = np.zeros((n + 2 * (n + m), 4))
        R[:n, :3] = form.f_x
        R[n:, 3] = np.concatenate([form.lb, form.lower_0, form.ub, form.upper_0])
        R[2 * n : 2 * n + m, :3] = form.lower_x
        R[3 * n + m :, :3] = form.upper_x
        self._R = R
        self._rhs = R @ self._zx1  # DAQP reads f and the bounds from these views of one buffer
        self._f, self._blower, self._bupper = self._rhs[:n], self._rhs[n : 2 * n + m], self._rhs[2 * n + m :]
        self._cold_sense = np.zeros(n + m, dtype=np.intc)
        # W z = [dx(k); dx(k+1); ...; dx(k+N)] of (26) = [dx; S_x dx + S_u U]
        W = np.zeros((3 * (N + 1), 4 + n))
        W[:3, :3] = np.eye(3)
        W[3:, :3], W[3:, 4:] = self.qp.S_x, self.qp.S_u * form.scale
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
        self._cold = True

    def reset(self) -> None:
        """Forget the reference's plan and the warm-start active set."""
        self.reference.reset()
        self._cold = True

    @property
    def daqp_settings(self) -> dict:
        """DAQP's current settings."""
        return dict(self._model.settings)

    def solve(self, dx: np.ndarray) -> ControlResult:
        """First input du*(k) (N) of the optimal plan of (35) for the measured deviation, or the fallback.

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
            ``dx`` does not have 3 entries or is not finite.
        """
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
            res = self.reference.solve(self._zx.copy())  # reports the failure and applies the fallback
            return dataclasses.replace(res, solve_time=time.perf_counter() - t0)
        np.matmul(self._R, self._zx1, out=self._rhs)
        if self._cold or not self.warm_start:
            self._model.update(f=self._f, blower=self._blower, bupper=self._bupper, sense=self._cold_sense)
        else:
            self._model.update(f=self._f, blower=self._blower, bupper=self._bupper)
        V, fval, flag, info = self._model.solve()
        if flag != DAQP_OPTIMAL:
            return self._from_reference(daqp_status(flag), t0)
        if not (math.isfinite(V.dot(V)) and math.isfinite(fval)):
            return self._from_reference("non_finite_solution", t0)
        self._zV[...] = V
        (c00, c01, c02), (c10, c11, c12), (c20, c21, c22) = self._cost_x
        cost = (
            fval
            + x0 * (c00 * x0 + c01 * x1 + c02 * x2)
            + x1 * (c10 * x0 + c11 * x1 + c12 * x2)
            + x2 * (c20 * x0 + c21 * x1 + c22 * x2)
        )  # (34a) = 0.5 V'HV + f'V + dx' cost_x dx
        plan = (V * self.form.scale).reshape(self.horizon, 2)
        pred = (self._W @ self._z).reshape(self.horizon + 1, 3)
        self.reference.set_plan(plan, 0)
        self._cold = False
        return ControlResult(
            du=plan[0].copy(),
            success=True,
            status="optimal",
            solve_time=time.perf_counter() - t0,
            iterations=info["iterations"],
            dx_pred=pred,
            du_pred=plan,
            cost=cost,
            solver_time=info["solve_time"],
        )

    def _from_reference(self, daqp_reason: str, t0: float) -> ControlResult:
        """Solve the step with the reference after a DAQP failure (its fallback if that fails too)."""
        self._cold = True  # the active set of a failed solve is no start for the next one
        res = self.reference.solve(self._zx.copy())
        return dataclasses.replace(
            res,
            status=f"daqp:{daqp_reason} -> {self.reference.solver}:{res.status}",
            solve_time=time.perf_counter() - t0,
            reference_fallback=True,
        )

    def __repr__(self) -> str:
        return f"DaqpKoopmanMPC(N={self.horizon}, reference={self.reference!r}, warm_start={self.warm_start})"
