"""What every controller of :mod:`drift` shares: the result of one call, the interface, a static feedback.

Every controller works in the deviation coordinates of the transformed system
(13)-(15) and implements :class:`Controller`: ``solve(dx)`` returns a
:class:`ControlResult` with the input dU to apply, the solver status and
timing.  A failed solve is never applied silently: the controller puts its
documented fallback input in the result and marks ``success=False``;
:func:`drift.simulation.simulate` records it and counts it.

The solvers of Problems 1-3 scale their input variables to kN so that the
weights R (1e-5 per N^2) and the state weights have comparable magnitudes;
:data:`INPUT_UNIT` is that one scale.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, fields
from typing import Any, Literal, Protocol

import numpy as np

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
"""Newtons per internal input unit (kN), the scale of the input variables of every solver."""

ConstraintMode = Literal["hard", "soft"]
"""How an MPC imposes its state and terminal constraints: as the paper does (``"hard"``), or relaxed by
slack variables with an exact l1 penalty (``"soft"``, :class:`SoftPenalty`).  Input constraints are always
hard: they are the tires' friction limits."""

CONSTRAINT_MODES: tuple[str, ...] = ("hard", "soft")
"""The values of :data:`ConstraintMode`."""

SLACK_TOL = 1e-6
"""A step "ran with nonzero slack" when :attr:`ControlResult.slack` exceeds this (relative units, see there)."""


