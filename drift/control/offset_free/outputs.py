"""The outputs an offset-free MPC holds at their reference values: names, the drifting choice, the map.

Two inputs [F_yf, F_xr] hold at most two outputs without offset (the target has 5 unknowns, 3 fixed by the
steady-state equations). The outputs are functions of the absolute state x = x_ref + dx = [v_y, gamma, v_x].
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from ...errors import DomainError

__all__ = ["TRACKABLE_OUTPUTS", "DRIFT_TRACKED", "require_tracked", "tracked_outputs"]

TRACKABLE_OUTPUTS: tuple[str, ...] = ("vy", "gamma", "vx", "beta")
"""Trackable outputs: the states v_y (m/s), gamma (rad/s), v_x (m/s) and the sideslip beta = atan(v_y / v_x) (rad)."""

DRIFT_TRACKED: tuple[str, str] = ("beta", "gamma")
"""The outputs held for drifting, sideslip beta and yaw rate gamma, which define the drift (docs/control.md)."""


def require_tracked(tracked: Sequence[str]) -> tuple[str, str]:
    """``tracked`` as a pair of two distinct names of :data:`TRACKABLE_OUTPUTS`, else ValueError.

    Parameters
    ----------
    tracked : sequence of 2 str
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
    """The tracked outputs of absolute states (..., 2), or a CasADi expression (2,) for a CasADi ``x``; ValueError for
    bad ``tracked`` or a last axis other than 3, DomainError for beta at v_x <= 0 or a non-finite state.

    Parameters
    ----------
    x : array_like (..., 3) or casadi.SX or casadi.MX (3,)
        Absolute states [v_y, gamma, v_x], vectorized over leading axes.
    tracked : sequence of 2 str, default :data:`DRIFT_TRACKED`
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
