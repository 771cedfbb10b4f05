"""Offset-free MPC: an MPC regulating to a steady-state target that a disturbance observer keeps current.

:class:`OffsetFreeMPC` wraps any controller whose ``solve`` accepts a :class:`~drift.control.base.Target`. Each step
the observer turns dx(k) (m/s, rad/s, m/s) and the input of k - 1 into d^(k), the target solver computes (dx_s, du_s)
for it (or keeps the previous target, flagged), and the inner controller solves with ``Target(dx_s, du_s, d)``. If
the loop settles, the innovation vanishes, so the settled point is a steady state of the model with d^ at which the
inner controller applies du_s: the tracked outputs equal their references (Pannocchia & Rawlings 2003).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import casadi as ca
import numpy as np

from ...reprs import short_repr
from ...vehicle.constraints import Box
from ..base import ControlResult, Target
from ..validation import deviation_vector
from .observer import DisturbanceObserver, ObserverTuning
from .outputs import DRIFT_TRACKED
from .target import TARGET_FLAGS, SteadyStateTarget, TargetSettings, TargetSolution

__all__ = ["TargetController", "OffsetFreeHistory", "OffsetFreeMPC"]


class TargetController(Protocol):
    """An inner controller of :class:`OffsetFreeMPC`: ``solve(dx, target)`` regulates to ``target``."""

    def solve(self, dx: np.ndarray, target: Target | None = None) -> ControlResult:
        """Input for the measured state deviation, regulating to ``target``.

        Parameters
        ----------
        dx, target : ndarray (3,), Target or None
        """
        ...

    def reset(self) -> None:
        """Forget warm starts and stored plans before a new run."""
        ...


@dataclass(frozen=True)
class OffsetFreeHistory:
    """Per-step record of an :class:`OffsetFreeMPC` run, one row per ``solve`` since the last ``reset``."""

    __repr__ = short_repr

    dx_hat: np.ndarray
    """Estimated state deviations (n, 3)."""
    d_hat: np.ndarray
    """Estimated disturbances d^ (n, 3) (per sample)."""
    target_dx: np.ndarray
    """Target state deviation in use dx_s (n, 3)."""
    target_du: np.ndarray
    """Target input deviation in use du_s (n, 2)."""
    target_d: np.ndarray
    """Disturbance of the target in use (n, 3), B_d d^ where the target was accepted."""
    accepted: np.ndarray
    """Whether the step's new target was accepted (n,)."""
    flags: np.ndarray
    """Which of :data:`~drift.control.offset_free.target.TARGET_FLAGS` rejected it (n, 4), bool."""
    residual: np.ndarray
    """Newton's final max |residual| (n,)."""
    iterations: np.ndarray
    """Newton iterations (n,)."""

    @property
    def flagged_steps(self) -> int:
        """Number of steps whose new target was rejected."""
        return int(np.sum(~self.accepted))


