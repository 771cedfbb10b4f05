"""Verdicts on the Koopman-MPC closed loops of Section 4.2 (Figs. 12-15, 18, eq. (47)).

The paper claims that the Koopman-MPC converges, that the MPC without
terminal ingredients cannot stabilize the drift, and that the unconstrained
LQR converges but violates the input constraints.  These functions turn a
:class:`~drift.simulation.ClosedLoopResult` into the numbers that decide
those claims, with definitions stated here once:

* ``converged``: :meth:`ClosedLoopResult.converged` (run complete and
  |dx| <= (0.05 m/s, 0.005 rad/s, 0.05 m/s) over the last 50 samples).
* ``diverged``: the run ended early (plant outside its domain), or a state
  left Delta X_D, or the final deviation is larger than the initial one in
  the Q-weighted norm dx'Q dx.  A run can be neither converged nor diverged
  (e.g. still approaching the reference at the end).
* ``constraints_respected``: the largest violation of Delta X_D and Delta U_D
  is at most ``tol`` (default 1e-6, solver feasibility tolerance).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .constraints import Box
from .kmpc import KoopmanDesign
from .simulation import ClosedLoopResult

TIGHT_TOLERANCES = {"tol_gap_abs": 1e-9, "tol_gap_rel": 1e-11, "tol_feas": 1e-10}
"""Clarabel settings for comparing the two formulations (the defaults stop at ~1e-8 relative gap)."""

__all__ = ["TIGHT_TOLERANCES", "diverged", "run_summary", "input_violation", "FormulationComparison", "compare_formulations"]


def diverged(run: ClosedLoopResult, Q: np.ndarray) -> bool:
    """True if ``run`` ended early, left Delta X, or ends farther from the reference than it started (dx'Q dx)."""
    if run.terminated:
        return True
    if np.any(run.system.state_set.violation(run.dx) > 0):
        return True
    Q = np.asarray(Q, float)
    return bool(run.dx[-1] @ Q @ run.dx[-1] > run.dx[0] @ Q @ run.dx[0])


def input_violation(run: ClosedLoopResult, input_set: Box) -> np.ndarray:
    """Largest violation (N) of each input bound over the run: [F_yf, F_xr]."""
    if not len(run.du):
        return np.zeros(2)
    low = np.maximum(input_set.lb - run.du, 0.0).max(axis=0)
    high = np.maximum(run.du - input_set.ub, 0.0).max(axis=0)
    return np.maximum(low, high)


def run_summary(run: ClosedLoopResult, Q: np.ndarray, tol: float = 1e-6) -> dict:
    """:meth:`ClosedLoopResult.summary` plus ``diverged`` and ``constraints_respected`` (see module text)."""
    out = run.summary()
    out["diverged"] = diverged(run, Q)
    out["constraints_respected"] = bool(out["max_constraint_violation"] <= tol)
    return out


@dataclass(frozen=True)
class FormulationComparison:
    """Problem 2 (cvxpy) against Problem 3 (condensed QP) on a set of initial states.

    Attributes
    ----------
    n_states, n_feasible : int
        States tried and states where both solves succeeded.
    same_feasibility : bool
        Both formulations agree on which states are feasible.
    max_abs_difference : float
        Largest |U*_2 - U*_3| over all planned inputs (N).
    max_first_input_difference : float
        Largest |du*_2(k) - du*_3(k)| of the applied input (N).
    matches : bool
        ``same_feasibility`` and ``max_abs_difference <= atol``.
    atol : float
        Tolerance used (N).
    """

    n_states: int
    n_feasible: int
    same_feasibility: bool
    max_abs_difference: float
    max_first_input_difference: float
    matches: bool
    atol: float

    def as_dict(self) -> dict:
        """JSON-ready form."""
        return dict(self.__dict__)


def compare_formulations(design: KoopmanDesign, states: Sequence[Sequence[float]], terminal: bool = True,
                         atol: float = 1e-2, solver_options: dict | None = None) -> FormulationComparison:
    """Solve Problem 2 and Problem 3 from each state and compare the optimal inputs.

    Both are solved by Clarabel with ``solver_options`` (default
    :data:`TIGHT_TOLERANCES`).  ``atol`` (N) default 1e-2: with these
    tolerances the two interior-point solutions of the same strictly convex
    QP agree to ~1e-5 N on inputs of order 1e4 N; with Clarabel's default
    tolerances the cost is flat enough that planned inputs differ by up to ~0.5 N
    while the costs agree to 1e-9 relative.
    """
    opts = TIGHT_TOLERANCES if solver_options is None else solver_options
    p2, p3 = design.controller(terminal, "problem2", opts), design.controller(terminal, "problem3", opts)
    same, n_ok, worst, worst_first = True, 0, 0.0, 0.0
    states = np.asarray(states, float).reshape(-1, 3)
    for dx in states:
        p2.reset()
        p3.reset()
        a, b = p2.solve(dx), p3.solve(dx)
        same &= a.success == b.success
        if a.success and b.success:
            n_ok += 1
            worst = max(worst, float(np.max(np.abs(a.du_pred - b.du_pred))))
            worst_first = max(worst_first, float(np.max(np.abs(a.du - b.du))))
    return FormulationComparison(len(states), n_ok, bool(same), worst, worst_first, bool(same and worst <= atol), atol)
