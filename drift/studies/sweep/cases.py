"""The runs of a sweep: plant perturbations, initial states and disturbances (Section 4).

A :class:`RunCase` is one closed loop of :func:`drift.studies.sweep.run_sweep`; this
module builds them: the paper's five uncertainty cases of Figs. 9, 10, 16, 17
(:func:`paper_cases`), grids over mu and C (:func:`uncertainty_grid`) and grids of
initial states in the v_y-gamma plane for regions of attraction
(:func:`roa_cases`).  Seeded random runs are in :mod:`drift.studies.sweep.sampling`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ...control.validation import finite_tuple
from ...scenarios import PAPER_CASE_LABELS, PAPER_PERTURBATIONS
from ...simulation import DisturbanceSpec

__all__ = ["RunCase", "paper_cases", "uncertainty_grid", "roa_cases"]


@dataclass(frozen=True)
class RunCase:
    """One closed loop: plant perturbation, initial deviation, disturbance, length.

    Parameters
    ----------
    dx0 : 3 floats
        Initial deviation dx(0) from the controller's reference (m/s, rad/s, m/s).
    d_mu, d_Cx, d_Cy : float
        Plant parameter deviations: mu + d_mu, C_x + d_Cx, C_y + d_Cy (-).
    n_steps : int
        Closed-loop steps of T_s = 0.01 s.
    disturbance : DisturbanceSpec, optional
        State disturbance of eq. (47).
    seed : int
        Seed of any random part of the run (disturbance noise).
    label : str
        Free text (e.g. ``"mu-0.05"``); it is part of the cache key.
    max_consecutive_failures : int
        Stop the run (a failure) after this many solver failures in a row;
        0 never stops.  Bounds the cost of hopeless runs in large sweeps.
    stop_outside_state_set : bool
        Stop the run (a failure) as soon as the state leaves X (12b).

    Raises
    ------
    ValueError
        ``dx0`` is not 3 finite numbers, a deviation is not finite, ``n_steps`` is not a positive
        integer, ``max_consecutive_failures`` is not an integer >= 0, or ``seed`` < 0.
    """

    dx0: tuple[float, float, float]
    d_mu: float = 0.0
    d_Cx: float = 0.0
    d_Cy: float = 0.0
    n_steps: int = 300
    disturbance: DisturbanceSpec | None = None
    seed: int = 0
    label: str = ""
    max_consecutive_failures: int = 0
    stop_outside_state_set: bool = False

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
    """The five cases of Figs. 9-10 (NMPC) and 16-17 (Koopman MPC), keyed by :data:`drift.scenarios.PAPER_CASE_LABELS`.

    Parameters
    ----------
    dx0 : 3 floats
        Initial deviation (m/s, rad/s, m/s): [-1.2, 0.2, -2] for the NMPC,
        [-1, 0.2, -2] for the Koopman MPC.
    n_steps : int
        Steps of T_s = 0.01 s.

    Returns
    -------
    dict str -> RunCase
        Labelled cases with the perturbations of :data:`drift.scenarios.PAPER_PERTURBATIONS`.

    Raises
    ------
    ValueError
        ``dx0`` is not 3 finite numbers or ``n_steps`` is not a positive integer.
    """
    return {k: RunCase(tuple(dx0), n_steps=n_steps, label=k, **PAPER_PERTURBATIONS[k]) for k in PAPER_CASE_LABELS}


def uncertainty_grid(
    dx0s: Sequence[Sequence[float]],
    d_mu: Sequence[float] = (0.0,),
    d_C: Sequence[float] = (0.0,),
    n_steps: int = 300,
    disturbance: DisturbanceSpec | None = None,
) -> list[RunCase]:
    """Every combination of initial deviation, Delta mu and Delta C (= Delta C_x = Delta C_y, as in the paper).

    Parameters
    ----------
    dx0s : sequence of 3 floats
        Initial deviations dx(0) (m/s, rad/s, m/s), e.g. an ndarray (n, 3).
    d_mu : sequence of float
        Friction deviations Delta mu (-).
    d_C : sequence of float
        Air-resistance deviations Delta C_x = Delta C_y (-).
    n_steps : int
        Closed-loop steps of T_s = 0.01 s of every case.
    disturbance : DisturbanceSpec, optional
        State disturbance of eq. (47) of every case.

    Returns
    -------
    list of RunCase
        len(d_mu) * len(d_C) * len(dx0s) cases, the initial deviation varying fastest and Delta mu
        slowest, labelled ``"dmu=<d_mu> dC=<d_C> dx0#<i>"``.

    Raises
    ------
    ValueError
        :class:`RunCase` rejects a case (e.g. a non-finite value or ``n_steps`` < 1).
    """
    return [
        RunCase(
            tuple(x0),
            d_mu=float(m),
            d_Cx=float(c),
            d_Cy=float(c),
            n_steps=n_steps,
            disturbance=disturbance,
            label=f"dmu={m:+.4g} dC={c:+.4g} dx0#{i}",
        )
        for m in d_mu
        for c in d_C
        for i, x0 in enumerate(dx0s)
    ]


def roa_cases(
    x_ref: Sequence[float],
    vy_values: Sequence[float],
    gamma_values: Sequence[float],
    n_steps: int = 300,
) -> list[RunCase]:
    """Initial states on a grid of the v_y-gamma plane with v_x = v_x^ref (region of attraction).

    Parameters
    ----------
    x_ref : 3 floats
        Reference state (m/s, rad/s, m/s).
    vy_values, gamma_values : sequences of float
        Absolute lateral velocities (m/s) and yaw rates (rad/s); the cases are
        ordered with gamma varying fastest, so a result vector reshapes to
        (len(vy_values), len(gamma_values)).
    n_steps : int
        Closed-loop steps of T_s = 0.01 s of every case.

    Returns
    -------
    list of RunCase
        len(vy_values) * len(gamma_values) cases with dx(0) = (v_y - v_y^ref, gamma - gamma^ref, 0),
        labelled ``"roa vy=<v_y> r=<gamma>"``.

    Raises
    ------
    ValueError
        ``x_ref`` is not 3 numbers, an initial deviation is not finite, or ``n_steps`` < 1.
    """
    x_ref = np.asarray(x_ref, dtype=float).reshape(3)
    return [
        RunCase((float(vy - x_ref[0]), float(r - x_ref[1]), 0.0), n_steps=n_steps, label=f"roa vy={vy:.4g} r={r:.4g}")
        for vy in vy_values
        for r in gamma_values
    ]
