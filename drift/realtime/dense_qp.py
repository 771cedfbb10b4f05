"""The dense QP solver DAQP (Arnstroem, Bemporad & Axehill, 2022): one workspace for every DAQP call.

DAQP solves  minimize 0.5 x'Hx + f'x  subject to  blower <= [x; A x] <= bupper  (the first n bounds are simple
bounds on x; +-:data:`DAQP_INF` for none).  :class:`DaqpWorkspace` makes every call into DAQP, warm-started on a
persistent QP form (the RTI's feedback QP, Problem 3, the phase-1 QP of :class:`InfeasibilityCheck`) or from scratch
(the SQP's QPs, :func:`solve_dense_qp`); every solve returns a :class:`DenseQPSolution`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, NamedTuple

import daqp
import numpy as np

__all__ = [
    "DAQP_INF",
    "DAQP_EXITFLAGS",
    "DAQP_OPTIMAL",
    "DAQP_INFEASIBLE",
    "DAQP_SETTINGS",
    "DenseQPSolution",
    "DaqpWorkspace",
    "DAQP_RESCALED_FLAGS",
    "solve_dense_qp",
    "InfeasibilityCertificate",
    "InfeasibilityCheck",
]

DAQP_INF = 1e30
"""DAQP's infinity: a bound of this magnitude is inactive."""

DAQP_EXITFLAGS = {
    2: "soft_optimal",
    1: "optimal",
    -1: "infeasible",
    -2: "cycling",
    -3: "unbounded",
    -4: "iteration_limit",
    -5: "nonconvex",
    -6: "overdetermined_initial",
    -7: "time_limit",
}
"""Names of DAQP's exit flags (its ``constants.h``); an unknown flag n is named ``"exitflag_<n>"``."""

DAQP_OPTIMAL = 1
"""The exit flag of an optimal solution."""

DAQP_INFEASIBLE = -1
"""The exit flag of DAQP's verdict "infeasible" (a verdict without a certificate: see :class:`InfeasibilityCheck`)."""

DAQP_SETTINGS: tuple[str, ...] = tuple(daqp.Model().settings)
"""The names of DAQP's settings (the keys of ``daqp.Model().settings``: ``"primal_tol"``, ``"iter_limit"``, ...)."""


def _exit_status(flag: int) -> str:
    """The name of DAQP's exit flag (:data:`DAQP_EXITFLAGS`)."""
    return DAQP_EXITFLAGS.get(flag) or f"exitflag_{int(flag)}"


class DenseQPSolution(NamedTuple):
    """Result of one DAQP solve (a named tuple: cheap to build once per solve).

    Attributes
    ----------
    x : ndarray (n,)
        Primal solution (meaningful only if ``flag >= 1``).
    lam : ndarray (n + m,)
        Multipliers of the simple bounds, then of the rows of A.
    flag : int (:data:`DAQP_EXITFLAGS`)
    iterations, solve_time : int, float
        Active-set iterations and DAQP's own solve time (s), of both solves if the QP was rescaled.
    fval : float
        DAQP's objective value 0.5 x'Hx + f'x.
    rescaled : bool
        Whether the answer is the Jacobi-scaled QP's (:func:`solve_dense_qp`).
    """

    x: np.ndarray
    lam: np.ndarray
    flag: int
    iterations: int
    solve_time: float
    fval: float
    rescaled: bool = False

    @property
    def status(self) -> str:
        """The name of the exit flag (:data:`DAQP_EXITFLAGS`)."""
        return _exit_status(self.flag)

    @property
    def optimal(self) -> bool:
        """Whether DAQP reports an optimal solution (exit flag >= 1)."""
        return self.flag >= DAQP_OPTIMAL


_solution = tuple.__new__  # DenseQPSolution from all its fields, without the keyword handling of its constructor


