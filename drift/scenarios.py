"""The paper's simulation settings (Section 4), in one place.

These are numbers the paper itself uses as inputs: the weights (39), kappa,
the horizon, the level alpha of the terminal region printed in Section 4.1,
the two reference operating points and the initial states of Sections 4.1
and 4.2.  Everything else (equilibria, gains, sets) is computed from them.
"""

from __future__ import annotations

import numpy as np

from .equilibria import find_equilibrium
from .model import VehicleModel
from .transformed import TransformedSystem

__all__ = [
    "PAPER_Q", "PAPER_R", "PAPER_KAPPA", "PAPER_HORIZON", "PAPER_ALPHA",
    "NMPC_REFERENCE", "KOOPMAN_REFERENCE", "NMPC_DX0", "KOOPMAN_DX0",
    "reference_system",
]

PAPER_Q = np.diag([250.0, 250.0, 30.0])
"""State weight Q of eq. (39) (per (m/s)^2, (rad/s)^2, (m/s)^2); also Q_bar of (34b)."""

PAPER_R = np.diag([1e-5, 1e-5])
"""Input weight R of eq. (39) (per N^2); also R_bar of (34b)."""

PAPER_KAPPA = 1.02
"""kappa > 1 of the Lyapunov equation (23)."""

PAPER_HORIZON = 15
"""Prediction horizon N of Problems 1 and 2."""

PAPER_ALPHA = 13433.0
"""Level alpha of the terminal region Omega (24) printed in Section 4.1 (not certified here; see notebook 04)."""

NMPC_REFERENCE = (float(np.deg2rad(-10.0)), 20.0)
"""(delta_f (rad), v_x (m/s)) of the NMPC reference equilibrium (36)."""

KOOPMAN_REFERENCE = (float(np.deg2rad(-10.0)), 30.0)
"""(delta_f (rad), v_x (m/s)) of the Koopman-MPC reference equilibrium (43)."""

NMPC_DX0 = np.array([-1.2, 0.2, -2.0])
"""Initial deviation Delta x_0 of Section 4.1 (m/s, rad/s, m/s)."""

KOOPMAN_DX0 = np.array([-1.0, 0.2, -2.0])
"""Initial deviation Delta x_D(0) of Section 4.2 (m/s, rad/s, m/s)."""


def reference_system(reference: tuple[float, float] = NMPC_REFERENCE, model: VehicleModel | None = None) -> TransformedSystem:
    """Transformed system (15) at the equilibrium for ``reference`` = (delta_f (rad), v_x (m/s)).

    The equilibrium is the unique one of :func:`drift.equilibria.find_equilibrium`
    (it raises if there are several); ``model`` defaults to ``VehicleModel()``.
    """
    model = VehicleModel() if model is None else model
    delta, vx = reference
    return TransformedSystem.from_equilibrium(model, find_equilibrium(model, delta, vx))


def paper_nmpc(system: TransformedSystem | None = None, terminal: bool = True, alpha: float = PAPER_ALPHA,
               horizon: int = PAPER_HORIZON, kappa: float = PAPER_KAPPA, fast: bool = False, **options):
    """The NMPC of Problem 1 with the paper's settings (Section 4.1).

    ``terminal=True`` adds the LQR terminal ingredients (21)-(23) of the
    linearization at ``system``'s reference and the terminal region of level
    ``alpha``; ``terminal=False`` is the NMPC without guaranteed stability.
    Further keyword ``options`` go to :class:`drift.nmpc.NMPC`.  With
    ``fast=True`` the result is the real-time path
    :class:`drift.nmpc_sqp.SQPNMPC` of that same NMPC (which stays its
    reference and fallback).
    """
    from .nmpc import NMPC
    from .terminal import lqr_terminal

    system = reference_system(NMPC_REFERENCE) if system is None else system
    if not terminal:
        nmpc = NMPC(system, PAPER_Q, PAPER_R, int(horizon), **options)
    else:
        ti = lqr_terminal(*system.linearize(), PAPER_Q, PAPER_R, kappa)
        nmpc = NMPC(system, PAPER_Q, PAPER_R, int(horizon), terminal=ti, alpha=float(alpha), **options)
    if fast:
        from .nmpc_sqp import SQPNMPC
        return SQPNMPC(nmpc)
    return nmpc


__all__.append("paper_nmpc")
