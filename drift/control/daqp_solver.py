"""The dense QP solver DAQP (Arnstroem, Bemporad & Axehill, 2022) as the real-time paths use it.

Both fast paths solve dense QPs with DAQP: the SQP of Problem 1
(:mod:`drift.control.sqp`) one per iteration through :func:`solve_dense_qp`,
the Koopman-MPC of Problem 3 (:mod:`drift.koopman.daqp_mpc`) one per step on a
persistent ``daqp.Model``.  This module holds what they share: DAQP's
infinity, the names of its exit flags, and a named result.

DAQP solves  minimize 0.5 x'Hx + f'x  subject to  blower <= [x; A x] <= bupper,
where the first n entries of the bounds are simple bounds on x and the
others bound the rows of A.
"""

from __future__ import annotations

from typing import NamedTuple

import daqp
import numpy as np

__all__ = ["DAQP_INF", "DAQP_EXITFLAGS", "DAQP_OPTIMAL", "daqp_status", "DenseQPSolution", "solve_dense_qp"]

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
        Active-set iterations.
    solve_time : float
        DAQP's own solve time (s).
    """

    x: np.ndarray
    lam: np.ndarray
    flag: int
    status: str
    iterations: int
    solve_time: float

    @property
    def optimal(self) -> bool:
        """Whether DAQP reports an optimal solution (exit flag >= 1)."""
        return self.flag >= DAQP_OPTIMAL


def solve_dense_qp(
    H: np.ndarray,
    f: np.ndarray,
    A: np.ndarray,
    bupper: np.ndarray,
    blower: np.ndarray,
    primal_tol: float = 1e-9,
    iter_limit: int = 2000,
) -> DenseQPSolution:
    """Solve one dense QP with DAQP (see the module docstring for the form).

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
        DAQP's iteration limit.

    Returns
    -------
    DenseQPSolution
    """
    x, _, flag, info = daqp.solve(H, f, A, bupper, blower, primal_tol=primal_tol, iter_limit=iter_limit)
    return DenseQPSolution(
        x, info["lam"], flag, DAQP_EXITFLAGS.get(flag) or daqp_status(flag), info["iterations"], info["solve_time"]
    )
