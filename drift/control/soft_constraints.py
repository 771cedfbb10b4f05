"""Soft state and terminal constraints of Problem 1, (18e) and (18f): relative units, slacks, multipliers.

With ``constraints="soft"`` the NMPC (:class:`~drift.control.nmpc.NMPC`, :class:`~drift.realtime.sqp.SQPNMPC`)
relaxes each row i of (18e) at tau = k+1..k+N-1 by one slack s >= 0 in units of its half-width h_i around its
centre c_i, |dx_i - c_i| / h_i <= 1 + s (one side at most is violated), and (18f) by s_f >= 0 in units of alpha,
V(dx_N - dx_s) / alpha <= 1 + s_f; the cost (19) gains ``penalty.state * sum(s) + penalty.terminal * s_f``
(:class:`~drift.control.base.SoftPenalty`). Delta X is (17b); states in m/s, rad/s, m/s.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..vehicle.constraints import Box
from .base import CONSTRAINT_MODES, SoftPenalty

__all__ = ["require_constraints", "box_centre_width", "box_slacks", "relative_box_multipliers"]


def require_constraints(constraints: str, penalty: SoftPenalty | None) -> tuple[str, SoftPenalty | None]:
    """The constraint mode and its penalty, checked: a penalty is required with "soft", refused with "hard".

    Parameters
    ----------
    constraints, penalty : {"hard", "soft"}, SoftPenalty or None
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
    """Centre c and half-width h (read-only, once per box) of each row of Delta X, finite and h > 0: the relative units.

    Parameters
    ----------
    box : Box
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
    """The smallest slacks max(0, |dx_i - c_i| / h_i - 1) (m, 3) that the states ``dx`` need in the rows of ``box``.

    Parameters
    ----------
    dx, box : ndarray (m, 3), Box
    """
    c, h = box_centre_width(box)
    return np.maximum(np.abs(np.asarray(dx, dtype=float) - c) / h - 1.0, 0.0)


def relative_box_multipliers(lam: np.ndarray, box: Box, scale: np.ndarray) -> np.ndarray:
    """Multipliers of the state box on scaled NLP variables z = dx / scale, in relative units: |lam| h / scale
    (relaxing a row by one half-width h moves the bound on z by h / scale), those of ``SoftPenalty.state``.

    Parameters
    ----------
    lam, box, scale : ndarray (m, 3), Box, ndarray (3,)
        Multipliers of the bounds on z (cost per unit of z, e.g. CasADi's ``lam_x``), Delta X, and dx / z.
    """
    _, h = box_centre_width(box)
    return np.abs(np.asarray(lam, dtype=float)) * h / np.asarray(scale, dtype=float)
