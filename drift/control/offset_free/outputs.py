"""The outputs an offset-free MPC holds at their reference values: names, the drifting choice, the map.

With two inputs [F_yf, F_xr] at most two outputs can be held without offset when the plant differs from the
prediction model (the steady-state target has 5 unknowns, 3 of them fixed by the steady-state equations).
The outputs are functions of the absolute state x = x_ref + dx = [v_y, gamma, v_x] (m/s, rad/s, m/s).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from ...errors import DomainError

__all__ = ["TRACKABLE_OUTPUTS", "DRIFT_TRACKED", "require_tracked", "tracked_outputs"]

TRACKABLE_OUTPUTS: tuple[str, ...] = ("vy", "gamma", "vx", "beta")
"""Names of the outputs that can be tracked: the three states v_y (m/s), gamma (rad/s), v_x (m/s) and the
sideslip angle beta = atan(v_y / v_x) (rad) of the absolute state."""

DRIFT_TRACKED: tuple[str, str] = ("beta", "gamma")
"""The outputs held for drifting: the sideslip angle beta (rad) and the yaw rate gamma (rad/s).

The rule: a drift is a large sideslip held at the yaw rate of the circle, so these two define the
manoeuvre; the longitudinal speed v_x is the coordinate given up first.  A lower friction coefficient
cannot carry the same lateral acceleration v_x gamma at the same speed, so on such a road v_x must settle
lower, and holding v_x instead would force beta or gamma away from the drift.  The pair is fixed by
this rule, not chosen by any score of closed-loop runs.
"""


def require_tracked(tracked: Sequence[str]) -> tuple[str, str]:
    """``tracked`` as a pair of two distinct names of :data:`TRACKABLE_OUTPUTS`.

    Parameters
    ----------
    tracked : sequence of 2 str
        Output names, e.g. :data:`DRIFT_TRACKED`.

    Returns
    -------
    (str, str)

    Raises
    ------
    ValueError
        ``tracked`` is a single string, not two names, two equal names, or contains an unknown name.
    """
    if isinstance(tracked, str) or not isinstance(tracked, Sequence):
        raise ValueError(f"tracked outputs must be a pair of names from {TRACKABLE_OUTPUTS}, got {tracked!r}")
    names = tuple(tracked)
    unknown = [n for n in names if n not in TRACKABLE_OUTPUTS]
    if unknown:
        raise ValueError(f"unknown tracked output(s) {unknown!r}; the names are {TRACKABLE_OUTPUTS}")
    if len(names) != 2 or names[0] == names[1]:
        raise ValueError(
            f"exactly 2 distinct tracked outputs are needed (2 inputs hold at most 2 outputs without offset), "
            f"got {names!r}"
        )
    return names  # type: ignore[return-value]


def _output(name: str, vy: Any, gamma: Any, vx: Any, atan: Any) -> Any:
    """One named output of the absolute state components (NumPy arrays or CasADi symbols)."""
    if name == "beta":
        return atan(vy / vx)
    return {"vy": vy, "gamma": gamma, "vx": vx}[name]


def tracked_outputs(x: Any, tracked: Sequence[str] = DRIFT_TRACKED) -> Any:
    """The tracked outputs of absolute states: beta = atan(v_y / v_x) (rad), or a state component.

    Parameters
    ----------
    x : array_like (..., 3) or CasADi SX/MX (3,)
        Absolute states [v_y, gamma, v_x] (m/s, rad/s, m/s), vectorized over leading axes; a CasADi column
        of 3 entries gives a CasADi expression (the target solver differentiates it).
    tracked : sequence of 2 str
        Output names of :data:`TRACKABLE_OUTPUTS`; :data:`DRIFT_TRACKED` by default.

    Returns
    -------
    ndarray (..., 2) or CasADi expression (2,)
        The outputs in the order of ``tracked`` (rad for beta, rad/s for gamma, m/s for v_y, v_x).

    Raises
    ------
    ValueError
        Bad ``tracked`` (:func:`require_tracked`) or a NumPy ``x`` whose last axis is not 3.
    DomainError
        ``"beta"`` requested for a state with v_x <= 0 or a non-finite state, where beta is not defined.
    """
    names = require_tracked(tracked)
    if isinstance(x, (ca.SX, ca.MX)):
        if x.numel() != 3:
            raise ValueError(f"a CasADi state must have 3 entries [v_y, gamma, v_x], got {x.numel()}")
        return ca.vertcat(*(_output(n, x[0], x[1], x[2], ca.atan) for n in names))
    x = np.asarray(x, dtype=float)
    if x.shape[-1:] != (3,):
        raise ValueError(f"states must have last dimension 3 [v_y, gamma, v_x], got shape {x.shape}")
    if "beta" in names and not (np.all(np.isfinite(x)) and np.all(x[..., 2] > 0)):
        raise DomainError(f"the sideslip angle beta = atan(v_y / v_x) needs finite states with v_x > 0, got {x}")
    return np.stack([_output(n, x[..., 0], x[..., 1], x[..., 2], np.arctan) for n in names], axis=-1)
