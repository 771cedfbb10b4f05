"""The dense QP solver DAQP (Arnstroem, Bemporad & Axehill, 2022) as the real-time paths use it.

Both fast paths solve dense QPs with DAQP: the SQP of Problem 1
(:mod:`drift.control.sqp`) one per iteration through :func:`solve_dense_qp`,
the Koopman-MPC of Problem 3 (:mod:`drift.koopman.daqp_mpc`) one per step on a
persistent ``daqp.Model``.  This module holds what they share: DAQP's
infinity, the names of its exit flags, and a named result.

DAQP solves  minimize 0.5 x'Hx + f'x  subject to  blower <= [x; A x] <= bupper,
where the first n entries of the bounds are simple bounds on x and the
others bound the rows of A.

DAQP's verdict "infeasible" comes without a certificate (its multipliers are not one).
:class:`InfeasibilityCheck` supplies one: a phase-1 QP, solved by DAQP, gives multipliers y of the
rows, and a Farkas-type inequality, evaluated in the original constraint space, proves from y
that no x of the box satisfies the rows (see :meth:`InfeasibilityCheck.certify`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import daqp
import numpy as np

__all__ = [
    "DAQP_INF",
    "DAQP_EXITFLAGS",
    "DAQP_OPTIMAL",
    "DAQP_INFEASIBLE",
    "daqp_status",
    "DenseQPSolution",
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
"""Names of DAQP's exit flags (its ``constants.h``)."""

DAQP_OPTIMAL = 1
"""The exit flag of an optimal solution."""

DAQP_INFEASIBLE = -1
"""The exit flag of DAQP's verdict "infeasible" (a verdict without a certificate: see :class:`InfeasibilityCheck`)."""


def daqp_status(flag: int) -> str:
    """Name of DAQP's exit flag ``flag`` (``"exitflag_<n>"`` for an unknown one).

    Parameters
    ----------
    flag : int
        Exit flag returned by DAQP.

    Returns
    -------
    str
    """
    return DAQP_EXITFLAGS.get(int(flag), f"exitflag_{int(flag)}")


class DenseQPSolution(NamedTuple):
    """Result of one DAQP solve (a named tuple: cheap to build once per SQP iteration).

    Attributes
    ----------
    x : ndarray (n,)
        Primal solution (meaningful only if ``flag >= 1``).
    lam : ndarray (n + m,)
        Multipliers of the simple bounds, then of the rows of A.
    flag : int
        DAQP's exit flag (1 optimal; see :data:`DAQP_EXITFLAGS`).
    status : str
        Its name.
    iterations : int
        Active-set iterations (of both solves if the QP was rescaled).
    solve_time : float
        DAQP's own solve time (s; of both solves if the QP was rescaled).
    rescaled : bool
        Whether the returned answer is that of the Jacobi-scaled QP, solved after DAQP failed on the QP as
        given (see :func:`solve_dense_qp`).
    """

    x: np.ndarray
    lam: np.ndarray
    flag: int
    status: str
    iterations: int
    solve_time: float
    rescaled: bool = False

    @property
    def optimal(self) -> bool:
        """Whether DAQP reports an optimal solution (exit flag >= 1)."""
        return self.flag >= DAQP_OPTIMAL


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
    """Solve one dense QP with DAQP (see the module docstring for the form).

    DAQP's tolerances are absolute, and on a badly scaled QP (condensed Hessians whose diagonal spans 1e-2 to
    1e10 and more, as the NMPC's far from its reference) it can report cycling or run to its iteration limit
    on a QP that has a solution.  When it ends with one of :data:`DAQP_RESCALED_FLAGS` and ``rescale`` is
    True, the QP is solved once more in the variables y = x / d with d_i = 1 / sqrt(H_ii) (Jacobi scaling:
    the scaled Hessian has a unit diagonal), and that answer is returned in the original variables, with
    ``rescaled=True``.  A QP that DAQP solves as given is answered by that first solve alone, and so is one
    whose Hessian has a diagonal entry that is not positive and finite (it has no such scaling).

    Parameters
    ----------
    H : ndarray (n, n)
        Hessian, symmetric positive definite, C-contiguous.
    f : ndarray (n,)
        Linear term.
    A : ndarray (m, n)
        General constraint rows, C-contiguous.
    bupper, blower : ndarray (n + m,)
        Upper and lower bounds: simple bounds on x, then the rows of A;
        +-:data:`DAQP_INF` for none.
    primal_tol : float
        DAQP's primal feasibility tolerance.
    iter_limit : int
        DAQP's iteration limit (of each solve).
    rescale : bool
        Solve the Jacobi-scaled QP after a failure of :data:`DAQP_RESCALED_FLAGS`.

    Returns
    -------
    DenseQPSolution
    """
    x, _, flag, info = daqp.solve(H, f, A, bupper, blower, primal_tol=primal_tol, iter_limit=iter_limit)
    diag = np.diag(H) if rescale and flag in DAQP_RESCALED_FLAGS else None
    if diag is None or not (np.all(diag > 0) and np.all(np.isfinite(diag))):
        return DenseQPSolution(
            x, info["lam"], flag, DAQP_EXITFLAGS.get(flag) or daqp_status(flag), info["iterations"], info["solve_time"]
        )
    n = H.shape[0]
    d = 1.0 / np.sqrt(diag)
    bu, bl = bupper.copy(), blower.copy()
    for b in (bu, bl):  # simple bounds x_i in [bl_i, bu_i] become y_i in [bl_i / d_i, bu_i / d_i]; infinities stay
        finite = np.abs(b[:n]) < DAQP_INF
        b[:n][finite] /= d[finite]
    y, _, flag2, info2 = daqp.solve(
        np.ascontiguousarray(H * d[:, None] * d[None, :]),
        f * d,
        np.ascontiguousarray(A * d[None, :]),
        bu,
        bl,
        primal_tol=primal_tol,
        iter_limit=iter_limit,
    )
    lam = np.array(info2["lam"], dtype=float)
    lam[:n] /= d  # H x + f + lam_x + A' lam_A = 0 in x: the simple bounds' multipliers scale by 1 / d
    return DenseQPSolution(
        y * d,
        lam,
        flag2,
        DAQP_EXITFLAGS.get(flag2) or daqp_status(flag2),
        info["iterations"] + info2["iterations"],
        info["solve_time"] + info2["solve_time"],
        True,
    )


