"""Problem 1's solvers by name, as acados' ``nlp_solver_type`` names its own: IPOPT, the SQP and its RTI."""

from __future__ import annotations

from typing import Literal, get_args

from ..control.nmpc import NMPC
from .rti import RTINMPC, RTIPreparation
from .sqp import SQPNMPC, SQPSettings

__all__ = ["PROBLEM1_SOLVERS", "Problem1Solver", "problem1_controller"]

Problem1Solver = Literal["ipopt", "sqp", "rti"]
"""Solvers of Problem 1: IPOPT (:class:`~drift.control.nmpc.NMPC`), the SQP (:class:`~drift.realtime.sqp.SQPNMPC`)
or its real-time iteration (:class:`~drift.realtime.rti.RTINMPC`)."""

PROBLEM1_SOLVERS: tuple[str, ...] = get_args(Problem1Solver)
"""The values of :data:`Problem1Solver`."""


def problem1_controller(
    reference: NMPC,
    solver: Problem1Solver = "sqp",
    sqp: SQPSettings = SQPSettings(),
    preparation: RTIPreparation = "advanced_step",
) -> NMPC | SQPNMPC | RTINMPC:
    """Problem 1 of ``reference`` with the chosen solver: ``reference`` itself, or an SQPNMPC or RTINMPC around it;
    ValueError for a ``solver`` not in :data:`PROBLEM1_SOLVERS` or a bad argument of the SQP or the RTI.

    Parameters
    ----------
    reference : NMPC
        The problem, solved by IPOPT, and the fallback of the SQP and the RTI.
    solver : {"ipopt", "sqp", "rti"}, default "sqp"
    sqp : SQPSettings
        Settings of the SQP (``"sqp"`` and ``"rti"``).  Default: ``SQPSettings()``.
    preparation : {"advanced_step", "shift"}
        The RTI's preparation (``"rti"`` only).  Default: "advanced_step".
    """
    if solver not in PROBLEM1_SOLVERS:
        raise ValueError(f"solver must be one of {PROBLEM1_SOLVERS}, got {solver!r}")
    if solver == "ipopt":
        return reference
    if solver == "sqp":
        return SQPNMPC(reference, sqp)
    return RTINMPC(reference, sqp, preparation)
