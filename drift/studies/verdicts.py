"""The verdicts of closed loops that decide the claims of Sections 4.1 and 4.2, each defined once (*converged* is
:meth:`drift.simulation.ClosedLoopResult.converged`; a run can be neither converged nor diverged). ``run`` is a
:class:`~drift.simulation.ClosedLoopResult`, ``Q`` (3, 3) the state weight of the controller's cost, (19b) or (34b).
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
    "threshold_verdict",
]


def left_state_set(run: ClosedLoopResult) -> bool:
    """Whether a state of ``run`` lies outside Delta X (17b) of its system.

    Parameters
    ----------
    run : ClosedLoopResult
    """
    return bool(np.any(run.system.state_set.violation(run.dx) > 0))


def diverged(run: ClosedLoopResult, Q: np.ndarray) -> bool:
    """Whether ``run`` ended early, left Delta X (17b), or ends farther from the reference (dx'Q dx) than it began.

    Parameters
    ----------
    run, Q
        Module docstring.
    """
    if run.terminated or left_state_set(run):
        return True
    Q = np.asarray(Q, float)
    return bool(run.dx[-1] @ Q @ run.dx[-1] > run.dx[0] @ Q @ run.dx[0])


def input_violation(run: ClosedLoopResult, input_set: Box) -> np.ndarray:
    """Largest violation of each input bound over the run, ndarray (2,) [F_yf, F_xr] (N); 0 where kept.

    Parameters
    ----------
    run : ClosedLoopResult
    input_set : Box
        Input deviation set (N), e.g. Delta U_D of (44a).
    """
    if not len(run.du):
        return np.zeros(2)
    low = np.maximum(input_set.lb - run.du, 0.0).max(axis=0)
    high = np.maximum(run.du - input_set.ub, 0.0).max(axis=0)
    return np.maximum(low, high)


def terminal_region_entry(run: ClosedLoopResult, terminal: TerminalIngredients, alpha: float) -> dict[str, Any]:
    """``entered_terminal_region_step`` (first sample in Omega = {dx'P dx <= alpha} (24), None if never) and
    ``stays_in_terminal_region`` (every later sample inside) of ``run``.

    Parameters
    ----------
    run : ClosedLoopResult
    terminal, alpha : TerminalIngredients, float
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
    """``diverged`` and ``left_state_set`` of a closed loop, with ``terminal`` and ``alpha`` also
    :func:`terminal_region_entry` (``nmpc.*``).

    Parameters
    ----------
    run, Q
        Module docstring.
    terminal, alpha : TerminalIngredients, float, optional
    """
    out: dict[str, Any] = {"diverged": diverged(run, Q), "left_state_set": left_state_set(run)}
    if terminal is not None and alpha is not None:
        out.update(terminal_region_entry(run, terminal, alpha))
    return out


def run_summary(run: ClosedLoopResult, Q: np.ndarray, tol: float = 1e-6) -> dict:
    """:meth:`ClosedLoopResult.summary` plus ``diverged`` and ``constraints_respected``.

    Parameters
    ----------
    run, Q
        Module docstring.
    tol : float
        Largest violation of Delta X, Delta U that counts as respected (SI units): the solvers' feasibility tolerance.
    """
    out = run.summary()
    out["diverged"] = diverged(run, Q)
    out["constraints_respected"] = bool(out["max_constraint_violation"] <= tol)
    return out


def threshold_verdict(
    values: Sequence[float], threshold: float, above: bool, unit: str = "", min_runs: int = 3
) -> dict[str, Any]:
    """Whether repeated measurements (e.g. per-run mean solve times) lie above or below a threshold: ``holds`` is None
    unless the interquartile range lies wholly on one side and there are ``min_runs`` values; ``shown`` gives the
    median and IQR as text. ValueError for non-finite values or ``min_runs`` < 2.

    Parameters
    ----------
    values : sequence of float
        One measurement per run.
    threshold : float
    above : bool
        The claim: the values exceed the threshold (True) or stay below it (False).
    unit : str
        Shown in the text.
    min_runs : int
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