class DaqpWorkspace:
    """DAQP for one QP form: set up once, then updated and solved, each solve warm-started from the last.

    :meth:`setup` hands DAQP the QP (and factorizes the Hessian) and keeps the arrays ``f``, ``bupper``,
    ``blower`` it was given as attributes: DAQP keeps pointers to them and reads the data in place.
    :meth:`update` passes a new linear term or bounds, :meth:`solve` solves from the last working set, and after
    :meth:`reset` the next update starts from the empty one.  :meth:`solve_new` solves a QP from scratch.

    Parameters
    ----------
    settings : mapping, optional
        DAQP settings (keys of :data:`DAQP_SETTINGS`, else ValueError), applied after each successful
        :meth:`setup`.  Default: DAQP's own.
    """

    def __init__(self, settings: Mapping[str, Any] | None = None) -> None:
        settings = dict(settings or {})
        unknown = sorted(set(settings) - set(DAQP_SETTINGS))
        if unknown:
            raise ValueError(f"unknown DAQP settings {unknown}; known: {sorted(DAQP_SETTINGS)}")
        self._settings = settings
        self._model = daqp.Model()
        self._cold = False  # a workspace just set up has the empty working set
        self._cold_sense = np.zeros(0, dtype=np.intc)

    @property
    def settings(self) -> dict:
        """DAQP's current settings."""
        return dict(self._model.settings)

    @property
    def cold(self) -> bool:
        """Whether the next :meth:`update` starts from the empty working set (after :meth:`reset`)."""
        return self._cold

    def setup(
        self,
        H: np.ndarray,
        f: np.ndarray,
        A: np.ndarray,
        bupper: np.ndarray,
        blower: np.ndarray,
        name: str | None = None,
    ) -> bool:
        """Hand DAQP the QP (module docstring), keeping ``f``, ``bupper``, ``blower`` as its buffers; whether DAQP
        accepted it (setup exit flag >= 0).

        Parameters
        ----------
        H, A : ndarray (n, n), (m, n)
            Hessian (symmetric positive definite) and general rows.
        f, bupper, blower : ndarray (n,), (n + m,), (n + m,)
            Linear term and bounds, C-contiguous float (DAQP reads them in place).
        name : str, optional
            What the QP is: a failed setup then raises RuntimeError naming it instead of returning False.
        """
        self.f, self.bupper, self.blower = f, bupper, blower
        flag, _ = self._model.setup(np.ascontiguousarray(H), f, np.ascontiguousarray(A), bupper, blower)
        self._cold, self._cold_sense = False, np.zeros(np.size(bupper), dtype=np.intc)
        if flag < 0:
            if name is None:
                return False
            raise RuntimeError(f"DAQP setup of {name} failed with exit flag {flag} ({_exit_status(flag)})")
        if self._settings:
            self._model.settings = self._settings
        return True

    def reset(self) -> None:
        """Start the next solve from the empty working set: the next :meth:`update` passes it to DAQP."""
        self._cold = True

    def update(
        self, f: np.ndarray | None = None, bupper: np.ndarray | None = None, blower: np.ndarray | None = None
    ) -> int:
        """New linear term and bounds for the next :meth:`solve`, copied into the buffers DAQP reads; returns DAQP's
        exit flag of the update (< 0, e.g., for crossed bounds).

        Parameters
        ----------
        f, bupper, blower : ndarray, optional
            Linear term (n,) and bounds (n + m,); DAQP is told of each one given (after :meth:`reset` also of
            the empty working set).
        """
        if f is not None and f is not self.f:
            self.f[:] = f
            f = self.f
        if bupper is not None and bupper is not self.bupper:
            self.bupper[:] = bupper
            bupper = self.bupper
        if blower is not None and blower is not self.blower:
            self.blower[:] = blower
            blower = self.blower
        if self._cold:
            self._cold = False
            return self._model.update(f=f, bupper=bupper, blower=blower, sense=self._cold_sense)
        return self._model.update(f=f, bupper=bupper, blower=blower)

    def solve(self) -> DenseQPSolution:
        """Solve the QP as set up and updated, from the working set of the last solve."""
        x, fval, flag, info = self._model.solve()
        return _solution(DenseQPSolution, (x, info["lam"], flag, info["iterations"], info["solve_time"], fval, False))

    def bounds_read_in_place(self) -> bool:
        """Whether an update of ``f`` alone makes DAQP reread the bounds from their buffers: the probe crosses the first
        bound pair in the buffers (DAQP reports the infeasibility only if it reads them), then restores the QP."""
        lower = self.blower[0]
        self.blower[0] = self.bupper[0] + 1.0
        try:
            reads = self._model.update(f=self.f) < 0
        finally:
            self.blower[0] = lower
            self._model.update(f=self.f, blower=self.blower, bupper=self.bupper)
        return bool(reads)

    @staticmethod
    def solve_new(
        H: np.ndarray, f: np.ndarray, A: np.ndarray, bupper: np.ndarray, blower: np.ndarray, **settings: Any
    ) -> DenseQPSolution:
        """Solve one QP from scratch: setup, a solve from the empty working set and teardown in one call.

        Parameters
        ----------
        H, f, A, bupper, blower : ndarray
            The QP, as for :meth:`setup` (H and A C-contiguous).
        **settings
            DAQP settings (keys of :data:`DAQP_SETTINGS`).
        """
        x, fval, flag, info = daqp.solve(H, f, A, bupper, blower, **settings)
        return DenseQPSolution(x, info["lam"], flag, info["iterations"], info["solve_time"], fval)


DAQP_RESCALED_FLAGS = frozenset({-2, -3, -4})
"""DAQP's exit flags after which :func:`solve_dense_qp` solves the Jacobi-scaled QP: cycling, unbounded (with a
positive definite Hessian a numerical failure) and the iteration limit."""