class InfeasibilityCertificate(NamedTuple):
    """What :meth:`InfeasibilityCheck.certify` proved about  lb <= x <= ub, blower <= A x <= bupper.

    Attributes
    ----------
    infeasible : bool
        Whether the constraints are proved infeasible: ``margin`` exceeds the check's tolerance.
    margin : float
        A proved lower bound on the largest row violation, max_i max(blower_i - a_i'x, a_i'x - bupper_i, 0),
        of every x in the box (in the units of the rows; -inf if the multipliers prove nothing).
    multipliers : ndarray (m,)
        The phase-1 multipliers y of the rows (> 0: upper bound, < 0: lower bound) the proof uses.
    status : str
        DAQP's status of the phase-1 QP.
    iterations : int
        Its active-set iterations.
    solve_time : float
        DAQP's own solve time of the phase-1 QP (s).
    """

    infeasible: bool
    margin: float
    multipliers: np.ndarray
    status: str
    iterations: int
    solve_time: float


class InfeasibilityCheck:
    """A checked infeasibility certificate for  lb <= x <= ub, blower <= A x <= bupper  (fixed A and box).

    The phase-1 QP  minimize 0.5 (||s||^2 + delta ||x||^2)  subject to  lb <= x <= ub,
    blower <= A x + s <= bupper  is always feasible; DAQP solves it on a persistent, warm-started
    workspace set up once, and only the row bounds change per call.  Its multipliers y of the rows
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
        Weight of ||x||^2 in the phase-1 QP (> 0, which DAQP needs); small, since it perturbs the
        multipliers.  Default 1e-6.
    tol : float
        Smallest margin taken as proof, > 0.  Default 1e-6, DAQP's default primal tolerance: no x
        satisfies the rows to DAQP's tolerance.

    Raises
    ------
    ValueError
        Shapes that do not match, a box that is not finite or empty, a ``delta`` or ``tol`` that is
        not positive and finite.
    RuntimeError
        DAQP's setup fails.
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
        self._model = daqp.Model()
        flag, _ = self._model.setup(H, np.zeros(n + m), A1, self._bupper, self._blower)
        if flag < 0:
            raise RuntimeError(f"DAQP setup of the phase-1 QP failed with exit flag {flag} ({daqp_status(flag)})")
        self._cold_sense = np.zeros(self._bupper.size, dtype=np.intc)
        self._cold = False  # DAQP's workspace starts with no active constraint

    def reset(self) -> None:
        """Start the next :meth:`certify` from no active constraint, as the first one after construction.

        Each certification is warm-started from the last one's active set; after a reset the same sequence
        of calls repeats the same work (iterations and multipliers), whatever was certified before.
        """
        self._cold = True

    def certify(self, blower: np.ndarray, bupper: np.ndarray) -> InfeasibilityCertificate:
        """Try to prove  lb <= x <= ub, blower <= A x <= bupper  infeasible.

        Parameters
        ----------
        blower, bupper : ndarray (m,)
            Bounds of the rows; entries of magnitude >= :data:`DAQP_INF` are absent.

        Returns
        -------
        InfeasibilityCertificate
            ``infeasible`` is True only with a proof (a margin above ``tol``); False says only that
            none was found (always so for feasible constraints).

        Raises
        ------
        ValueError
            Bounds that do not have m entries or are NaN.
        """
        m = self._m
        if np.shape(blower) != (m,) or np.shape(bupper) != (m,):
            raise ValueError(f"blower and bupper must have {m} entries, got {np.shape(blower)}, {np.shape(bupper)}")
        if np.isnan(blower).any() or np.isnan(bupper).any():
            raise ValueError("blower and bupper must not be NaN")
        rows = slice(self._n + m, None)
        self._blower[rows], self._bupper[rows] = np.maximum(blower, -DAQP_INF), np.minimum(bupper, DAQP_INF)
        if self._cold:
            self._model.update(blower=self._blower, bupper=self._bupper, sense=self._cold_sense)
            self._cold = False
        else:
            self._model.update(blower=self._blower, bupper=self._bupper)
        _, _, flag, info = self._model.solve()
        y = np.array(info["lam"][rows])
        status, iterations, seconds = daqp_status(flag), int(info["iterations"]), float(info["solve_time"])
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
