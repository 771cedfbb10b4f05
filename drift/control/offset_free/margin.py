"""Target margins: where steady-state targets may move, and the terminal level certified for such targets.

An MPC whose terminal set is centred on the target dx_s (Problem 1's (18f), Problem 2's X_f (33f)) keeps its terminal
state and input inside Delta X, Delta U only if the terminal set around every target with |dx_s| <= margin_x,
|du_s| <= margin_u fits in the boxes tightened by the margins; the target solver rejects targets outside them. Bad
arguments raise ValueError.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...vehicle.constraints import Box
from ..terminal import alpha_input_set, alpha_state_set, half_widths
from ..validation import finite_tuple

__all__ = ["TargetMargin", "TightenedAlpha", "tightened_boxes", "tightened_alpha"]


@dataclass(frozen=True)
class TargetMargin:
    """Box |dx_s| <= x, |du_s| <= u of the targets for which the terminal ingredients are certified."""

    x: tuple[float, ...]
    """margin_x (m/s, rad/s, m/s), 3 finite numbers > 0."""
    u: tuple[float, ...]
    """margin_u (N), 2 finite numbers > 0."""

    def __post_init__(self) -> None:
        for name, n in (("x", 3), ("u", 2)):
            v = finite_tuple(getattr(self, name), n, f"TargetMargin.{name}")
            if min(v) <= 0:
                raise ValueError(f"TargetMargin.{name} must be > 0 in every component, got {v}")
            object.__setattr__(self, name, v)

    def contains(self, dx: np.ndarray, du: np.ndarray) -> bool:
        """Whether the target (dx_s, du_s) lies in the margin box (bounds included).

        Parameters
        ----------
        dx, du : ndarray (3,), (2,)
        """
        return bool(np.all(np.abs(dx) <= np.array(self.x)) and np.all(np.abs(du) <= np.array(self.u)))


def tightened_boxes(state_set: Box, input_set: Box, margin: TargetMargin) -> tuple[Box, Box]:
    """The largest origin-symmetric boxes (38) in Delta X (17b) and Delta U (17a), half-widths b - margin > 0.

    Parameters
    ----------
    state_set, input_set, margin : Box, Box, TargetMargin
    """
    out = []
    for box, m, what in ((state_set, margin.x, "state"), (input_set, margin.u, "input")):
        b = half_widths(box.symmetric()) - np.array(m)
        if np.any(b <= 0):
            raise ValueError(
                f"the {what} margin {m} leaves no room in the symmetric {what} box of half-widths "
                f"{half_widths(box.symmetric())}"
            )
        out.append(Box(-b, b, box.names))
    return out[0], out[1]


@dataclass(frozen=True)
class TightenedAlpha:
    """Levels alpha of Omega (24) whose translate around any target in the margin satisfies (38)."""

    alpha_state: float
    """alpha_X of the tightened state box (:func:`~drift.control.terminal.alpha_state_set`)."""
    alpha_input: float
    """alpha_U of the tightened input box (:func:`~drift.control.terminal.alpha_input_set`)."""
    alpha_given: float
    """The level supplied (e.g. a certified one), ``inf`` if none."""

    @property
    def alpha(self) -> float:
        """min(alpha_state, alpha_input, alpha_given), the level to use with the margins."""
        return min(self.alpha_state, self.alpha_input, self.alpha_given)


def tightened_alpha(
    P: np.ndarray, K: np.ndarray, state_set: Box, input_set: Box, margin: TargetMargin, alpha: float = np.inf
) -> TightenedAlpha:
    """The terminal level of (18f) recomputed for targets anywhere in the margin, eq. (38): with the region
    {(dx - dx_s)'P(dx - dx_s) <= alpha} and the law du_s + K (dx - dx_s), (38b) and (38a) hold for every target in the
    margin when they hold for :func:`tightened_boxes`. The decrease condition of (24) is proved (or sampled) at the
    design reference only, **not** at a moved target.

    Parameters
    ----------
    P, K : ndarray (3, 3), (2, 3)
        Terminal penalty of (23) and gain dU = K dx.
    state_set, input_set, margin
        As in :func:`tightened_boxes`.
    alpha : float > 0
        A level not to exceed either (e.g. from the decrease condition). Default: inf.
    """
    if not alpha > 0:
        raise ValueError(f"alpha must be > 0, got {alpha!r}")
    xs, us = tightened_boxes(state_set, input_set, margin)
    return TightenedAlpha(alpha_state_set(P, xs), alpha_input_set(P, K, us), float(alpha))
