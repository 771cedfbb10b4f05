"""Offset-free MPC: an MPC regulating to a steady-state target that a disturbance observer keeps current.

:class:`OffsetFreeMPC` wraps any controller whose ``solve`` accepts a
:class:`~drift.control.base.Target` (the NMPC of Problem 1, the Koopman-MPC of Problems 2 and 3, or a
static feedback around the target).  Each step:

1. the observer takes the measured dx(k) and the input commanded at k - 1 and returns d^(k);
2. the target solver computes (dx_s, du_s) for d^(k) (or keeps the previous target, flagged);
3. the inner controller solves with the measured dx(k) and ``Target(dx_s, du_s, d)``.

If the closed loop settles, the observer's innovation vanishes, so the prediction model with d^ reproduces
the plant at the settled point, which is then a steady state of the model with d^ at which the inner
controller applies du_s: the tracked outputs equal their reference values (Pannocchia & Rawlings 2003;
Maeder, Borrelli & Morari 2009).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import casadi as ca
import numpy as np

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
        dx : ndarray (3,)
            Measured deviation x - x_ref (m/s, rad/s, m/s).
        target : Target, optional
            Steady-state target and disturbance of the prediction model; ``None``: the paper's problem.

        Returns
        -------
        ControlResult
        """
        ...

    def reset(self) -> None:
        """Forget warm starts and stored plans before a new run."""
        ...


@dataclass(frozen=True)
class OffsetFreeHistory:
    """Per-step record of an :class:`OffsetFreeMPC` run (one row per ``solve`` since the last ``reset``).

    Attributes
    ----------
    dx_hat : ndarray (n, 3)
        Estimated state deviations (m/s, rad/s, m/s).
    d_hat : ndarray (n, 3)
        Estimated disturbances d^ (m/s, rad/s, m/s per sample).
    target_dx : ndarray (n, 3)
        Target state deviation in use dx_s (m/s, rad/s, m/s).
    target_du : ndarray (n, 2)
        Target input deviation in use du_s (N).
    target_d : ndarray (n, 3)
        Disturbance of the target in use (equal to B_d d^ where the target was accepted).
    accepted : ndarray (n,) of bool
        Whether the step's new target was accepted.
    flags : ndarray (n, len(TARGET_FLAGS)) of bool
        Which reasons of :data:`~drift.control.offset_free.target.TARGET_FLAGS` rejected it.
    residual : ndarray (n,)
        Newton's final max |residual| (units of the target equations).
    iterations : ndarray (n,) of int
        Newton iterations.
    """

    dx_hat: np.ndarray
    d_hat: np.ndarray
    target_dx: np.ndarray
    target_du: np.ndarray
    target_d: np.ndarray
    accepted: np.ndarray
    flags: np.ndarray
    residual: np.ndarray
    iterations: np.ndarray

    @property
    def flagged_steps(self) -> int:
        """Number of steps whose new target was rejected."""
        return int(np.sum(~self.accepted))


class OffsetFreeMPC:
    """Offset-free MPC: disturbance observer + steady-state target + an inner MPC (the Controller protocol).

    Parameters
    ----------
    inner : TargetController
        Controller with ``solve(dx, target=None)`` and ``reset()`` (NMPC, Koopman-MPC, feedback).
    observer : DisturbanceObserver
        Estimates d from the measured state and the commanded input; must measure the full state (C = I).
    target_solver : SteadyStateTarget
        Computes (dx_s, du_s) for the estimate; its ``tracked`` are the outputs held without offset.

    Raises
    ------
    ValueError
        An observer that does not measure the full state (its C is not the identity).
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

        Pass the NMPC's own prediction map as ``step`` (``step=nmpc.prediction_step()``, the smoothed rear
        clip by default) so that the observer and the target use exactly the model the NMPC predicts with.

        Parameters
        ----------
        system : TransformedSystem
            The NMPC's prediction model, design reference and sets Delta X, Delta U (17).
        inner : TargetController
            The NMPC (or any controller accepting a target) built on ``system``.
        tracked : sequence of 2 str
            Outputs held without offset; :data:`~drift.control.offset_free.outputs.DRIFT_TRACKED` by default.
        tuning : ObserverTuning, optional
            Noise levels of the observer gain; ``ObserverTuning()`` by default.
        settings : TargetSettings, optional
            Target solver settings (tolerance, iterations, margin); ``TargetSettings()`` by default.
        step : casadi.Function, optional
            The map f(dx[3], du[2]) -> dx+[3] the inner MPC predicts with; by default the system's own
            (``system.step`` for the observer, ``system.casadi_step`` for the target).

        Returns
        -------
        OffsetFreeMPC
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
        A : ndarray (3, 3)
            State matrix (A_D).
        B : ndarray (3, 2)
            Input matrix (B_D, per N).
        x_ref : sequence of 3 floats
            The design reference (m/s, rad/s, m/s), where the tracked outputs are held.
        state_set : Box
            Delta X of the MPC (Delta X_D (44b)).
        input_set : Box
            Delta U of the MPC (Delta U_D (44a)).
        inner : TargetController
            The MPC on (A, B).
        tracked : sequence of 2 str
            Outputs held without offset.
        tuning : ObserverTuning, optional
            Noise levels of the observer gain; ``ObserverTuning()`` by default.
        settings : TargetSettings, optional
            Target solver settings; ``TargetSettings()`` by default.

        Returns
        -------
        OffsetFreeMPC
        """
        return cls(
            inner,
            DisturbanceObserver.from_linear(A, B, tuning),
            SteadyStateTarget.from_linear(A, B, x_ref, state_set, input_set, tracked, settings),
        )

    def reset(self) -> None:
        """Reset the inner controller, the observer (d^ = 0, dx^ from the next measurement), the target, the history."""
        self.inner.reset()
        self.observer.reset()
        self.target_solver.reset()
        self._du_prev: np.ndarray | None = None
        self._rows: list[tuple] = []

    def solve(self, dx: np.ndarray) -> ControlResult:
        """Observer update, target, inner solve: the input for the measured state deviation.

        Parameters
        ----------
        dx : ndarray (3,)
            Measured deviation x - x_ref (m/s, rad/s, m/s).

        Returns
        -------
        ControlResult
            The inner controller's result; if the step's target was rejected, its status ends with what
            happened to the target (:attr:`TargetSolution.text`).

        Raises
        ------
        ValueError
            ``dx`` is not a finite 3-vector, or the inner controller returned a non-finite input.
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
        """The per-step record since the last :meth:`reset`, as arrays (empty arrays before any step)."""
        cols = list(zip(*self._rows)) if self._rows else [()] * 9
        widths = (3, 3, 3, 2, 3, None, len(TARGET_FLAGS), None, None)
        dtypes = (float, float, float, float, float, bool, bool, float, int)
        arrays = []
        for col, w, dt in zip(cols, widths, dtypes):
            a = np.array(col, dtype=dt)
            arrays.append(a.reshape(-1, w) if w else a.reshape(-1))
        return OffsetFreeHistory(*arrays)
