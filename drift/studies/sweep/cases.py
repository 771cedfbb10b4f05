"""The runs of a sweep (Section 4): the paper's uncertainty cases and grids of initial states; ValueError for a field
out of range.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ...control.validation import finite_tuple
from ...scenarios import PAPER_CASE_LABELS, PAPER_PERTURBATIONS
from ...simulation import DisturbanceSpec

__all__ = ["RunCase", "paper_cases", "roa_cases"]


@dataclass(frozen=True)
class RunCase:
    """One closed loop: plant perturbation, initial deviation, disturbance, length and stop rules."""

    dx0: tuple[float, float, float]
    """Initial deviation dx(0) from the controller's reference (m/s, rad/s, m/s)."""
    d_mu: float = 0.0
    """Deviation of the plant's mu from the model's (-); the plant has mu + d_mu."""
    d_Cx: float = 0.0
    """Deviation of the plant's C_x (-)."""
    d_Cy: float = 0.0
    """Deviation of the plant's C_y (-)."""
    n_steps: int = 300
    """Closed-loop steps of T_s = 0.01 s, >= 1."""
    disturbance: DisturbanceSpec | None = None
    """State disturbance of eq. (47), or None."""
    seed: int = 0
    """Seed of the random part of the run (disturbance noise), >= 0."""
    label: str = ""
    """Free text, e.g. ``"mu-0.05"``; part of the cache key."""
    max_consecutive_failures: int = 0
    """Solver failures in a row that stop the run as a failure; 0 never stops."""
    stop_outside_state_set: bool = False
    """Stop the run as a failure when the state leaves X (12b)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "dx0", finite_tuple(self.dx0, 3, "initial deviation dx0"))
        for name in ("d_mu", "d_Cx", "d_Cy"):
            v = getattr(self, name)
            if not np.isfinite(v):
                raise ValueError(f"RunCase.{name} must be finite, got {v!r}")
            object.__setattr__(self, name, float(v))
        if int(self.n_steps) != self.n_steps or self.n_steps < 1:
            raise ValueError(f"RunCase.n_steps must be a positive integer, got {self.n_steps!r}")
        if int(self.max_consecutive_failures) != self.max_consecutive_failures or self.max_consecutive_failures < 0:
            raise ValueError(
                f"RunCase.max_consecutive_failures must be an integer >= 0, got {self.max_consecutive_failures!r}"
            )
        if self.seed < 0:
            raise ValueError(f"RunCase.seed must be >= 0, got {self.seed!r}")


def paper_cases(dx0: Sequence[float], n_steps: int = 300) -> dict[str, RunCase]:
    """The five cases of Figs. 9-10 (NMPC) and 16-17 (Koopman MPC), keyed by :data:`~drift.scenarios.PAPER_CASE_LABELS`.

    Parameters
    ----------
    dx0 : 3 floats (m/s, rad/s, m/s)
    n_steps : int
        Steps of T_s = 0.01 s.
    """
    return {k: RunCase(tuple(dx0), n_steps=n_steps, label=k, **PAPER_PERTURBATIONS[k]) for k in PAPER_CASE_LABELS}


def roa_cases(
    x_ref: Sequence[float],
    vy_values: Sequence[float],
    gamma_values: Sequence[float],
    n_steps: int = 300,
) -> list[RunCase]:
    """Initial states on a v_y-gamma grid with v_x = v_x^ref, for a region of attraction.

    Parameters
    ----------
    x_ref : 3 floats (m/s, rad/s, m/s)
    vy_values, gamma_values : sequences of float (m/s, rad/s)
        Absolute values; gamma varies fastest, so the results reshape to (len(vy_values), len(gamma_values)).
    n_steps : int
        Steps of T_s = 0.01 s.
    """
    x_ref = np.asarray(x_ref, dtype=float).reshape(3)
    return [
        RunCase((float(vy - x_ref[0]), float(r - x_ref[1]), 0.0), n_steps=n_steps, label=f"roa vy={vy:.4g} r={r:.4g}")
        for vy in vy_values
        for r in gamma_values
    ]
