"""Real-time solvers of Problem 1 (beyond the paper): a capped SQP, its real-time iteration, and DAQP.

:class:`SQPNMPC` solves Problem 1 by sequential quadratic programming with the IPOPT NMPC
(:class:`drift.control.NMPC`) as its reference and fallback; :class:`RTINMPC` is its real-time iteration
(one QP per sample); :mod:`~drift.realtime.dense_qp` is the DAQP workspace that they and the Koopman-MPC
share. :func:`problem1_controller` chooses among them by name. Someone who wants only the paper can
ignore this package: the paper's controllers run with ``solver="ipopt"``.
"""

from .problem1 import Problem1Solver, problem1_controller
from .rti import RTINMPC
from .sqp import SQPNMPC, SQPSettings

__all__ = ["RTINMPC", "SQPNMPC", "Problem1Solver", "SQPSettings", "problem1_controller"]
