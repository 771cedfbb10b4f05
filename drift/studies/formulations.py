"""Problem 2 (33)-(34) against Problem 3 (35) of the Koopman-MPC (Section 3.2): the latter eliminates the predicted
states, so both must give the same optimal inputs.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..koopman.design import KoopmanDesign
from ..scenarios import paper_kmpc

__all__ = ["TIGHT_TOLERANCES", "FormulationComparison", "compare_formulations"]

TIGHT_TOLERANCES = {"tol_gap_abs": 1e-9, "tol_gap_rel": 1e-11, "tol_feas": 1e-10}
"""Clarabel settings of the comparison: at the defaults the cost is so flat near the optimum that two plans can differ
by more than ``atol`` while their costs agree."""


@dataclass(frozen=True)
class FormulationComparison:
    """Problem 2 (cvxpy) against Problem 3 (condensed QP) on a set of initial states."""

    n_states: int
    """States tried."""
    n_feasible: int
    """States where both solves succeeded."""
    same_feasibility: bool
    """Both formulations agree on which states are feasible."""
    max_abs_difference: float
    """Largest |U*_2 - U*_3| over all planned inputs (N)."""
    max_first_input_difference: float
    """Largest difference of the applied input du*(k) (N)."""
    matches: bool
    """``same_feasibility`` and ``max_abs_difference <= atol``."""
    atol: float
    """Tolerance used (N)."""

    def as_dict(self) -> dict:
        """The fields, JSON-ready."""
        return dict(self.__dict__)


def compare_formulations(
    design: KoopmanDesign,
    states: Sequence[Sequence[float]],
    terminal: bool = True,
    atol: float = 1e-2,
    clarabel: Mapping[str, Any] | None = None,
) -> FormulationComparison:
    """Solve Problem 2 and Problem 3 from each state and compare the optimal inputs.

    Parameters
    ----------
    design : KoopmanDesign
    states : array_like (n_states, 3)
        Initial deviations dx(k) (m/s, rad/s, m/s).
    terminal : bool
        With the terminal set X_f (33f) and weight P_bar (34c).
    atol : float
        Tolerance of ``matches`` (N); the inputs are of order 1e4 N.
    clarabel : mapping, optional
        Clarabel settings of both solves. Default: :data:`TIGHT_TOLERANCES`.
    """
    opts = TIGHT_TOLERANCES if clarabel is None else clarabel
    p2 = paper_kmpc(design, terminal, solver="cvxpy", clarabel=opts)
    p3 = paper_kmpc(design, terminal, solver="clarabel", clarabel=opts)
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
