"""Target margins: where steady-state targets may move, and the terminal level certified for such targets.

An MPC whose terminal ingredients are centred on the target dx_s (Problem 1's ellipsoid (18f), Problem 2's
X_f (33f)) keeps its terminal state and terminal input inside the boxes Delta X, Delta U only if the
target leaves room: for every target with |dx_s| <= margin_x and |du_s| <= margin_u, the terminal set
around it must fit in the boxes tightened by the margins.  The designer chooses the margins; the target
solver (:class:`~drift.control.offset_free.target.SteadyStateTarget`) flags and rejects targets outside them.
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
    """Box |dx_s| <= x, |du_s| <= u of the targets for which the terminal ingredients are certified.

    Attributes
    ----------
    x : tuple of 3 floats
        margin_x (m/s, rad/s, m/s), > 0.
    u : tuple of 2 floats
        margin_u (N), > 0.

    Raises
    ------
    ValueError
        Not 3 and 2 finite numbers > 0.
    """

    x: tuple[float, ...]
    u: tuple[float, ...]

    def __post_init__(self) -> None:
        for name, n in (("x", 3), ("u", 2)):
            v = finite_tuple(getattr(self, name), n, f"TargetMargin.{name}")
            if min(v) <= 0:
                raise ValueError(f"TargetMargin.{name} must be > 0 in every component, got {v}")
            object.__setattr__(self, name, v)

    def contains(self, dx: np.ndarray, du: np.ndarray) -> bool:
        """Whether the target (dx, du) lies in the margin box (bounds included).

        Parameters
        ----------
        dx : ndarray (3,)
            Target state deviation dx_s (m/s, rad/s, m/s).
        du : ndarray (2,)
            Target input deviation du_s (N).

        Returns
        -------
        bool
        """
        return bool(np.all(np.abs(dx) <= np.array(self.x)) and np.all(np.abs(du) <= np.array(self.u)))


def tightened_boxes(state_set: Box, input_set: Box, margin: TargetMargin) -> tuple[Box, Box]:
    """The symmetric boxes (38) of Delta X and Delta U shrunk by the margins: half-widths b - margin.

    Parameters
    ----------
    state_set : Box
        Delta X (17b) (m/s, rad/s, m/s); its largest origin-symmetric sub-box is tightened.
    input_set : Box
        Delta U (17a) (N); likewise.
    margin : TargetMargin
        The target margins.

    Returns
    -------
    (Box, Box)
        The tightened symmetric state and input boxes.

    Raises
    ------
    ValueError
        A margin as large as the half-width it tightens (nothing would be left), or a box that does not
        contain the origin.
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
    """Levels alpha of Omega (24) whose translate around any target in the margin satisfies (38).

    Attributes
    ----------
    alpha_state : float
        alpha_X of the tightened state box (:func:`~drift.control.terminal.alpha_state_set`).
    alpha_input : float
        alpha_U of the tightened input box (:func:`~drift.control.terminal.alpha_input_set`).
    alpha_given : float
        The level supplied (e.g. the paper's 13 433 or a certified one), ``inf`` if none.
    """

    alpha_state: float
    alpha_input: float
    alpha_given: float

    @property
    def alpha(self) -> float:
        """min(alpha_state, alpha_input, alpha_given), the level to use with the margins."""
        return min(self.alpha_state, self.alpha_input, self.alpha_given)


def tightened_alpha(
    P: np.ndarray, K: np.ndarray, state_set: Box, input_set: Box, margin: TargetMargin, alpha: float = np.inf
) -> TightenedAlpha:
    """The terminal level of the NMPC (18f) recomputed for targets anywhere in the margin, eq. (38).

    With the terminal region {(dx - dx_s)'P(dx - dx_s) <= alpha} and the terminal law du_s + K (dx - dx_s),
    the state set condition (38b) and the input set condition (38a) hold for every |dx_s| <= margin_x,
    |du_s| <= margin_u when they hold for the boxes tightened by the margins (:func:`tightened_boxes`).
    Only these two set conditions are recomputed: the decrease condition of Omega (24) along the nonlinear
    map is proved (or sampled) at the design reference only and is **not** re-proved at a moved target.

    Parameters
    ----------
    P : ndarray (3, 3)
        Terminal penalty of (23), symmetric positive definite.
    K : ndarray (2, 3)
        Terminal gain dU = K dx (N s/m, N s/rad, N s/m).
    state_set : Box
        Delta X (17b).
    input_set : Box
        Delta U (17a).
    margin : TargetMargin
        The target margins.
    alpha : float
        A level that must not be exceeded either (e.g. from the decrease condition); ``inf`` by default.

    Returns
    -------
    TightenedAlpha

    Raises
    ------
    ValueError
        From :func:`tightened_boxes`, or ``alpha`` not > 0.
    """
    if not alpha > 0:
        raise ValueError(f"alpha must be > 0, got {alpha!r}")
    xs, us = tightened_boxes(state_set, input_set, margin)
    return TightenedAlpha(alpha_state_set(P, xs), alpha_input_set(P, K, us), float(alpha))