def solve_dense_qp(
    H: np.ndarray,
    f: np.ndarray,
    A: np.ndarray,
    bupper: np.ndarray,
    blower: np.ndarray,
    primal_tol: float = 1e-9,
    iter_limit: int = 2000,
    rescale: bool = True,
) -> DenseQPSolution:
    """Solve one new QP with DAQP from scratch (:meth:`DaqpWorkspace.solve_new`), Jacobi-scaled if that fails.

    DAQP's tolerances are absolute, and on a badly scaled QP it can cycle or run to its iteration limit on a QP
    that has a solution.  After a flag of :data:`DAQP_RESCALED_FLAGS` (with ``rescale``) the QP is solved once
    more in y = x / d, d_i = 1 / sqrt(H_ii) (a unit diagonal), and that answer is returned in x with
    ``rescaled=True``; a Hessian whose diagonal is not positive and finite is not rescaled.

    Parameters
    ----------
    H, f, A, bupper, blower : ndarray
        The QP, as for :meth:`DaqpWorkspace.setup` (H and A C-contiguous).
    primal_tol, iter_limit : float, int
        DAQP's primal feasibility tolerance and iteration limit of each solve.  Defaults: 1e-9 and 2000.
    rescale : bool
        Solve the Jacobi-scaled QP after a failure of :data:`DAQP_RESCALED_FLAGS`.  Default: True.
    """
    first = DaqpWorkspace.solve_new(H, f, A, bupper, blower, primal_tol=primal_tol, iter_limit=iter_limit)
    diag = np.diag(H) if rescale and first.flag in DAQP_RESCALED_FLAGS else None
    if diag is None or not (np.all(diag > 0) and np.all(np.isfinite(diag))):
        return first
    n = H.shape[0]
    d = 1.0 / np.sqrt(diag)
    bu, bl = bupper.copy(), blower.copy()
    for b in (bu, bl):  # simple bounds x_i in [bl_i, bu_i] become y_i in [bl_i / d_i, bu_i / d_i]; infinities stay
        finite = np.abs(b[:n]) < DAQP_INF
        b[:n][finite] /= d[finite]
    scaled = DaqpWorkspace.solve_new(
        np.ascontiguousarray(H * d[:, None] * d[None, :]),
        f * d,
        np.ascontiguousarray(A * d[None, :]),
        bu,
        bl,
        primal_tol=primal_tol,
        iter_limit=iter_limit,
    )
    lam = np.array(scaled.lam, dtype=float)
    lam[:n] /= d  # H x + f + lam_x + A' lam_A = 0 in x: the simple bounds' multipliers scale by 1 / d
    return DenseQPSolution(
        scaled.x * d,
        lam,
        scaled.flag,
        first.iterations + scaled.iterations,
        first.solve_time + scaled.solve_time,
        scaled.fval,
        True,
    )


class InfeasibilityCertificate(NamedTuple):
    """What :meth:`InfeasibilityCheck.certify` proved about  lb <= x <= ub, blower <= A x <= bupper.

    Attributes
    ----------
    infeasible : bool
        Whether the constraints are proved infeasible: ``margin`` exceeds the check's tolerance.
    margin : float
        A proved lower bound on the largest row violation of every x in the box (units of the rows; -inf if
        the multipliers prove nothing).
    multipliers : ndarray (m,)
        The phase-1 multipliers y of the rows (> 0: upper bound, < 0: lower bound).
    status, iterations, solve_time : str, int, float
        Of DAQP's solve of the phase-1 QP (its own time, s).
    """

    infeasible: bool
    margin: float
    multipliers: np.ndarray
    status: str
    iterations: int
    solve_time: float


