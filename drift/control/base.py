"""What every controller shares: the result of a call, the interface, static feedbacks, the soft penalty, the target.

Controllers work in the deviations of (13)-(15): dx = x - x_ref [v_y, gamma, v_x] (m/s, rad/s, m/s) and
dU = u - u_ref [F_yf, F_xr] (N). A failed solve returns the controller's documented fallback input with
``success=False``. Invalid arguments raise ValueError naming them.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, fields
from typing import Any, Literal, Protocol

import numpy as np

from ..reprs import short_repr

__all__ = [
    "INPUT_UNIT",
    "CONSTRAINT_MODES",
    "ConstraintMode",
    "SLACK_TOL",
    "ControlResult",
    "Controller",
    "LinearFeedback",
    "SoftPenalty",
    "Target",
    "ZeroController",
]

INPUT_UNIT = 1e3
"""Newtons per internal input unit (kN), the input scale of every solver: R and Q then have like sizes."""

ConstraintMode = Literal["hard", "soft"]
"""State and terminal constraints as the paper imposes them (``"hard"``) or relaxed by slacks with an exact l1
penalty (``"soft"``, :class:`SoftPenalty`); input constraints, the tires' limits, are always hard."""

CONSTRAINT_MODES: tuple[str, ...] = ("hard", "soft")
"""The values of :data:`ConstraintMode`."""

SLACK_TOL = 1e-6
"""A step "ran with nonzero slack" when :attr:`ControlResult.slack` exceeds this (relative units, see there)."""


@dataclass(frozen=True)
class SoftPenalty:
    """Weights of the exact l1 penalty ``state * sum(s_x) + terminal * sum(s_f)`` of soft constraints, finite and > 0.

    s_x >= 0 relaxes a row of the state box (18e)/(33e) in units of its half-width; s_f >= 0 the terminal constraint
    in units of alpha ((18f): V(dx_N) / alpha <= 1 + s_f) or of each right-hand side (X_f (33f)). Weights above the
    hard problem's largest multipliers make the penalty exact (docs/control.md)."""

    state: float
    """Weight per unit slack of a state-box row (cost units)."""
    terminal: float
    """Weight per unit slack of the terminal constraint (cost units)."""

    def __post_init__(self) -> None:
        for name in ("state", "terminal"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) or not (math.isfinite(v) and v > 0):
                raise ValueError(f"SoftPenalty.{name} must be a finite number > 0, got {v!r}")
            object.__setattr__(self, name, float(v))

    @classmethod
    def from_multipliers(cls, state: float, terminal: float, factor: float = 2.0, floor: float = 1.0) -> SoftPenalty:
        """Exact-penalty weights ``factor * max(multiplier, floor)`` from the hard problem's largest multipliers.

        Parameters
        ----------
        state, terminal : float
            Largest absolute multipliers of the state-box rows and of the terminal constraint (relative units), >= 0.
        factor, floor : float
            Safety factor > 1 (exactness needs weights strictly above the multipliers) and the smallest multiplier
            assumed (cost units), > 0, so that a constraint never active still gets a weight. Defaults: 2 and 1.
        """
        if not (math.isfinite(factor) and factor > 1):
            raise ValueError(f"factor must be a finite number > 1, got {factor!r}")
        if not (math.isfinite(floor) and floor > 0):
            raise ValueError(f"floor must be a finite number > 0, got {floor!r}")
        for name, v in (("state", state), ("terminal", terminal)):
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"the largest {name} multiplier must be finite and >= 0, got {v!r}")
        return cls(factor * max(float(state), floor), factor * max(float(terminal), floor))


@dataclass(frozen=True)
class Target:
    """Steady-state target of offset-free MPC, (dx_s, du_s) with dx_s = f(dx_s, du_s) + d; ``Target()`` is the paper's.

    The stage cost, terminal penalty and terminal constraint are centred on it; the boxes stay the reference's."""

    dx: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """Target state deviation dx_s (3,)."""
    du: np.ndarray = field(default_factory=lambda: np.zeros(2))
    """Target input deviation du_s (2,) (N)."""
    d: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """Additive disturbance d (3,) of the prediction model per step."""

    def __post_init__(self) -> None:
        for name, n in (("dx", 3), ("du", 2), ("d", 3)):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (n,) or not np.all(np.isfinite(v)):
                raise ValueError(f"Target.{name} must be a finite vector of {n} entries, got {getattr(self, name)!r}")
            object.__setattr__(self, name, v)

    @classmethod
    def zero(cls) -> Target:
        """``Target()`` with read-only arrays, safe to share."""
        t = cls()
        for v in (t.dx, t.du, t.d):
            v.setflags(write=False)
        return t

    @property
    def vector(self) -> np.ndarray:
        """[dx_s; du_s; d] (8,), the parameter vector of the solvers."""
        return np.concatenate([self.dx, self.du, self.d])

    @property
    def is_zero(self) -> bool:
        """True for the paper's problem (no target shift, no disturbance)."""
        return not (np.any(self.dx) or np.any(self.du) or np.any(self.d))