class OffsetFreeMPC:
    """Offset-free MPC (a :class:`~drift.control.base.Controller`): observer, steady-state target and inner MPC.

    Parameters
    ----------
    inner : TargetController
        E.g. the NMPC or the Koopman-MPC.
    observer, target_solver : DisturbanceObserver, SteadyStateTarget
        An observer of the full state (C = I, else ValueError), and the target of the outputs held without offset.
    """

    def __init__(self, inner: TargetController, observer: DisturbanceObserver, target_solver: SteadyStateTarget):
        if not np.array_equal(observer.gain.C, np.eye(3)):
            raise ValueError(f"OffsetFreeMPC needs an observer of the full state (C = I), got C = {observer.gain.C}")
        self.inner, self.observer, self.target_solver = inner, observer, target_solver
        self.reset()

    @property
    def tracked(self) -> tuple[str, str]:
        """The outputs held without offset (the target solver's)."""
        return self.target_solver.tracked

    @classmethod
    def from_system(
        cls,
        system,
        inner: TargetController,
        tracked: Sequence[str] = DRIFT_TRACKED,
        tuning: ObserverTuning | None = None,
        settings: TargetSettings | None = None,
        step: ca.Function | None = None,
    ) -> OffsetFreeMPC:
        """Offset-free NMPC: observer and target on the nonlinear prediction model (15) of ``system``.

        Parameters
        ----------
        system, inner : TransformedSystem, TargetController
            The system and the NMPC built on it.
        tracked : sequence of 2 str, default :data:`~drift.control.offset_free.outputs.DRIFT_TRACKED`
        tuning, settings : ObserverTuning, TargetSettings, optional
            Observer noise levels and target settings. Defaults: ``ObserverTuning()``, ``TargetSettings()``.
        step : casadi.Function, optional
            The map f(dx[3], du[2]) -> dx+[3] the NMPC predicts with, ``nmpc.prediction_step()``, so that observer and
            target use it too. Default: the system's own.
        """
        observer = (
            DisturbanceObserver.from_system(system, tuning)
            if step is None
            else DisturbanceObserver.from_step(step, tuning)
        )
        return cls(inner, observer, SteadyStateTarget.from_system(system, tracked, settings, step))

    @classmethod
    def from_linear(
        cls,
        A: np.ndarray,
        B: np.ndarray,
        x_ref: Sequence[float],
        state_set: Box,
        input_set: Box,
        inner: TargetController,
        tracked: Sequence[str] = DRIFT_TRACKED,
        tuning: ObserverTuning | None = None,
        settings: TargetSettings | None = None,
    ) -> OffsetFreeMPC:
        """Offset-free MPC of a linear prediction model dx+ = A dx + B du, e.g. the DMDc model (26).

        Parameters
        ----------
        A, B : ndarray (3, 3), (3, 2)
        x_ref, state_set, input_set : sequence of 3 floats, Box, Box
            The design reference and the MPC's sets (Delta X_D (44b), Delta U_D (44a)).
        inner, tracked, tuning, settings
            As in :meth:`from_system`.
        """
        return cls(
            inner,
            DisturbanceObserver.from_linear(A, B, tuning),
            SteadyStateTarget.from_linear(A, B, x_ref, state_set, input_set, tracked, settings),
        )

    def reset(self) -> None:
        """Reset the inner controller, the observer, the target and the history."""
        self.inner.reset()
        self.observer.reset()
        self.target_solver.reset()
        self._du_prev: np.ndarray | None = None
        self._rows: list[tuple] = []

    def solve(self, dx: np.ndarray) -> ControlResult:
        """Observer update, target, inner solve: the inner result, its status extended by ``TargetSolution.text`` when
        the target was rejected; ValueError also for a non-finite inner input.

        Parameters
        ----------
        dx : ndarray (3,)
        """
        dx = deviation_vector(dx)
        est = self.observer.update(dx, self._du_prev)
        sol: TargetSolution = self.target_solver.solve(est.disturbance)
        res = self.inner.solve(dx, target=sol.target)
        du = np.asarray(res.du, dtype=float)
        if du.shape != (2,) or not np.all(np.isfinite(du)):
            raise ValueError(f"the inner controller returned the input {res.du!r}, not a finite 2-vector")
        if not sol.accepted:
            res = res.with_fields(status=f"{res.status}; {sol.text}")
        self._du_prev = du
        t = sol.target
        flags = tuple(f in sol.flags for f in TARGET_FLAGS)
        self._rows.append((est.dx, est.d, t.dx, t.du, t.d, sol.accepted, flags, sol.residual, sol.iterations))
        return res

    @property
    def history(self) -> OffsetFreeHistory:
        """The per-step record since the last :meth:`reset` (empty arrays before any step)."""
        cols = list(zip(*self._rows)) if self._rows else [()] * 9
        widths = (3, 3, 3, 2, 3, None, len(TARGET_FLAGS), None, None)
        dtypes = (float, float, float, float, float, bool, bool, float, int)
        arrays = []
        for col, w, dt in zip(cols, widths, dtypes):
            a = np.array(col, dtype=dt)
            arrays.append(a.reshape(-1, w) if w else a.reshape(-1))
        return OffsetFreeHistory(*arrays)
