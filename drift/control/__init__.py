"""Control, Section 3.1: the controller interface, the LQR terminal ingredients (21)-(23) and the NMPC of Problem 1.

Beside them soft constraints and offset-free MPC; the real-time solvers of Problem 1 are in :mod:`drift.realtime`,
the proof of the terminal region in :mod:`drift.proof`.
"""

from .base import Controller, ControlResult, LinearFeedback, SoftPenalty, Target, ZeroController
from .ipopt_settings import IpoptSettings
from .nmpc import NMPC
from .offset_free import OffsetFreeMPC
from .terminal import TerminalIngredients, lqr_terminal

__all__ = [
    "Controller",
    "ControlResult",
    "LinearFeedback",
    "SoftPenalty",
    "Target",
    "ZeroController",
    "IpoptSettings",
    "NMPC",
    "OffsetFreeMPC",
    "TerminalIngredients",
    "lqr_terminal",
]
