"""Soft state and terminal constraints of the Koopman-MPC: slack variables with an exact l1 penalty.

:func:`soften` relaxes each bound pair of the state box (33e) at tau = k+1..k+N-1 by one slack s >= 0 in units of
its half-width h_j, lb_j - h_j s <= dx_j(tau) <= ub_j + h_j s, and each row of X_f (33f) in units of b_i > 0,
h_i'(dx(k+N) - dx_s) <= b_i (1 + s_i); the input box (33d) stays hard.  The cost becomes (34a) +
``penalty.state`` sum(s_x) + ``penalty.terminal`` sum(s_f) + (rho / 2) sum(c_j s_j^2), c_j the weight of slack j,
rho = :data:`SLACK_REGULARIZATION`.  The penalty is exact for any rho >= 0: with every c_j above the multipliers of its
rows (:func:`largest_multipliers`), the soft QP returns the hard plan wherever the hard QP is feasible.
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
"""rho, the weight of the quadratic slack term relative to the linear one (dimensionless)."""


def check_constraints(constraints: Any, penalty: Any) -> SoftPenalty | None:
    """The penalty of ``"soft"``, None for ``"hard"``; ValueError for an unknown mode or a missing or surplus penalty.

    Parameters
    ----------
    constraints, penalty : ConstraintMode, SoftPenalty or None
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
    """The soft QP of the hard condensed QP ``qp``: z = [U; s_x; s_f] and the exact l1 penalty (module docstring); the
    n (N-1) state slacks (stage by stage) and one slack per row of X_f follow U, the rows of ``qp`` are relaxed by
    ``row_unit`` times their slack and the rows s >= 0 appended.  ValueError if ``qp`` is soft already, for a bad
    ``penalty`` or ``regularization``, or a state box of zero width.

    Parameters
    ----------
    qp, penalty : CondensedQP, SoftPenalty
        Hard, from :func:`drift.koopman.qp.condensed_qp`, and the weights per unit slack.
    regularization : float
        rho >= 0.  Default: :data:`SLACK_REGULARIZATION`.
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
    """The largest multiplier of a state row and of a row of X_f, in the slacks' units: what relaxing a row would save.

    Parameters
    ----------
    qp, multipliers : CondensedQP, ndarray (p,)
        The hard QP, and the multipliers lambda_i >= 0 of its rows per unit of C_i U (finite, else ValueError).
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
    """Exact-penalty weights from the largest multipliers of the hard QP ``qp`` over the feasible ``states``;
    ValueError as :meth:`drift.koopman.mpc.KoopmanMPC.exact_penalty`.

    Parameters
    ----------
    qp : CondensedQP (hard)
    multipliers_at : callable dx -> ndarray (p,) or None
        Row multipliers of ``qp`` solved at dx (per unit of each row), None where it is infeasible.
    states, factor, floor
        As :meth:`drift.koopman.mpc.KoopmanMPC.exact_penalty`.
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
    """Largest slack max(s, 0) of the decision vector of ``qp``, 0 for a hard QP.

    Parameters
    ----------
    qp, z : CondensedQP, ndarray (N m + n_slack,)
        The QP solved and its solution [U; s].
    """
    if not qp.n_slack:
        return 0.0
    return max(float(np.max(np.asarray(z)[qp.n_inputs :])), 0.0)
