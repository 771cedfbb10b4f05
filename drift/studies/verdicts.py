"""The verdicts of closed-loop runs, each defined once: converged, diverged, constraints, terminal region.

The paper claims that the NMPC with terminal ingredients converges and stays
in Omega while the NMPC without them spins out (Section 4.1), that the
Koopman-MPC converges, the MPC without terminal ingredients cannot stabilize
the drift and the unconstrained LQR violates the input constraints (Section
4.2).  These functions turn a :class:`~drift.simulation.ClosedLoopResult` into
the numbers that decide those claims:

* ``converged``: :meth:`ClosedLoopResult.converged` (run complete and
  |dx| <= (0.05 m/s, 0.005 rad/s, 0.05 m/s) over the last 50 samples).
* ``diverged`` (:func:`diverged`): the run ended early (plant outside its
  domain), or a state left Delta X (17b), or the final deviation is larger than
  the initial one in the norm of the cost, dx'Q dx (Q of (19b), (34b)).  A run
  can be neither converged nor diverged (e.g. still approaching the reference
  at the end).
* ``constraints_respected``: the largest violation of Delta X and Delta U is at
  most ``tol`` (default 1e-6, the solvers' feasibility tolerance).
* ``entered_terminal_region_step`` / ``stays_in_terminal_region``: first step
  with dx'P dx <= alpha, and whether every later state satisfies it too.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..control.terminal import TerminalIngredients
from ..simulation import ClosedLoopResult
from ..vehicle.constraints import Box

__all__ = [
    "diverged",
    "left_state_set",
    "input_violation",
    "terminal_region_entry",
    "run_verdict",
    "run_summary",
    "disturbance_rejected",
    "threshold_verdict",
]


def left_state_set(run: ClosedLoopResult) -> bool:
    """Whether a state of ``run`` lies outside Delta X (17b) of its system.

    Parameters
    ----------
    run : ClosedLoopResult
        The closed loop.

    Returns
    -------
    bool
    """
    return bool(np.any(run.system.state_set.violation(run.dx) > 0))


def diverged(run: ClosedLoopResult, Q: np.ndarray) -> bool:
    """True if ``run`` ended early, left Delta X, or ends farther from the reference than it started (dx'Q dx).

    Parameters
    ----------
    run : ClosedLoopResult
        The closed loop.
    Q : ndarray (3, 3)
        State weight of the controller's cost, (19b) or (34b), that measures
        the distance to the reference.

    Returns
    -------
    bool
    """
    if run.terminated or left_state_set(run):
        return True
    Q = np.asarray(Q, float)
    return bool(run.dx[-1] @ Q @ run.dx[-1] > run.dx[0] @ Q @ run.dx[0])


def input_violation(run: ClosedLoopResult, input_set: Box) -> np.ndarray:
    """Largest violation (N) of each input bound over the run: [F_yf, F_xr].

    Parameters
    ----------
    run : ClosedLoopResult
        The closed loop.
    input_set : Box
        Input deviation set (N), e.g. Delta U_D of (44a).

    Returns
    -------
    ndarray (2,)
        0 where the bound is never violated.
    """
    if not len(run.du):
        return np.zeros(2)
    low = np.maximum(input_set.lb - run.du, 0.0).max(axis=0)
    high = np.maximum(run.du - input_set.ub, 0.0).max(axis=0)
    return np.maximum(low, high)


def terminal_region_entry(run: ClosedLoopResult, terminal: TerminalIngredients, alpha: float) -> dict[str, Any]:
    """When ``run`` enters Omega = {dx'P dx <= alpha} (24) and whether it stays.

    Parameters
    ----------
    run : ClosedLoopResult
        The closed loop.
    terminal : TerminalIngredients
        Its P defines Omega.
    alpha : float
        Level of Omega.

    Returns
    -------
    dict
        ``entered_terminal_region_step`` (first sample inside, None if never)
        and ``stays_in_terminal_region`` (every later sample inside).
    """
    inside = terminal.V(run.dx) <= alpha
    first = int(np.argmax(inside)) if np.any(inside) else None
    return {
        "entered_terminal_region_step": first,
        "stays_in_terminal_region": bool(first is not None and np.all(inside[first:])),
    }


def run_verdict(
    run: ClosedLoopResult, Q: np.ndarray, terminal: TerminalIngredients | None = None, alpha: float | None = None
) -> dict[str, Any]:
    """Divergence and terminal-region verdicts of a closed loop (results.json ``nmpc.*``).

    Parameters
    ----------
    run : ClosedLoopResult
        The closed loop.
    Q : ndarray (3, 3)
        State weight of (19b) used by :func:`diverged`.
    terminal : TerminalIngredients, optional
        With ``alpha``: also the terminal-region verdicts of :func:`terminal_region_entry`.
    alpha : float, optional
        Level of Omega (24).

    Returns
    -------
    dict
        ``diverged``, ``left_state_set`` and, with ``terminal`` and ``alpha``,
        ``entered_terminal_region_step`` and ``stays_in_terminal_region``.
    """
    out: dict[str, Any] = {"diverged": diverged(run, Q), "left_state_set": left_state_set(run)}
    if terminal is not None and alpha is not None:
        out.update(terminal_region_entry(run, terminal, alpha))
    return out


def run_summary(run: ClosedLoopResult, Q: np.ndarray, tol: float = 1e-6) -> dict:
    """:meth:`ClosedLoopResult.summary` plus ``diverged`` and ``constraints_respected`` (see the module text).

    Parameters
    ----------
    run : ClosedLoopResult
        The closed loop.
    Q : ndarray (3, 3)
        State weight used by :func:`diverged`.
    tol : float
        Largest constraint violation that counts as respected (SI units of the violated bound).

    Returns
    -------
    dict
    """
    out = run.summary()
    out["diverged"] = diverged(run, Q)
    out["constraints_respected"] = bool(out["max_constraint_violation"] <= tol)
    return out


def disturbance_rejected(run: Any, k_start: int) -> bool:
    """Whether a sweep run with the disturbance (47) from step ``k_start`` on settled back.

    Parameters
    ----------
    run : drift.studies.sweep.RunResult
        The judged run: it must have converged (within the tolerance of its
        :class:`~drift.studies.sweep.SuccessCriterion`) and kept the constraints.
    k_start : int
        First step of the disturbance; no solve may fail from this step on.

    Returns
    -------
    bool
    """
    return bool(run.converged and run.constraints_ok and np.all(run.step_success[k_start:]))


def threshold_verdict(
    values: Sequence[float], threshold: float, above: bool, unit: str = "", min_runs: int = 3
) -> dict[str, Any]:
    """Whether repeated measurements lie above (or below) a threshold, or the spread leaves it open.

    The verdict is given only when the interquartile range of the values lies
    wholly on one side of the threshold; otherwise it is inconclusive (also with
    fewer than ``min_runs`` values).  Used for the timing claims ("the mean solve
    time exceeds T_s"), whose values are the per-run means of repeated closed loops.

    Parameters
    ----------
    values : sequence of float
        One measurement per run (e.g. mean solve time per step of each run, ms).
    threshold : float
        The threshold (same unit).
    above : bool
        The claim: the values exceed the threshold (True) or stay below it (False).
    unit : str
        Unit shown in the text.
    min_runs : int
        Fewest runs for a verdict, >= 2.

    Returns
    -------
    dict
        ``{"holds": True | False | None, "shown": text with the median and the IQR, "median", "q1", "q3",
        "runs", "threshold"}``; ``holds`` is None (inconclusive) when the IQR contains the threshold.

    Raises
    ------
    ValueError
        No finite values, or ``min_runs`` < 2.
    """
    v = np.asarray(values, dtype=float).ravel()
    if v.size == 0 or not np.all(np.isfinite(v)):
        raise ValueError(f"values must be finite numbers, got {values!r}")
    if min_runs < 2:
        raise ValueError(f"min_runs must be >= 2, got {min_runs!r}")
    q1, med, q3 = (float(x) for x in np.percentile(v, [25, 50, 75]))
    if v.size < min_runs or q1 <= threshold <= q3:
        holds = None
    else:
        holds = bool((q1 > threshold) if above else (q3 < threshold))
    u = f" {unit}" if unit else ""
    shown = f"median {med:.4g}{u}, IQR [{q1:.4g}, {q3:.4g}]{u} over {v.size} runs (threshold {threshold:g}{u})"
    return {
        "holds": holds,
        "shown": shown,
        "median": med,
        "q1": q1,
        "q3": q3,
        "runs": int(v.size),
        "threshold": float(threshold),
    }