class InfeasibilityCheck:
    """A checked infeasibility certificate for  lb <= x <= ub, blower <= A x <= bupper  (fixed A and box); ValueError
    for bad shapes, a box not finite or empty, or ``delta``, ``tol`` not positive and finite, RuntimeError if DAQP's
    setup fails.

    The phase-1 QP  minimize 0.5 (||s||^2 + delta ||x||^2)  subject to  lb <= x <= ub,
    blower <= A x + s <= bupper  is always feasible; DAQP solves it on a :class:`DaqpWorkspace` set up
    once (warm-started), and only the row bounds change per call.  Its multipliers y of the rows
    are then checked, independently of how they were found (a Farkas lemma with the box): every x
    of the box has

        min over the box of (A'y)'x  <=  y'A x  <=  beta(y) + v(x) ||y||_1,
        beta(y) = sum over y_i > 0 of y_i bupper_i + sum over y_i < 0 of y_i blower_i,

    where v(x) is the largest row violation of x.  So every x of the box violates some row by at
    least  margin = (min over the box of (A'y)'x - beta(y)) / ||y||_1, less a bound on the rounding
    of these sums.  A margin above ``tol`` proves the constraints infeasible to that tolerance.

    Parameters
    ----------
    A : ndarray (m, n)
        Constraint rows.
    lb, ub : ndarray (n,)
        The box, finite, lb <= ub.
    delta : float
        Weight of ||x||^2 in the phase-1 QP, > 0 (DAQP needs it), small since it perturbs the multipliers.
        Default: 1e-6.
    tol : float
        Smallest margin taken as proof, > 0.  Default: 1e-6, DAQP's default primal tolerance.
    """

    def __init__(self, A: np.ndarray, lb: np.ndarray, ub: np.ndarray, delta: float = 1e-6, tol: float = 1e-6) -> None:
        A = np.array(A, dtype=float, ndmin=2)
        m, n = A.shape
        lb, ub = np.array(lb, dtype=float).reshape(-1), np.array(ub, dtype=float).reshape(-1)
        if lb.shape != (n,) or ub.shape != (n,):
            raise ValueError(f"lb and ub must have {n} entries (the columns of A), got {lb.size} and {ub.size}")
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(lb)) and np.all(np.isfinite(ub))):
            raise ValueError("A and the box lb <= x <= ub must be finite")
        if np.any(lb > ub):
            raise ValueError(f"the box is empty: lb > ub at entries {np.flatnonzero(lb > ub).tolist()}")
        for name, v in (("delta", delta), ("tol", tol)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be positive and finite, got {v!r}")
        self.A, self.lb, self.ub, self.delta, self.tol = A, lb, ub, float(delta), float(tol)
        self._n, self._m = n, m
        self._box_abs = np.maximum(np.abs(lb), np.abs(ub))
        H = np.diag(np.concatenate([np.full(n, float(delta)), np.ones(m)]))
        A1 = np.ascontiguousarray(np.hstack([A, np.eye(m)]))
        free = np.full(m, DAQP_INF)
        self._bupper = np.concatenate([ub, free, np.zeros(m)])
        self._blower = np.concatenate([lb, -free, np.zeros(m)])
        self._daqp = DaqpWorkspace()
        self._daqp.setup(H, np.zeros(n + m), A1, self._bupper, self._blower, name="the phase-1 QP")

    def reset(self) -> None:
        """Start the next :meth:`certify` from no active constraint: the same calls then repeat the same work."""
        self._daqp.reset()

    def certify(self, blower: np.ndarray, bupper: np.ndarray) -> InfeasibilityCertificate:
        """Try to prove  lb <= x <= ub, blower <= A x <= bupper  infeasible (``infeasible`` False: no proof found).

        Parameters
        ----------
        blower, bupper : ndarray (m,)
            Bounds of the rows, not NaN (else ValueError); entries of magnitude >= :data:`DAQP_INF` are absent.
        """
        m = self._m
        if np.shape(blower) != (m,) or np.shape(bupper) != (m,):
            raise ValueError(f"blower and bupper must have {m} entries, got {np.shape(blower)}, {np.shape(bupper)}")
        if np.isnan(blower).any() or np.isnan(bupper).any():
            raise ValueError("blower and bupper must not be NaN")
        rows = slice(self._n + m, None)
        self._blower[rows], self._bupper[rows] = np.maximum(blower, -DAQP_INF), np.minimum(bupper, DAQP_INF)
        self._daqp.update(bupper=self._bupper, blower=self._blower)
        sol = self._daqp.solve()
        y, flag = np.array(sol.lam[rows]), sol.flag
        status, iterations, seconds = sol.status, int(sol.iterations), float(sol.solve_time)
        up, lo = y > 0, y < 0
        norm = float(np.abs(y).sum())
        if (
            flag < DAQP_OPTIMAL
            or not (norm > 0 and math.isfinite(norm))
            or np.any(np.abs(bupper[up]) >= DAQP_INF)
            or np.any(np.abs(blower[lo]) >= DAQP_INF)
        ):
            return InfeasibilityCertificate(False, -math.inf, y, status, iterations, seconds)
        terms = np.concatenate([y[up] * bupper[up], y[lo] * blower[lo]])
        r = self.A.T @ y
        box_min = np.minimum(r * self.lb, r * self.ub)
        # rounding of the two sums and of A'y: a few units of the last place of their absolute sums
        rounding = (
            8
            * np.finfo(float).eps
            * (m * float(np.abs(terms).sum()) + (m + self._n) * float((np.abs(self.A.T) @ np.abs(y)) @ self._box_abs))
        )
        margin = (float(box_min.sum()) - float(terms.sum()) - rounding) / norm
        return InfeasibilityCertificate(margin > self.tol, margin, y, status, iterations, seconds)
