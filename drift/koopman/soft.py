"""Soft state and terminal constraints of the Koopman-MPC: slack variables with an exact l1 penalty.

:func:`soften` turns the hard condensed QP (35) into the soft one: each bound pair
lb_j <= dx_j(tau) <= ub_j of the state box (33e) at tau = k+1..k+N-1 and each row of X_f
(33f) gets a slack s >= 0, in the relative units of :class:`~drift.control.base.SoftPenalty`:

* a state bound pair: lb_j - h_j s <= dx_j(tau) <= ub_j + h_j s, h_j = (ub_j - lb_j) / 2 its
  half-width (one slack per pair: at most one side of a pair can be violated, so this is the
  l1 penalty of one slack per row);
* a row of X_f: h_i'(dx(k+N) - dx_s) <= b_i (1 + s_i), b_i > 0 since X_f has the origin in its
  interior.

The input box (33d) stays hard.  The cost becomes (34a) + ``penalty.state`` * sum(s_x) +
``penalty.terminal`` * sum(s_f) + (rho / 2) sum(c_j s_j^2), with c_j the weight of slack j and
rho = :data:`SLACK_REGULARIZATION`.

Exactness.  Let the hard QP be feasible with solution U* and multipliers lambda >= 0 of its rows
(per unit of each row), and let every weight exceed the relative multiplier of its slack,
c_j > sum of h_i lambda_i over the rows i of slack j (one term is nonzero for a bound pair).
Then (U*, s = 0) with the same lambda satisfies the KKT conditions of the soft QP: the
multiplier of s_j >= 0 is c_j + rho c_j s_j - sum h_i lambda_i = c_j - sum h_i lambda_i >= 0 at
s = 0.  In words: the directional derivative of the penalty at s = 0 is the weight c_j (the
quadratic term has zero slope there), larger than what relaxing the row can save, so the optimal
slack stays 0.  The soft QP is strictly convex, so this is its only solution: whenever the hard
QP is feasible the soft one returns the same plan, for any rho >= 0.  The quadratic term is there
because DAQP needs a positive definite Hessian; it also makes the slacks of an infeasible hard
problem unique, so that the three solvers agree there too.  :func:`largest_multipliers` measures
the multipliers in these units (:meth:`drift.koopman.mpc.KoopmanMPC.exact_penalty`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from ..control.base import CONSTRAINT_MODES, SoftPenalty
from .condensed import CondensedQP

__all__ = [
    "SLACK_REGULARIZATION",
    "check_constraints",
    "soften",
    "largest_multipliers",
    "calibrate_penalty",
    "largest_slack",
]

SLACK_REGULARIZATION = 1e-6
"""rho (dimensionless): the quadratic slack term (rho / 2) c_j s_j^2 is rho s_j / 2 times the linear one c_j s_j."""


def check_constraints(constraints: Any, penalty: Any) -> SoftPenalty | None:
    """Validate a constraint mode and its penalty: the penalty of ``"soft"``, None for ``"hard"``.

    Parameters
    ----------
    constraints : {"hard", "soft"}
        :data:`~drift.control.base.ConstraintMode`.
    penalty : SoftPenalty or None
        Required for ``"soft"``, not allowed for ``"hard"``.

    Returns
    -------
    SoftPenalty or None

    Raises
    ------
    ValueError
        An unknown mode, ``"soft"`` without a SoftPenalty, or ``"hard"`` with a penalty (it would be ignored).
    """
    if constraints not in CONSTRAINT_MODES:
        raise ValueError(f"constraints must be one of {CONSTRAINT_MODES}, got {constraints!r}")
    if constraints == "hard":
        if penalty is not None:
            raise ValueError(f"a penalty is used only with constraints='soft', got {penalty!r} for 'hard'")
        return None
    if not isinstance(penalty, SoftPenalty):
        raise ValueError(
            f"constraints='soft' needs penalty=SoftPenalty(...) (e.g. from KoopmanMPC.exact_penalty), got {penalty!r}"
        )
    return penalty


def soften(qp: CondensedQP, penalty: SoftPenalty, regularization: float = SLACK_REGULARIZATION) -> CondensedQP:
    """The soft QP of the hard condensed QP ``qp``: z = [U; s_x; s_f], cost plus the exact l1 penalty.

    Parameters
    ----------
    qp : CondensedQP
        Hard, from :func:`drift.koopman.qp.condensed_qp`.
    penalty : SoftPenalty
        Weights per unit slack of the state bound pairs and of the rows of X_f (cost units).
    regularization : float
        rho >= 0 of the quadratic slack term (see the module docstring).  Default:
        :data:`SLACK_REGULARIZATION`.

    Returns
    -------
    CondensedQP
        With ``n_slack`` = n (N-1) + rows of X_f slacks after U (state pairs stage by stage, then
        X_f), the rows C z >= b of ``qp`` relaxed by ``row_unit`` times their slack, and the rows
        s >= 0 appended.

    Raises
    ------
    ValueError
        ``qp`` is already soft, ``penalty`` is not a SoftPenalty, ``regularization`` is not a finite
        number >= 0, or a state box of zero width (no relative unit).
    """
    if qp.n_slack:
        raise ValueError(f"soften takes a hard QP, got one with {qp.n_slack} slacks")
    if not isinstance(penalty, SoftPenalty):
        raise ValueError(f"penalty must be a drift.control.base.SoftPenalty, got {type(penalty).__name__}")
    if not (np.isfinite(regularization) and regularization >= 0):
        raise ValueError(f"regularization must be a finite number >= 0, got {regularization!r}")
    n = qp.state_set.dim
    p, nz = qp.C.shape
    first = qp.n_input_rows
    n_state = qp.n_state_rows // 2  # one slack per bound pair
    n_s = n_state + qp.n_terminal_rows
    rows = np.arange(first, first + qp.n_state_rows + qp.n_terminal_rows)
    r = rows[: qp.n_state_rows] - first  # state row r: stage r // (2n), component r % n
    slack = np.concatenate([(r // (2 * n)) * n + r % n, n_state + np.arange(qp.n_terminal_rows)])
    if np.any(qp.row_unit[rows] <= 0):
        raise ValueError("a soft constraint row has no positive relative unit (a state box of zero width)")
    W = np.zeros((p, n_s))
    W[rows, slack] = qp.row_unit[rows]
    weights = np.concatenate([np.full(n_state, penalty.state), np.full(qp.n_terminal_rows, penalty.terminal)])
    H = np.zeros((nz + n_s, nz + n_s))
    H[:nz, :nz] = qp.H
    H[nz:, nz:] = np.diag(0.5 * regularization * weights)

    def pad(M: np.ndarray, extra_rows: int) -> np.ndarray:
        return np.concatenate([M, np.zeros((extra_rows,) + M.shape[1:])])

    return dataclasses.replace(
        qp,
        H=H,
        G_x=pad(qp.G_x, n_s),
        G_t=pad(qp.G_t, n_s),
        G_0=np.concatenate([qp.G_0, -weights]),
        C=np.block([[qp.C, W], [np.zeros((n_s, nz)), np.eye(n_s)]]),
        b_0=pad(qp.b_0, n_s),
        b_x=pad(qp.b_x, n_s),
        b_t=pad(qp.b_t, n_s),
        row_unit=np.concatenate([qp.row_unit, np.ones(n_s)]),
        n_slack=n_s,
    )


def largest_multipliers(qp: CondensedQP, multipliers: np.ndarray) -> tuple[float, float]:
    """The largest multiplier of a state row and of a row of X_f, in the relative units of the slacks.

    Parameters
    ----------
    qp : CondensedQP
        The hard QP the multipliers belong to.
    multipliers : ndarray (p,)
        Multiplier lambda_i >= 0 of each row C_i U >= b_i, per unit of C_i U (cost per m/s, ...).

    Returns
    -------
    (float, float)
        max |lambda_i| * ``row_unit[i]`` over the rows of (33e) at k+1..k+N-1 and over the rows of
        (33f) (0 where there are none): the weight per unit slack that relaxing the row would save.

    Raises
    ------
    ValueError
        ``multipliers`` does not have one entry per row of ``qp``, or is not finite.
    """
    lam = np.asarray(multipliers, float)
    if lam.shape != (len(qp.b_0),) or not np.all(np.isfinite(lam)):
        raise ValueError(f"multipliers must be {len(qp.b_0)} finite numbers, got shape {lam.shape}")
    rel = np.abs(lam) * qp.row_unit
    first, last = qp.n_input_rows, qp.n_input_rows + qp.n_state_rows
    state, terminal = rel[first:last], rel[last : last + qp.n_terminal_rows]
    return float(state.max(initial=0.0)), float(terminal.max(initial=0.0))


def calibrate_penalty(
    qp: CondensedQP,
    multipliers_at: Callable[[np.ndarray], np.ndarray | None],
    states: np.ndarray,
    factor: float = 2.0,
    floor: float = 1.0,
) -> SoftPenalty:
    """Exact-penalty weights from the largest multipliers of the hard QP ``qp`` over ``states``.

    Parameters
    ----------
    qp : CondensedQP
        The hard QP.
    multipliers_at : callable dx -> ndarray (p,) or None
        Row multipliers of ``qp`` solved at dx (per unit of each row), None where it is infeasible.
    states : ndarray (M, 3)
        Measured deviations to calibrate on (m/s, rad/s, m/s).
    factor : float
        Safety factor > 1 of :meth:`~drift.control.base.SoftPenalty.from_multipliers`.  Default: 2.
    floor : float
        Smallest multiplier assumed (cost units), > 0.  Default: 1.

    Returns
    -------
    SoftPenalty

    Raises
    ------
    ValueError
        ``states`` not a finite (M, 3) array, no state at which the hard QP is feasible, or bad
        ``factor``, ``floor``.
    """
    X = np.asarray(states, dtype=float)
    if X.ndim != 2 or X.shape[1] != 3 or len(X) == 0 or not np.all(np.isfinite(X)):
        raise ValueError(f"states must be a finite (M, 3) array with M >= 1, got shape {X.shape}")
    best, feasible = np.zeros(2), 0
    for dx in X:
        lam = multipliers_at(dx)
        if lam is not None:
            feasible += 1
            best = np.maximum(best, largest_multipliers(qp, lam))
    if not feasible:
        raise ValueError(f"the hard Problem 3 is infeasible at all {len(X)} states; no multipliers to calibrate on")
    return SoftPenalty.from_multipliers(best[0], best[1], factor=factor, floor=floor)


def largest_slack(qp: CondensedQP, z: np.ndarray) -> float:
    """Largest slack of the decision vector z of ``qp`` (relative units), 0 for a hard QP.

    Parameters
    ----------
    qp : CondensedQP
        The QP solved.
    z : ndarray (N m + n_slack,)
        Its solution [U; s].

    Returns
    -------
    float
        max(s) >= 0 (a slack solved to -1e-12 counts as 0).
    """
    if not qp.n_slack:
        return 0.0
    return max(float(np.max(np.asarray(z)[qp.n_inputs :])), 0.0)
