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

import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np

__all__ = ["INPUT_UNIT", "ControlResult", "Controller", "LinearFeedback", "ZeroController"]

INPUT_UNIT = 1e3
"""Newtons per internal input unit (kN), the scale of the input variables of every solver."""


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


class Controller(Protocol):
    """What :func:`drift.simulation.simulate` needs of a controller (deviation coordinates)."""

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