@dataclass(frozen=True)
class ControlResult:
    """Outcome of one controller call."""

    __repr__ = short_repr

    du: np.ndarray
    """Input deviation (2,) (N) to apply: the optimal one, or the fallback when ``success`` is False."""
    success: bool
    """Whether the solver returned a solution it certifies."""
    status: str
    """The solver's status text, e.g. ``"Solve_Succeeded"``, ``"optimal"``, ``"infeasible"``."""
    solve_time: float
    """Wall-clock time of the whole call, modelling layer included (s)."""
    iterations: int = 0
    """Solver iterations (0 for a static feedback)."""
    fallback: str = ""
    """Name of the input applied instead of a solution (``""`` on success)."""
    dx_pred: np.ndarray | None = None
    """Predicted states (N+1, 3), if any."""
    du_pred: np.ndarray | None = None
    """Predicted inputs (N, 2), if any."""
    cost: float = float("inf")
    """Optimal cost (``inf`` if unknown)."""
    solver_time: float | None = None
    """Time inside the numerical solver as it reports it (s), e.g. IPOPT's ``t_wall_total``; or None."""
    reference_fallback: bool = False
    """True if a fast path failed and the controller's reference path made this result."""
    slack: float = 0.0
    """Largest slack of the plan's soft constraints (units of :class:`SoftPenalty`); 0 with hard ones."""
    capped: bool = False
    """True if the solver stopped at a work cap (iterations, backtracks, time) and answered with its best iterate
    (``success`` stays True: the input is a plan it did not certify as optimal)."""

    def with_fields(self, **changes: Any) -> ControlResult:
        """This result with the fields ``changes`` replaced, like :func:`dataclasses.replace` (TypeError for others);
        the other fields are not read, so a plan computed when first read (the DAQP Koopman-MPC's) stays pending.

        Parameters
        ----------
        **changes
        """
        unknown = set(changes) - _RESULT_FIELDS
        if unknown:
            raise TypeError(f"not fields of ControlResult: {sorted(unknown)}")
        for name in changes:  # a pending field that is replaced is computed first, so that it stays replaced
            if name not in self.__dict__:
                getattr(self, name)
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        new.__dict__.update(changes)
        return new

    @classmethod
    def failed(
        cls,
        du: np.ndarray,
        fallback: str,
        status: str,
        solve_time: float,
        iterations: int = 0,
        solver_time: float | None = None,
    ) -> ControlResult:
        """The result of a failed solve (``success=False``): ``du`` is the fallback input named ``fallback``.

        Parameters
        ----------
        du, fallback, status, solve_time, iterations, solver_time
            The fields of these names.
        """
        return cls(
            du=du,
            success=False,
            status=status,
            solve_time=solve_time,
            iterations=iterations,
            fallback=fallback,
            solver_time=solver_time,
        )


_RESULT_FIELDS = frozenset(f.name for f in fields(ControlResult))


class Controller(Protocol):
    """What :func:`drift.simulation.simulate` needs of a controller; an optional ``initialize(dx0)`` is called once
    after :meth:`reset` (e.g. :meth:`drift.realtime.rti.RTINMPC.initialize`)."""

    def solve(self, dx: np.ndarray) -> ControlResult:
        """Input for the measured state deviation x - x_ref.

        Parameters
        ----------
        dx : ndarray (3,)
        """
        ...

    def reset(self) -> None:
        """Forget warm starts and stored plans before a new run."""
        ...


class LinearFeedback:
    """Unconstrained linear state feedback dU = K dx (the LQR of Fig. 18); never fails.

    Parameters
    ----------
    K : ndarray (2, 3)
        Gain in the paper's sign (N s/m, N s/rad, N s/m), finite.
    """

    def __init__(self, K: np.ndarray) -> None:
        self.K = np.asarray(K, dtype=float)
        if self.K.shape != (2, 3):
            raise ValueError(f"feedback gain K must be 2x3, got shape {self.K.shape}")
        if not np.all(np.isfinite(self.K)):
            raise ValueError(f"feedback gain K must be finite, got {self.K}")

    def reset(self) -> None:
        """Nothing to reset."""

    def solve(self, dx: np.ndarray) -> ControlResult:
        """dU = K dx, status ``"feedback"``.

        Parameters
        ----------
        dx : ndarray (3,)
        """
        t0 = time.perf_counter()
        du = self.K @ np.asarray(dx, dtype=float)
        return ControlResult(du=du, success=True, status="feedback", solve_time=time.perf_counter() - t0)


class ZeroController:
    """dU = 0: the reference input held open loop (the drift equilibrium is unstable)."""

    def reset(self) -> None:
        """Nothing to reset."""

    def solve(self, dx: np.ndarray) -> ControlResult:
        """dU = 0, status ``"open loop"``.

        Parameters
        ----------
        dx : ndarray (3,)
        """
        return ControlResult(du=np.zeros(2), success=True, status="open loop", solve_time=0.0)
