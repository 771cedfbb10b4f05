"""The condensed QP (35) as data: :class:`CondensedQP`, and the target vector it is affine in.

Built by :func:`drift.koopman.qp.condensed_qp` (hard, the paper's Problem 3) and
:func:`drift.koopman.soft.soften` (with slack variables); solved by Clarabel
(:mod:`drift.koopman.problem3`) and, in the form of :func:`drift.koopman.qp.daqp_form`, by DAQP.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control.base import Target
from ..vehicle.constraints import Box
from .terminal_set import Polytope

__all__ = ["CondensedQP", "target_vector"]


def target_vector(target: Target | None) -> np.ndarray | None:
    """``target.vector`` (8,), or None for no target or ``Target()`` (the paper's problem).

    Parameters
    ----------
    target : Target or None
        Steady-state target and disturbance.

    Returns
    -------
    ndarray (8,) or None

    Raises
    ------
    ValueError
        ``target`` is neither None nor a :class:`~drift.control.base.Target`.
    """
    if target is None:
        return None
    if not isinstance(target, Target):
        raise ValueError(f"target must be a drift.control.base.Target or None, got {type(target).__name__}")
    return None if target.is_zero else target.vector


@dataclass(frozen=True)
class CondensedQP:
    """Problem 3, eq. (35): minimize z'H z - G(theta)'z subject to C z >= b(theta).

    For the paper's problem z = U stacks the N inputs du(k), ..., du(k+N-1) (N each).  With the
    stacked prediction X = S_x dx + S_u U + S_d d of (26) (:mod:`drift.koopman.prediction`),

    * H = S_u' Q_bar S_u + R_bar,             (Q_bar = diag(Q,...,Q,P), R_bar = diag(R,...,R))
    * G(theta) = G_0 + G_x dx + G_t t,  G_x = -2 S_u' Q_bar S_x,
    * C z >= b(theta) = b_0 + b_x dx + b_t t collects, in this order, the input box (33d), the
      state box (33e) at k+1..k+N-1 and the terminal set (33f) (``n_input_rows``, ``n_state_rows``,
      ``n_terminal_rows`` rows), then, in a soft QP, slack >= 0 (``n_slack`` rows).

    Here t = [dx_s; du_s; d] is ``Target.vector``: the stage cost is on dx - dx_s and du - du_s,
    the terminal weight and X_f are centred on dx_s, H_f (dx(k+N) - dx_s) <= b_f.  A soft QP
    (:func:`drift.koopman.soft.soften`) has z = [U; S] with ``n_slack`` slack variables.

    The constant term is ``constant(dx, target)``; the cost of Problem 2 equals
    z'Hz - G'z + constant.  The state constraint at tau = k is on dx itself: ``state_set`` is
    kept to check it.  With n states, m inputs and horizon N (n = 3, m = 2 in the paper), U has
    N m entries.

    Attributes
    ----------
    H : ndarray (N m + n_slack, N m + n_slack)
        Hessian H_QP of (35a), symmetric (per N^2; a soft QP adds a small slack block).
    G_x : ndarray (N m + n_slack, n)
        G_x = -2 S_u' Q_bar S_x, so that G_QP(k+1|k) = G_x dx (35a) for the paper (zero slack rows).
    C : ndarray (p, N m + n_slack)
        Constraint matrix C_QP of (35b), rows in the order above.
    b_0 : ndarray (p,)
        Constant part of b_QP(k+1|k) (35b).
    b_x : ndarray (p, n)
        Dependence of b_QP(k+1|k) on dx, b(dx) = b_0 + b_x dx (zero on the rows of (33d)).
    S_x : ndarray (N n, n)
        Free response of (26): [A_D; A_D^2; ...; A_D^N].
    S_u : ndarray (N n, N m)
        Forced response of (26), block lower triangular with blocks A_D^(i-1-j) B_D.
    cost_x : ndarray (n, n)
        Q + S_x' Q_bar S_x, the weight of the constant term dx' cost_x dx.
    horizon : int
        Prediction horizon N >= 1.
    state_set : Box
        Delta X_D of (44b) (m/s, rad/s, m/s), for the state constraint at tau = k.
    G_t : ndarray (N m + n_slack, 2 n + m)
        Dependence of G on the target vector t (8 entries for the vehicle).
    b_t : ndarray (p, 2 n + m)
        Dependence of b on t.
    S_d : ndarray (N n, n)
        Response of (26) to a constant disturbance d per step.
    cost_theta : ndarray (3 n + m, 3 n + m)
        Weight of the constant term theta' cost_theta theta, theta = [dx; t]; its top-left block is
        ``cost_x``.
    G_0 : ndarray (N m + n_slack,)
        Constant part of G: zero, minus the penalty weights on the slack entries of a soft QP.
    n_input_rows, n_state_rows, n_terminal_rows : int
        Rows of (33d), (33e) at k+1..k+N-1 and (33f) in C (2 m N, 2 n (N-1), rows of X_f).
    row_unit : ndarray (p,)
        The relative unit of each row, in the units of its C z: half the width of its box for
        the rows of (33d) and (33e), the right-hand side b_i > 0 of X_f for the rows of (33f),
        1 for the rows slack >= 0.  Slacks and multipliers of :class:`~drift.control.base.SoftPenalty`
        are measured in it.
    terminal_set : Polytope or None
        X_f of (33f), centred on the origin (dx_s added through ``b_t``).
    n_slack : int
        Slack variables (0: the hard problem (35)).
    """

    H: np.ndarray
    G_x: np.ndarray
    C: np.ndarray
    b_0: np.ndarray
    b_x: np.ndarray
    S_x: np.ndarray
    S_u: np.ndarray
    cost_x: np.ndarray
    horizon: int
    state_set: Box
    G_t: np.ndarray
    b_t: np.ndarray
    S_d: np.ndarray
    cost_theta: np.ndarray
    G_0: np.ndarray
    n_input_rows: int
    n_state_rows: int
    n_terminal_rows: int
    row_unit: np.ndarray
    terminal_set: Polytope | None
    n_slack: int = 0

    @property
    def n_inputs(self) -> int:
        """N m, the entries of U (the first ones of z)."""
        return self.S_u.shape[1]

    def G(self, dx: np.ndarray, target: Target | None = None) -> np.ndarray:
        """G_QP(k+1|k) of (35a) for the measured deviation dx (3,) and a target.

        Parameters
        ----------
        dx : array_like (n,)
            Measured state deviation dx_D(k) (m/s, rad/s, m/s).
        target : Target, optional
            Steady-state target and disturbance; None or ``Target()`` for the paper's problem.

        Returns
        -------
        ndarray (N m + n_slack,)
            G_0 + G_x dx (+ G_t t).
        """
        g = self.G_x @ np.asarray(dx, float) + self.G_0
        t = target_vector(target)
        return g if t is None else g + self.G_t @ t

    def b(self, dx: np.ndarray, target: Target | None = None) -> np.ndarray:
        """b_QP(k+1|k) of (35b) for the measured deviation dx (3,) and a target.

        Parameters
        ----------
        dx : array_like (n,)
            Measured state deviation dx_D(k) (m/s, rad/s, m/s).
        target : Target, optional
            Steady-state target and disturbance; None or ``Target()`` for the paper's problem.

        Returns
        -------
        ndarray (p,)
            b_0 + b_x dx (+ b_t t), the right-hand side of C z >= b.
        """
        b = self.b_0 + self.b_x @ np.asarray(dx, float)
        t = target_vector(target)
        return b if t is None else b + self.b_t @ t

    def constant(self, dx: np.ndarray, target: Target | None = None) -> float:
        """The constant term of the cost (34a): dx' cost_x dx, or theta' cost_theta theta with a target.

        Parameters
        ----------
        dx : array_like (n,)
            Initial state deviation dx_D(k) (m/s, rad/s, m/s).
        target : Target, optional
            Steady-state target and disturbance; None or ``Target()`` for the paper's problem.

        Returns
        -------
        float
        """
        dx = np.asarray(dx, float)
        t = target_vector(target)
        if t is None:
            return float(dx @ self.cost_x @ dx)
        theta = np.concatenate([dx, t])
        return float(theta @ self.cost_theta @ theta)

    def cost(self, U: np.ndarray, dx: np.ndarray, target: Target | None = None) -> float:
        """Cost (34a) of the decision vector z (the stacked input U, and the slacks of a soft QP).

        Parameters
        ----------
        U : array_like (N m + n_slack,) or (N, m)
            z: stacked input deviations du(k), ..., du(k+N-1) (N), flattened row by row, followed by
            the slacks of a soft QP (relative units); a hard QP takes U alone.
        dx : array_like (n,)
            Initial state deviation dx_D(k) (m/s, rad/s, m/s).
        target : Target, optional
            Steady-state target and disturbance; None or ``Target()`` for the paper's problem.

        Returns
        -------
        float
            z'Hz - G'z + constant: (34a), plus the penalty of a soft QP.
        """
        z = np.asarray(U, float).reshape(-1)
        return float(z @ self.H @ z - self.G(dx, target) @ z + self.constant(dx, target))
