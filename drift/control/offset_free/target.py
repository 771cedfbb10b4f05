"""The steady-state target of offset-free MPC: 5 equations in (dx_s, du_s), solved by Newton's method.

Given the estimated disturbance d, the target solves

    dx_s = f(dx_s, du_s) + d                       (3 equations: a steady state of the prediction model),
    h(x_ref + dx_s) = h(x_ref)                    (2 equations: the tracked outputs at their reference),

for the 3 + 2 unknowns, with f the prediction model (the NMPC's nonlinear (15) or the Koopman-MPC's linear
(26)) and h the tracked outputs (:func:`~drift.control.offset_free.outputs.tracked_outputs`).  The Newton
iteration (CasADi's exact Jacobian, backtracking on the row-scaled residual) starts from the previous
target.  A target that does not converge, leaves Delta X or Delta U, or leaves the designer's
:class:`~drift.control.offset_free.margin.TargetMargin` is not used: the previous target is kept and the
result is flagged.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ...vehicle.constraints import Box
from ..base import INPUT_UNIT, Target
from ..codegen import compile_function
from ..validation import finite_tuple, require_matrix
from ._step import require_step
from .margin import TargetMargin
from .outputs import DRIFT_TRACKED, require_tracked, tracked_outputs

__all__ = ["TARGET_FLAGS", "TargetSettings", "TargetSolution", "SteadyStateTarget"]

TARGET_FLAGS: tuple[str, ...] = ("not_converged", "outside_state_set", "outside_input_set", "outside_margin")
"""Why a new target was rejected (the previous one kept): Newton did not converge, dx_s is outside Delta X,
du_s is outside Delta U, or the target is outside the :class:`TargetMargin`."""


@dataclass(frozen=True)
class TargetSettings:
    """Settings of the steady-state target solver.

    Attributes
    ----------
    tol : float
        Largest accepted |residual| of the 5 equations, each in its own unit (m/s, rad/s, m/s per sample
        for the steady state; rad or the state's unit for the outputs), > 0.  Default 1e-10.
    max_iter : int
        Newton iterations at most, >= 1.  Default 30.
    margin : TargetMargin or None
        Targets allowed only inside this box; None (default): anywhere in Delta X x Delta U.
    """

    tol: float = 1e-10
    max_iter: int = 30
    margin: TargetMargin | None = None

    def __post_init__(self) -> None:
        tol = self.tol
        if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not (math.isfinite(tol) and tol > 0):
            raise ValueError(f"TargetSettings.tol must be a finite number > 0, got {tol!r}")
        if isinstance(self.max_iter, bool) or not isinstance(self.max_iter, (int, np.integer)) or self.max_iter < 1:
            raise ValueError(f"TargetSettings.max_iter must be an integer >= 1, got {self.max_iter!r}")
        if self.margin is not None and not isinstance(self.margin, TargetMargin):
            raise ValueError(f"TargetSettings.margin must be a TargetMargin or None, got {self.margin!r}")


@dataclass(frozen=True)
class TargetSolution:
    """Outcome of one target computation.

    Attributes
    ----------
    target : Target
        The target to regulate to: the new one if accepted, else the previous one, unchanged (its own d).
    candidate_dx : ndarray (3,)
        dx_s where Newton stopped (m/s, rad/s, m/s).
    candidate_du : ndarray (2,)
        du_s where Newton stopped (N).
    d : ndarray (3,)
        The disturbance the target was computed for (m/s, rad/s, m/s per sample).
    converged : bool
        max |residual| <= ``tol`` within ``max_iter`` iterations.
    residual : float
        max |residual| of the 5 equations at the candidate (their units; ``inf`` if not finite).
    iterations : int
        Newton iterations spent.
    flags : tuple of str
        Reasons of :data:`TARGET_FLAGS` for rejecting the candidate; empty if accepted.
    """

    target: Target
    candidate_dx: np.ndarray
    candidate_du: np.ndarray
    d: np.ndarray
    converged: bool
    residual: float
    iterations: int
    flags: tuple[str, ...]

    @property
    def accepted(self) -> bool:
        """Whether the candidate became the target."""
        return not self.flags

    @property
    def text(self) -> str:
        """What happened, in words (for status texts; the candidate itself is in ``candidate_dx``, ``candidate_du``
        and :attr:`OffsetFreeMPC.history <drift.control.offset_free.OffsetFreeMPC.history>`)."""
        if self.accepted:
            return f"target accepted (residual {self.residual:.1e}, {self.iterations} iterations)"
        return f"target kept: {', '.join(self.flags)}"


def _well_conditioned(J: np.ndarray, limit: float) -> bool:
    """Whether the 2-norm condition number of the finite square matrix J is below ``limit``.

    The value of ``np.linalg.cond(J) < limit`` (the ratio of the extreme singular values, infinite for a
    singular J), without its overhead of error states and NaN masks.
    """
    s = np.linalg.svd(J, compute_uv=False)
    smin = float(s[-1])
    return smin > 0.0 and float(s[0]) / smin < limit


class SteadyStateTarget:
    """Newton solver of the steady-state target for a prediction model f and tracked outputs h.

    The unknowns are scaled as z = [dx_s; du_s / 1000] (m/s, rad/s, m/s, kN).  At construction the Jacobian
    of the 5 equations at the reference (z = 0, d = 0) must be nonsingular: otherwise the chosen outputs
    cannot be held by the two inputs near the reference.

    The vehicle model is not smooth everywhere: the front force saturates at mu F_zf (the inverse tire
    (5a) holds the peak slip beyond it) and the ``"clip"`` reading of (4c) has a corner.  A target across
    such a corner can stall Newton's line search; that target is flagged ``not_converged`` and the previous
    one kept.  (Around an LQR on the plant with mu + 0.05 this happens while d^ is still settling: those
    targets ask for F_yf beyond the nominal friction limit, outside Delta U anyway.)

    Parameters
    ----------
    step : casadi.Function
        f(dx[3], du[2]) -> dx+[3], the prediction model without disturbance in deviation coordinates
        (e.g. :attr:`TransformedSystem.casadi_step`).
    x_ref : sequence of 3 floats
        The design reference [v_y, gamma, v_x] (m/s, rad/s, m/s); the outputs are held at h(x_ref).
    state_set : Box
        Delta X (17b), the box a target state must lie in.
    input_set : Box
        Delta U (17a), the box a target input must lie in.
    tracked : sequence of 2 str
        Tracked outputs; :data:`~drift.control.offset_free.outputs.DRIFT_TRACKED` by default.
    settings : TargetSettings, optional
        Tolerance, iterations, margin; ``TargetSettings()`` by default.

    Raises
    ------
    ValueError
        Bad ``tracked``, ``x_ref``, sets of the wrong dimension, a ``step`` without the signature
        (3, 2) -> 3, or a singular target problem at the reference.
    """

    def __init__(
        self,
        step: ca.Function,
        x_ref: Sequence[float],
        state_set: Box,
        input_set: Box,
        tracked: Sequence[str] = DRIFT_TRACKED,
        settings: TargetSettings | None = None,
    ) -> None:
        self.tracked = require_tracked(tracked)
        self.x_ref = np.asarray(finite_tuple(x_ref, 3, "reference state x_ref"))
        if state_set.dim != 3 or input_set.dim != 2:
            raise ValueError(f"state_set and input_set must be 3- and 2-dimensional, got {state_set}, {input_set}")
        step = require_step(step)
        self.state_set, self.input_set = state_set, input_set
        self.settings = TargetSettings() if settings is None else settings
        z, d = ca.SX.sym("z", 5), ca.SX.sym("d", 3)
        dx, du = z[:3], z[3:] * INPUT_UNIT
        x = ca.DM(self.x_ref) + dx
        h_ref = ca.DM(tracked_outputs(self.x_ref, self.tracked))
        r = ca.vertcat(step(dx, du) + d - dx, tracked_outputs(x, self.tracked) - h_ref)
        residual = ca.Function("target_residual", [z, d], [r, ca.densify(ca.jacobian(r, z))])
        self._jacobian_shape = residual.size_out(1)
        self._residual = compile_function(residual).numeric  # compiled C: called several times per step
        J0 = self._evaluate(np.zeros(5), np.zeros(3))[1]
        if not np.linalg.cond(J0) < 1e12:
            raise ValueError(
                f"the steady-state target for tracked outputs {self.tracked} is singular at the reference "
                f"(condition number {np.linalg.cond(J0):.3g}): these outputs cannot be held by the 2 inputs"
            )
        self.reset()

    @classmethod
    def from_system(
        cls,
        system,
        tracked: Sequence[str] = DRIFT_TRACKED,
        settings: TargetSettings | None = None,
        step: ca.Function | None = None,
    ) -> SteadyStateTarget:
        """The target solver of the NMPC: f = ``system.casadi_step`` (15) or ``step``, Delta X, Delta U (17).

        Parameters
        ----------
        system : TransformedSystem
            The NMPC's design reference and sets.
        tracked : sequence of 2 str
            Tracked outputs.
        settings : TargetSettings, optional
            Tolerance, iterations, margin; ``TargetSettings()`` by default.
        step : casadi.Function, optional
            The map the MPC predicts with, e.g. :meth:`~drift.control.nmpc.NMPC.prediction_step` (the
            smoothed rear clip); ``system.casadi_step`` by default.

        Returns
        -------
        SteadyStateTarget
        """
        step = system.casadi_step if step is None else step
        return cls(step, system.x_ref, system.state_set, system.input_set, tracked, settings)

    @classmethod
    def from_linear(
        cls,
        A: np.ndarray,
        B: np.ndarray,
        x_ref: Sequence[float],
        state_set: Box,
        input_set: Box,
        tracked: Sequence[str] = DRIFT_TRACKED,
        settings: TargetSettings | None = None,
    ) -> SteadyStateTarget:
        """The target solver of a linear prediction model f = A dx + B du, e.g. the DMDc model (26).

        Parameters
        ----------
        A : ndarray (3, 3)
            State matrix.
        B : ndarray (3, 2)
            Input matrix (per N).
        x_ref : sequence of 3 floats
            The design reference (m/s, rad/s, m/s).
        state_set : Box
            Delta X (e.g. Delta X_D (44b)).
        input_set : Box
            Delta U (e.g. Delta U_D (44a)).
        tracked : sequence of 2 str
            Tracked outputs.
        settings : TargetSettings, optional
            Tolerance, iterations, margin; ``TargetSettings()`` by default.

        Returns
        -------
        SteadyStateTarget
        """
        A, B = require_matrix("A", A, (3, 3)), require_matrix("B", B, (3, 2))
        dx, du = ca.SX.sym("dx", 3), ca.SX.sym("du", 2)
        f = ca.Function("linear_step", [dx, du], [ca.mtimes(ca.DM(A), dx) + ca.mtimes(ca.DM(B), du)])
        return cls(f, x_ref, state_set, input_set, tracked, settings)

    def reset(self) -> None:
        """Back to the paper's problem: previous target ``Target()``, warm start at the reference."""
        self._previous = Target()

    @property
    def previous(self) -> Target:
        """The target in use (the last accepted one, ``Target()`` after :meth:`reset`)."""
        return self._previous

    def residuals(self, dx: np.ndarray, du: np.ndarray, d: np.ndarray) -> np.ndarray:
        """The 5 residuals [f(dx, du) + d - dx; h(x_ref + dx) - h(x_ref)] at a candidate target.

        Parameters
        ----------
        dx : ndarray (3,)
            Target state deviation (m/s, rad/s, m/s).
        du : ndarray (2,)
            Target input deviation (N).
        d : ndarray (3,)
            Disturbance (m/s, rad/s, m/s per sample).

        Returns
        -------
        ndarray (5,)
            Residuals in the units of the equations.
        """
        z = np.r_[np.asarray(dx, float), np.asarray(du, float) / INPUT_UNIT]
        return self._evaluate(z, np.asarray(d, float))[0]

    def _evaluate(self, z: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r, J = self._residual(z, d)  # reused buffers: copied
        return r.copy(), J.reshape(self._jacobian_shape, order="F").copy()

    def _newton(self, z: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, float, int]:
        """Damped Newton from ``z``: (z, max |residual|, iterations); stops where a step cannot reduce the residual."""
        r, J = self._evaluate(z, d)
        it = 0
        while it < self.settings.max_iter and np.isfinite(r).all() and np.abs(r).max() > self.settings.tol:
            if not np.isfinite(J).all() or not _well_conditioned(J, 1e14):
                break
            step = -np.linalg.solve(J, r)
            scale = 1.0 / np.max(np.abs(J), axis=1)  # row equilibration of the merit function (not of the step)
            merit, t = np.linalg.norm(scale * r), 1.0
            while True:
                r_new, J_new = self._evaluate(z + t * step, d)
                if np.isfinite(r_new).all() and np.linalg.norm(scale * r_new) <= (1 - 1e-4 * t) * merit:
                    break
                t /= 2
                if t < 1e-4:
                    return z, float(np.max(np.abs(r))), it + 1
            z, r, J, it = z + t * step, r_new, J_new, it + 1
        return z, (float(np.max(np.abs(r))) if np.all(np.isfinite(r)) else math.inf), it

    def solve(self, d: np.ndarray) -> TargetSolution:
        """The target for disturbance ``d``, warm-started from the previous target.

        Parameters
        ----------
        d : ndarray (3,)
            Additive disturbance of the prediction model, B_d d^ of the observer (m/s, rad/s, m/s per sample).

        Returns
        -------
        TargetSolution
            Its ``target`` is the new target if accepted (and becomes the previous one), else the previous
            target unchanged, with the reasons in ``flags``.

        Raises
        ------
        ValueError
            ``d`` is not a finite 3-vector.
        """
        d = np.asarray(finite_tuple(d, 3, "disturbance d"))
        prev = self._previous
        z, residual, it = self._newton(np.concatenate([prev.dx, prev.du / INPUT_UNIT]), d)
        dx, du = z[:3], z[3:] * INPUT_UNIT
        converged = residual <= self.settings.tol
        margin = self.settings.margin
        checks = (
            ("not_converged", converged),
            ("outside_state_set", bool(self.state_set.contains(dx))),
            ("outside_input_set", bool(self.input_set.contains(du))),
            ("outside_margin", margin is None or margin.contains(dx, du)),
        )
        flags = tuple(name for name, ok in checks if not ok)
        if not flags:
            self._previous = Target(dx, du, d)
        return TargetSolution(self._previous, dx, du, d, converged, residual, it, flags)
