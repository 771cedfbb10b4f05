"""Soft state and terminal constraints of Problem 1 (18e), (18f): relative units, slacks, multipliers.

With :data:`~drift.control.base.ConstraintMode` ``"soft"`` the NMPC (:class:`~drift.control.nmpc.NMPC`,
:class:`~drift.control.sqp.SQPNMPC`) relaxes

* each row i of the state box (18e) dx in Delta X at the predicted stages tau = k+1..k+N-1 by one slack
  s >= 0 in units of the row's half-width h_i = (ub_i - lb_i) / 2 around its centre c_i:
  |dx_i - c_i| / h_i <= 1 + s (one slack per row covers both sides: at most one side can be violated);
* the terminal constraint (18f) by s_f >= 0 in units of alpha: V(dx_N - dx_s) / alpha <= 1 + s_f,

and adds ``penalty.state * sum(s) + penalty.terminal * s_f`` to the cost (19)
(:class:`~drift.control.base.SoftPenalty`).  This module holds what both solvers share: the check of the
mode, the slacks a plan needs and the conversion of the hard problem's multipliers to those units.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..vehicle.constraints import Box
from .base import CONSTRAINT_MODES, SoftPenalty

__all__ = ["require_constraints", "box_centre_width", "box_slacks", "relative_box_multipliers"]


def require_constraints(constraints: str, penalty: SoftPenalty | None) -> tuple[str, SoftPenalty | None]:
    """The constraint mode and its penalty, checked.

    Parameters
    ----------
    constraints : {"hard", "soft"}
        :data:`~drift.control.base.ConstraintMode`.
    penalty : SoftPenalty or None
        The weights of the soft constraints: required with ``"soft"``, refused with ``"hard"``.

    Returns
    -------
    constraints : str
    penalty : SoftPenalty or None

    Raises
    ------
    ValueError
        ``constraints`` is not one of :data:`~drift.control.base.CONSTRAINT_MODES`; ``"soft"`` without a
        :class:`~drift.control.base.SoftPenalty`; a penalty with ``"hard"`` (it would be ignored).
    """
    if not isinstance(constraints, str) or constraints not in CONSTRAINT_MODES:
        raise ValueError(f"constraints must be one of {CONSTRAINT_MODES}, got {constraints!r}")
    if constraints == "soft" and not isinstance(penalty, SoftPenalty):
        raise ValueError(
            f"constraints='soft' needs penalty=SoftPenalty(state, terminal), got {penalty!r}; calibrate one with "
            "NMPC.exact_penalty(states) on the hard problem"
        )
    if constraints == "hard" and penalty is not None:
        raise ValueError(f"a penalty is only used with constraints='soft', got constraints='hard' and {penalty!r}")
    return constraints, penalty


def box_centre_width(box: Box) -> tuple[np.ndarray, np.ndarray]:
    """Centre c and half-width h of each row of ``box``, the relative units of its soft rows.

    Parameters
    ----------
    box : Box
        The state box Delta X (17b) (m/s, rad/s, m/s).

    Returns
    -------
    centre, half_width : ndarray (3,)
        (ub + lb) / 2 and (ub - lb) / 2 (m/s, rad/s, m/s); read-only arrays, computed once per box (the
        SQP asks for them in every iteration).

    Raises
    ------
    ValueError
        A bound is not finite or a row has zero width (a row without a finite positive width has no
        relative unit).
    """
    return _centre_width(box)


@lru_cache(maxsize=64)
def _centre_width(box: Box) -> tuple[np.ndarray, np.ndarray]:
    lb, ub = box.lb, box.ub
    h = 0.5 * (ub - lb)
    if not (np.all(np.isfinite(lb)) and np.all(np.isfinite(ub)) and np.all(h > 0)):
        raise ValueError(f"soft state constraints need finite bounds of positive width, got {box!r}")
    c = 0.5 * (ub + lb)
    c.setflags(write=False)
    h.setflags(write=False)
    return c, h


def box_slacks(dx: np.ndarray, box: Box) -> np.ndarray:
    """The smallest slacks of the soft box rows that the states ``dx`` need (relative units).

    Parameters
    ----------
    dx : ndarray (m, 3)
        State deviations (m/s, rad/s, m/s).
    box : Box
        Delta X (17b).

    Returns
    -------
    ndarray (m, 3)
        max(0, |dx_i - c_i| / h_i - 1) per row (units of the half-width, dimensionless).
    """
    c, h = box_centre_width(box)
    return np.maximum(np.abs(np.asarray(dx, dtype=float) - c) / h - 1.0, 0.0)


def relative_box_multipliers(lam: np.ndarray, box: Box, scale: np.ndarray) -> np.ndarray:
    """Multipliers of the state box on scaled NLP variables z = dx / scale, in relative units.

    Relaxing a row by one unit of its half-width h moves the bound on z by h / scale, so the cost
    sensitivity per relative unit is |lam| h / scale.

    Parameters
    ----------
    lam : ndarray (m, 3)
        Multipliers of the bounds on z (cost units per unit of z), e.g. CasADi's ``lam_x``.
    box : Box
        Delta X (17b).
    scale : ndarray (3,)
        Scale of the variables, dx = scale * z (m/s, rad/s, m/s per unit).

    Returns
    -------
    ndarray (m, 3)
        |lam| h / scale (cost units per unit slack, the units of :attr:`SoftPenalty.state`).
    """
    _, h = box_centre_width(box)
    return np.abs(np.asarray(lam, dtype=float)) * h / np.asarray(scale, dtype=float)
