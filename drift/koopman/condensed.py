"""The condensed QP (35) as data, :class:`CondensedQP`, affine in the measured deviation and a steady-state target.

Built by :func:`drift.koopman.qp.condensed_qp` and :func:`drift.koopman.soft.soften`.  With n states, m inputs and
horizon N (3, 2 and 15 in the paper), z = [U; s] stacks the N m input deviations du(k..k+N-1) (N) and the
``n_slack`` slacks; t = [dx_s; du_s; d] is ``Target.vector`` (2 n + m).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control.base import Target
from ..vehicle.constraints import Box
from .terminal_set import Polytope

__all__ = ["CondensedQP"]


def _target_vector(target: Target | None) -> np.ndarray | None:
    """``target.vector``, or None for no target or ``Target()``; ValueError for a non-Target."""
    if target is None:
        return None
    if not isinstance(target, Target):
        raise ValueError(f"target must be a drift.control.base.Target or None, got {type(target).__name__}")
    return None if target.is_zero else target.vector


@dataclass(frozen=True)
class CondensedQP:
    """Problem 3, eq. (35): minimize z'H z - G(dx, t)'z subject to C z >= b(dx, t).

    With the stacked prediction X = S_x dx + S_u U + S_d d of (26) and Q_bar = diag(Q, ..., Q, P), R_bar = diag(R),
    H = S_u' Q_bar S_u + R_bar and G = G_0 + G_x dx + G_t t, b = b_0 + b_x dx + b_t t.  The rows of C are, in order,
    the input box (33d), the state box (33e) at k+1..k+N-1, X_f (33f) and, in a soft QP, s >= 0.  With a target the
    stage cost is on dx - dx_s and du - du_s, and P_bar and X_f are centred on dx_s.  The cost of Problem 2 is
    z'Hz - G'z + ``constant(dx, target)``; the state constraint at tau = k is on dx itself (``state_set``).
    """

    H: np.ndarray
    """Hessian (N m + n_slack, same) of (35a), symmetric (per N^2; a soft QP adds a small slack block)."""
    G_x: np.ndarray
    """-2 S_u' Q_bar S_x (N m + n_slack, n), so that G = G_x dx for the paper."""
    C: np.ndarray
    """Constraint matrix (p, N m + n_slack) of (35b)."""
    b_0: np.ndarray
    """Constant part (p,) of b."""
    b_x: np.ndarray
    """Dependence (p, n) of b on dx (zero on the rows of (33d))."""
    S_x: np.ndarray
    """Free response [A_D; ...; A_D^N] (N n, n)."""
    S_u: np.ndarray
    """Forced response (N n, N m), blocks A_D^(i-1-j) B_D."""
    cost_x: np.ndarray
    """Q + S_x' Q_bar S_x (n, n), the weight of the constant term dx' cost_x dx."""
    horizon: int
    """Prediction horizon N >= 1."""
    state_set: Box
    """Delta X_D (44b), for the state constraint at tau = k."""
    G_t: np.ndarray
    """Dependence (N m + n_slack, 2 n + m) of G on t."""
    b_t: np.ndarray
    """Dependence (p, 2 n + m) of b on t."""
    S_d: np.ndarray
    """Response (N n, n) to a constant disturbance d per step."""
    cost_theta: np.ndarray
    """Weight (3 n + m, same) of theta' cost_theta theta, theta = [dx; t] (top-left: cost_x)."""
    G_0: np.ndarray
    """Constant part of G: zero, minus the penalty weights on the slacks of a soft QP."""
    n_input_rows: int
    """Rows of (33d) in C, 2 m N."""
    n_state_rows: int
    """Rows of (33e) at k+1..k+N-1 in C, 2 n (N-1)."""
    n_terminal_rows: int
    """Rows of (33f) in C."""
    row_unit: np.ndarray
    """Relative unit (p,) of each row in the units of its C z: half its box's width for (33d), (33e), b_i > 0 for X_f,
    1 for s >= 0; the slacks and multipliers of :class:`~drift.control.base.SoftPenalty` are measured in it."""
    terminal_set: Polytope | None
    """X_f of (33f) centred on the origin, or None."""
    n_slack: int = 0
    """Slack variables (0: the hard problem (35))."""

    @property
    def n_inputs(self) -> int:
        """N m, the entries of U (the first ones of z)."""
        return self.S_u.shape[1]

    def G(self, dx: np.ndarray, target: Target | None = None) -> np.ndarray:
        """G(dx, t) of (35a), (N m + n_slack,).

        Parameters
        ----------
        dx, target : array_like (n,), Target or None
            Measured deviation dx_D(k), and the target (None or ``Target()``: the paper's problem).
        """
        g = self.G_x @ np.asarray(dx, float) + self.G_0
        t = _target_vector(target)
        return g if t is None else g + self.G_t @ t

    def b(self, dx: np.ndarray, target: Target | None = None) -> np.ndarray:
        """b(dx, t) of (35b), (p,): the right-hand side of C z >= b.

        Parameters
        ----------
        dx, target
            As :meth:`G`.
        """
        b = self.b_0 + self.b_x @ np.asarray(dx, float)
        t = _target_vector(target)
        return b if t is None else b + self.b_t @ t

    def constant(self, dx: np.ndarray, target: Target | None = None) -> float:
        """The constant term of the cost (34a): dx' cost_x dx, or theta' cost_theta theta with a target.

        Parameters
        ----------
        dx, target
            As :meth:`G`.
        """
        dx = np.asarray(dx, float)
        t = _target_vector(target)
        if t is None:
            return float(dx @ self.cost_x @ dx)
        theta = np.concatenate([dx, t])
        return float(theta @ self.cost_theta @ theta)

    def cost(self, U: np.ndarray, dx: np.ndarray, target: Target | None = None) -> float:
        """The cost z'Hz - G'z + constant: (34a), plus the penalty of a soft QP.

        Parameters
        ----------
        U : array_like (N m + n_slack,) or (N, m)
            z, the stacked inputs row by row, then the slacks of a soft QP (a hard QP takes U alone).
        dx, target
            As :meth:`G`.
        """
        z = np.asarray(U, float).reshape(-1)
        return float(z @ self.H @ z - self.G(dx, target) @ z + self.constant(dx, target))