@dataclass(frozen=True)
class SoftPenalty:
    """Weights of the exact l1 penalty on the slack variables of soft state and terminal constraints.

    The soft problem adds ``state * sum(s_x) + terminal * sum(s_f)`` to the cost, where s_x >= 0 relaxes each
    row of the state box (18e)/(33e) and s_f >= 0 the terminal constraint ((18f) or the rows of X_f (33f)).
    Each slack is measured in the relative units of its constraint: a state-box row in units of its
    half-width, the ellipsoid (18f) in units of alpha (V(dx_N)/alpha <= 1 + s_f), a row of X_f in units of
    its right-hand side.  With weights above the largest multiplier (in the same units) of the hard problem
    the penalty is exact: wherever the hard problem is feasible the soft one has the same solution.

    Attributes
    ----------
    state : float
        Weight per unit slack of a state-box row (cost units), > 0 and finite.
    terminal : float
        Weight per unit slack of the terminal constraint (cost units), > 0 and finite.

    Raises
    ------
    ValueError
        A weight that is not a finite number > 0.
    """

    state: float
    terminal: float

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
            Largest absolute multiplier found for the state-box rows and for the terminal constraint, in the
            relative units of :class:`SoftPenalty` (>= 0).
        factor : float
            Safety factor > 1 (the penalty is exact for weights strictly above the multipliers).  Default: 2.
        floor : float
            Smallest multiplier assumed (cost units), > 0, so that a constraint never active on the samples
            still gets a positive weight.  Default: 1.

        Returns
        -------
        SoftPenalty

        Raises
        ------
        ValueError
            ``factor`` <= 1, ``floor`` <= 0, or a multiplier that is negative or not finite.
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
    """A steady-state target of offset-free MPC, in the controller's deviation coordinates.

    The prediction model becomes dx(k+1) = f(dx(k), du(k)) + d with the estimated constant disturbance d;
    (dx, du) is a steady state of that model, dx = f(dx, du) + d, and the MPC regulates to it: stage cost
    (dx - dx_s)'Q(dx - dx_s) + (du - du_s)'R(du - du_s), terminal penalty and constraint centred on dx_s.
    The state and input boxes stay those of the design reference.  ``Target()`` (all zeros) is the paper's
    problem.

    Attributes
    ----------
    dx : ndarray (3,)
        Target state deviation dx_s (m/s, rad/s, m/s).
    du : ndarray (2,)
        Target input deviation du_s (N).
    d : ndarray (3,)
        Additive disturbance of the prediction model per step (m/s, rad/s, m/s).

    Raises
    ------
    ValueError
        Wrong shapes or non-finite entries.
    """

    dx: np.ndarray = field(default_factory=lambda: np.zeros(3))
    du: np.ndarray = field(default_factory=lambda: np.zeros(2))
    d: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        for name, n in (("dx", 3), ("du", 2), ("d", 3)):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (n,) or not np.all(np.isfinite(v)):
                raise ValueError(f"Target.{name} must be a finite vector of {n} entries, got {getattr(self, name)!r}")
            object.__setattr__(self, name, v)

    @classmethod
    def zero(cls) -> Target:
        """``Target()`` with read-only arrays, safe to share (the paper's problem).

        Returns
        -------
        Target
        """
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
    """Outcome of one controller call.

    Attributes
    ----------
    du : ndarray (2,)
        Input deviation dU = u - u_ref (N) to apply: the optimal one, or the
        fallback input when ``success`` is False.
    success : bool
        Whether the solver returned a solution it certifies.
    status : str
        Solver status text (e.g. ``"Solve_Succeeded"``, ``"optimal"``, ``"infeasible"``).
    solve_time : float
        Wall-clock time of the solve (s).
    iterations : int
        Solver iterations (0 for a static feedback).
    fallback : str
        What was applied instead of a solution (``""`` on success).
    dx_pred, du_pred : ndarray or None
        Predicted state (N+1, 3) and input (N, 2) trajectories, if any.
    cost : float
        Optimal cost, NaN-free (``inf`` if unknown).
    solver_time : float or None
        Time spent inside the numerical solver (s), as the solver reports it
        (IPOPT's ``t_wall_total``, DAQP's or Clarabel's ``solve_time``);
        ``None`` if the solver reports none.  ``solve_time`` is the wall time
        of the whole call, modelling layer included.
    reference_fallback : bool
        True if a fast solver path failed and this result came from the
        controller's reference path instead (see :mod:`drift.control.sqp` and
        :mod:`drift.koopman.daqp_mpc`); counted by :func:`drift.simulation.simulate`.
    slack : float
        Largest slack of the returned plan's soft constraints (:data:`ConstraintMode` ``"soft"``), in the
        relative units of :class:`SoftPenalty`; 0 for hard constraints.  A step with ``slack`` above
        :data:`SLACK_TOL` is counted by :func:`drift.simulation.simulate` (``slack_steps``).
    """

    du: np.ndarray
    success: bool
    status: str
    solve_time: float
    iterations: int = 0
    fallback: str = ""
    dx_pred: np.ndarray | None = None
    du_pred: np.ndarray | None = None
    cost: float = float("inf")
    solver_time: float | None = None
    reference_fallback: bool = False
    slack: float = 0.0

    def with_fields(self, **changes: Any) -> ControlResult:
        """This result with the fields ``changes`` replaced, as :func:`dataclasses.replace` but without reading
        the other fields: a result whose plan and cost are computed when first read (the DAQP Koopman-MPC's)
        keeps them pending in the copy.

        Parameters
        ----------
        **changes
            Field name -> new value.

        Returns
        -------
        ControlResult
            A new result of the same class.

        Raises
        ------
        TypeError
            A name is not a field of ControlResult.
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
        """The result of a failed solve: ``du`` is the documented fallback input named ``fallback``.

        Parameters
        ----------
        du : ndarray (2,)
            The fallback input deviation (N).
        fallback : str
            Its name (e.g. ``"shifted_plan"``, ``"lqr_saturated"``).
        status : str
            Why the solve failed (the solver's status).
        solve_time : float
            Wall time of the call (s).
        iterations : int
            Solver iterations spent.
        solver_time : float, optional
            Time the solver reports for itself (s).

        Returns
        -------
        ControlResult
            With ``success=False``.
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
    """What :func:`drift.simulation.simulate` needs of a controller (deviation coordinates).

    A controller may also have ``initialize(dx0)``, which :func:`~drift.simulation.simulate` calls once
    after :meth:`reset` with the initial deviation, before the first sample (e.g.
    :meth:`drift.control.rti.RTINMPC.initialize`).
    """

    def solve(self, dx: np.ndarray) -> ControlResult:
        """Input for the measured state deviation.

        Parameters
        ----------
        dx : ndarray (3,)
            Measured deviation x - x_ref (m/s, rad/s, m/s).

        Returns
        -------
        ControlResult
        """
        ...

    def reset(self) -> None:
        """Forget warm starts and stored plans before a new run."""
        ...


class LinearFeedback:
    """Unconstrained linear state feedback dU = K dx (the LQR of Fig. 18).

    Never fails; ``solve_time`` is measured like any other controller's.

    Parameters
    ----------
    K : ndarray (2, 3)
        Gain in the paper's sign, dU = K dx (N s/m, N s/rad, N s/m).

    Raises
    ------
    ValueError
        ``K`` is not 2 x 3 or not finite.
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
        """dU = K dx.

        Parameters
        ----------
        dx : ndarray (3,)
            Measured deviation (m/s, rad/s, m/s).

        Returns
        -------
        ControlResult
            Always ``success=True``, status ``"feedback"``.
        """
        t0 = time.perf_counter()
        du = self.K @ np.asarray(dx, dtype=float)
        return ControlResult(du=du, success=True, status="feedback", solve_time=time.perf_counter() - t0)


class ZeroController:
    """dU = 0: the reference input held open loop (the drift equilibrium is unstable)."""

    def reset(self) -> None:
        """Nothing to reset."""

    def solve(self, dx: np.ndarray) -> ControlResult:
        """dU = 0.

        Parameters
        ----------
        dx : ndarray (3,)
            Measured deviation (m/s, rad/s, m/s); not used.

        Returns
        -------
        ControlResult
            Always ``success=True``, status ``"open loop"``.
        """
        return ControlResult(du=np.zeros(2), success=True, status="open loop", solve_time=0.0)
