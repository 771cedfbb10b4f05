"""Problem 2 against Problem 3 of the Koopman-MPC: the same optimal inputs, from two formulations (Section 3.2).

Problem 3 (35) is Problem 2 (33)-(34) with the predicted states eliminated, so
both must give the same optimal inputs.  :func:`compare_formulations` solves
both with Clarabel from many initial states and compares the plans.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..koopman.design import KoopmanDesign

__all__ = ["TIGHT_TOLERANCES", "FormulationComparison", "compare_formulations"]

TIGHT_TOLERANCES = {"tol_gap_abs": 1e-9, "tol_gap_rel": 1e-11, "tol_feas": 1e-10}
"""Clarabel settings for comparing the two formulations (the defaults stop at ~1e-8 relative gap)."""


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
        """JSON-ready form.

        Returns
        -------
        dict
            The fields, keyed by name.
        """
        return dict(self.__dict__)


def compare_formulations(
    design: KoopmanDesign,
    states: Sequence[Sequence[float]],
    terminal: bool = True,
    atol: float = 1e-2,
    clarabel: Mapping[str, Any] | None = None,
) -> FormulationComparison:
    """Solve Problem 2 and Problem 3 from each state and compare the optimal inputs.

    Both are solved by Clarabel with the settings ``clarabel`` (default
    :data:`TIGHT_TOLERANCES`).  ``atol`` (N) default 1e-2: with these
    tolerances the two interior-point solutions of the same strictly convex
    QP agree to ~1e-5 N on inputs of order 1e4 N; with Clarabel's default
    tolerances the cost is flat enough that planned inputs differ by up to ~0.5 N
    while the costs agree to 1e-9 relative.

    Parameters
    ----------
    design : KoopmanDesign
        The Koopman-MPC design whose :meth:`~drift.koopman.design.KoopmanDesign.controller` gives
        Problem 2 (``solver="cvxpy"``) and Problem 3 (``solver="clarabel"``).
    states : sequence of 3-sequences of float
        Initial deviations dx(k) (m/s, rad/s, m/s), shape (n_states, 3) once reshaped.
    terminal : bool
        With the terminal set X_f (33f) and the terminal weight P_bar (34c).
    atol : float
        Tolerance on ``max_abs_difference`` for ``matches`` (N).
    clarabel : mapping, optional
        Clarabel settings of both solves; :data:`TIGHT_TOLERANCES` if omitted.

    Returns
    -------
    FormulationComparison
        The differences are taken over the states where both solves succeeded (0 if none).

    Raises
    ------
    ValueError
        ``states`` cannot be reshaped to (n_states, 3), or a state is not finite.
    """
    opts = TIGHT_TOLERANCES if clarabel is None else clarabel
    p2 = design.controller(terminal, solver="cvxpy", clarabel=opts)
    p3 = design.controller(terminal, solver="clarabel", clarabel=opts)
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
