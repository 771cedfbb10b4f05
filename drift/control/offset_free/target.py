"""The steady-state target of offset-free MPC: 5 equations in (dx_s, du_s), solved by Newton's method::

    dx_s = f(dx_s, du_s) + d         (a steady state of the prediction model, 3 equations)
    h(x_ref + dx_s) = h(x_ref)       (the tracked outputs at their reference, 2 equations)

with f the NMPC's (15) or the Koopman-MPC's (26) and h :func:`~drift.control.offset_free.outputs.tracked_outputs`.
Newton's method (exact Jacobian, backtracking on the row-scaled residual) starts from the previous target; a target
that does not converge or leaves Delta X, Delta U or the :class:`~drift.control.offset_free.margin.TargetMargin` is
flagged and the previous one kept. Units: m/s, rad/s, m/s and N, d per sample; bad arguments raise ValueError.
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
"""Why a new target is rejected: no convergence, dx_s outside Delta X, du_s outside Delta U, outside the margin."""


@dataclass(frozen=True)
class TargetSettings:
    """Settings of the steady-state target solver."""

    tol: float = 1e-10
    """Largest accepted |residual| of the 5 equations, each in its own unit, > 0. Default: 1e-10."""
    max_iter: int = 30
    """Newton iterations at most, >= 1. Default: 30."""
    margin: TargetMargin | None = None
    """Targets allowed only inside this box; None: anywhere in Delta X x Delta U. Default: None."""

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
    """Outcome of one target computation."""

    target: Target
    """The target to regulate to: the new one if accepted, else the previous one unchanged."""
    candidate_dx: np.ndarray
    """dx_s (3,) where Newton stopped."""
    candidate_du: np.ndarray
    """du_s (2,) where Newton stopped."""
    d: np.ndarray
    """The disturbance the target was computed for."""
    converged: bool
    """max |residual| <= ``tol`` within ``max_iter`` iterations."""
    residual: float
    """max |residual| of the 5 equations at the candidate (``inf`` if not finite)."""
    iterations: int
    """Newton iterations spent."""
    flags: tuple[str, ...]
    """Reasons of :data:`TARGET_FLAGS` for rejecting the candidate; empty if accepted."""

    @property
    def accepted(self) -> bool:
        """Whether the candidate became the target."""
        return not self.flags

    @property
    def text(self) -> str:
        """What happened, in words, for status texts."""
        if self.accepted:
            return f"target accepted (residual {self.residual:.1e}, {self.iterations} iterations)"
        return f"target kept: {', '.join(self.flags)}"


def _well_conditioned(J: np.ndarray, limit: float) -> bool:
    """``np.linalg.cond(J) < limit`` (infinite for a singular J) without its overhead."""
    s = np.linalg.svd(J, compute_uv=False)
    smin = float(s[-1])
    return smin > 0.0 and float(s[0]) / smin < limit


class SteadyStateTarget:
    """Newton solver of the steady-state target for a prediction model f and tracked outputs h; the Jacobian at the
    reference must be nonsingular (ValueError), else the outputs cannot be held by the two inputs near it.

    Parameters
    ----------
    step : casadi.Function
        f(dx[3], du[2]) -> dx+[3], the model without disturbance (e.g. ``TransformedSystem.casadi_step``).
    x_ref : sequence of 3 floats
        The design reference [v_y, gamma, v_x]; the outputs are held at h(x_ref).
    state_set, input_set : Box
        Delta X (17b) and Delta U (17a), where a target must lie.
    tracked : sequence of 2 str, default :data:`~drift.control.offset_free.outputs.DRIFT_TRACKED`
    settings : TargetSettings, default TargetSettings()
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
        """The target solver of the NMPC on ``system``'s reference and sets (17).

        Parameters
        ----------
        system : TransformedSystem
        tracked, settings
            As in :class:`SteadyStateTarget`.
        step : casadi.Function, optional
            The map the MPC predicts with (:meth:`~drift.control.nmpc.NMPC.prediction_step`). Default: the system's.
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
        A, B : ndarray (3, 3), (3, 2)
        x_ref, state_set, input_set, tracked, settings
            As in :class:`SteadyStateTarget` (e.g. the sets Delta X_D (44b), Delta U_D (44a)).
        """
        A, B = require_matrix("A", A, (3, 3)), require_matrix("B", B, (3, 2))
        dx, du = ca.SX.sym("dx", 3), ca.SX.sym("du", 2)
        f = ca.Function("linear_step", [dx, du], [ca.mtimes(ca.DM(A), dx) + ca.mtimes(ca.DM(B), du)])
        return cls(f, x_ref, state_set, input_set, tracked, settings)

    def reset(self) -> None:
        """Back to the paper's problem: previous target ``Target()``."""
        self._previous = Target()

    @property
    def previous(self) -> Target:
        """The target in use (the last accepted one, ``Target()`` after :meth:`reset`)."""
        return self._previous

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
        """The target for the disturbance ``d`` (B_d d^ of the observer), warm-started from the previous target; an
        accepted target becomes the previous one, a rejected one leaves it, with the reasons in ``flags``.

        Parameters
        ----------
        d : ndarray (3,)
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
