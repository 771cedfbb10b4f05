"""Controller factories and specifications for sweeps (:mod:`drift.sweep`).

A factory ``f(system: TransformedSystem, **options) -> Controller`` builds a
controller for the nominal transformed system (15) inside a worker process;
a :class:`~drift.sweep.ControllerSpec` names it by its dotted path.  The
specifications of the paper's three controllers: :data:`NMPC_SPEC` (Section
4.1, v_x = 20 m/s), :data:`KMPC_SPEC` (Section 4.2, v_x = 30 m/s) and
:data:`LQR_SPEC` (the unconstrained LQR (40), v_x = 20 m/s).  The NMPC and the
Koopman-MPC run on their real-time paths by default (:mod:`drift.nmpc_sqp`
with IPOPT as fallback, :mod:`drift.kmpc_daqp` with Clarabel as fallback);
``NMPC_SPEC.with_options(fast=False)`` and
``KMPC_SPEC.with_options(formulation="problem2")`` are the reference solvers.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from . import scenarios
from .simulation import ControlResult, LinearFeedback
from .sweep import ControllerSpec
from .transformed import TransformedSystem

__all__ = ["PAPER_Q", "PAPER_R", "lqr_gain", "lqr_controller", "ZeroController", "zero_controller",
           "nmpc_controller", "kmpc_controller", "NMPC_SPEC", "KMPC_SPEC", "LQR_SPEC", "ZERO_SPEC"]

PAPER_Q = tuple(np.diag(scenarios.PAPER_Q))
"""Diagonal of the state weight Q of eq. (39)."""
PAPER_R = tuple(np.diag(scenarios.PAPER_R))
"""Diagonal of the input weight R of eq. (39) (1/N^2)."""


def lqr_gain(system: TransformedSystem, Q: Sequence[float] = PAPER_Q, R: Sequence[float] = PAPER_R) -> np.ndarray:
    """Discrete LQR gain K (2x3) of the linearization (22), du = K dx (sign of eq. (40))."""
    from .terminal import lqr_terminal

    return lqr_terminal(*system.linearize(), np.diag(Q), np.diag(R)).K


def lqr_controller(system: TransformedSystem, Q: Sequence[float] = PAPER_Q, R: Sequence[float] = PAPER_R) -> LinearFeedback:
    """Factory: the unconstrained LQR du = K dx with Q, R of eq. (39)."""
    return LinearFeedback(lqr_gain(system, Q, R))


class ZeroController:
    """du = 0: the reference input held open loop (the drift equilibrium is unstable)."""

    def reset(self) -> None:
        """Nothing to reset."""

    def solve(self, dx: np.ndarray) -> ControlResult:
        """du = 0."""
        return ControlResult(du=np.zeros(2), success=True, status="open loop", solve_time=0.0)


def zero_controller(system: TransformedSystem) -> ZeroController:
    """Factory of :class:`ZeroController`."""
    return ZeroController()


def nmpc_controller(system: TransformedSystem, horizon: int = scenarios.PAPER_HORIZON, kappa: float = scenarios.PAPER_KAPPA,
                    alpha: float = scenarios.PAPER_ALPHA, terminal: bool = True, fast: bool = True):
    """Factory: the NMPC of Problem 1 with the paper's settings, :func:`drift.scenarios.paper_nmpc`.

    ``alpha`` is the level of Omega (24); the default is the paper's 13 433
    (Section 4.1), used as an input.  ``terminal=False`` gives the NMPC
    without guaranteed stability (no (18f), no (19c)).  ``fast=True`` (the
    default) solves Problem 1 on the real-time path
    :class:`drift.nmpc_sqp.SQPNMPC`, which falls back to the IPOPT NMPC
    (:class:`drift.nmpc.NMPC`) on every step it cannot certify;
    ``fast=False`` uses IPOPT on every step.
    """
    return scenarios.paper_nmpc(system, terminal=bool(terminal), alpha=float(alpha), horizon=int(horizon), kappa=float(kappa),
                                fast=bool(fast))


def kmpc_controller(system: TransformedSystem, seed: int = 0, terminal: bool = True, formulation: str = "daqp"):
    """Factory: the Koopman-MPC designed from seeded DMDc data
    (:func:`drift.kmpc.design_koopman_mpc`, paper settings), at ``system``'s reference.

    ``formulation`` is that of :meth:`drift.kmpc.KoopmanDesign.controller`:
    ``"daqp"`` (the default) solves the condensed Problem 3 (35) with DAQP and
    Clarabel as its fallback (:mod:`drift.kmpc_daqp`); ``"problem2"`` solves
    Problem 2 with cvxpy and Clarabel on every step, ``"problem3"`` Problem 3
    with Clarabel.  They have the same solution, to solver tolerance.
    """
    from .kmpc import design_koopman_mpc

    return design_koopman_mpc(system, seed=int(seed)).controller(terminal=bool(terminal), formulation=formulation)


NMPC_SPEC = ControllerSpec("nmpc", "drift.sweep_controllers:nmpc_controller", vx_ref=20.0)
"""The NMPC of Section 4.1 at the v_x = 20 m/s reference (36)."""
KMPC_SPEC = ControllerSpec("kmpc", "drift.sweep_controllers:kmpc_controller", vx_ref=30.0)
"""The Koopman-MPC of Section 4.2 at the v_x = 30 m/s reference (43)."""
LQR_SPEC = ControllerSpec("lqr", "drift.sweep_controllers:lqr_controller", vx_ref=20.0)
"""The unconstrained LQR (40) at the v_x = 20 m/s reference."""
ZERO_SPEC = ControllerSpec("zero", "drift.sweep_controllers:zero_controller", vx_ref=20.0)
"""du = 0 (open loop at the reference input) at the v_x = 20 m/s reference."""
