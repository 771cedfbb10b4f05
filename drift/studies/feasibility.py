"""Feasibility of Problem 1 from a given initial state, against the horizon N (notebook 04).

Problem 1 with terminal level alpha is feasible from dx0 iff some input
sequence of length N keeps (18b)-(18e) and reaches dx(N)'P dx(N) <= alpha.
:func:`feasibility_scan` solves Problem 1 once per horizon;
:func:`reachable_terminal_value` computes the smallest terminal value IPOPT
finds without the terminal constraint.  Both report what IPOPT found: a local
solver's failure is not a proof of infeasibility, and its smallest value is
an upper bound of the true minimum.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..control.nmpc import NMPC, IpoptSettings
from ..control.terminal import TerminalIngredients
from ..vehicle.transformed import TransformedSystem

__all__ = [
    "FeasibilityResult",
    "feasibility_scan",
    "min_feasible_horizon",
    "reachable_terminal_value",
    "feasibility_record",
]


@dataclass(frozen=True)
class FeasibilityResult:
    """Outcome of one solve of Problem 1 at a given horizon (notebook 04).

    Attributes
    ----------
    horizon : int
        N.
    feasible : bool
        IPOPT reported success (a failure is not a proof of infeasibility;
        ``status`` tells which: ``Infeasible_Problem_Detected`` or a limit).
    status : str
        IPOPT return status.
    iterations : int
        IPOPT iterations.
    terminal_value : float
        dx(N)'P dx(N) of the solution (``inf`` if none).
    """

    horizon: int
    feasible: bool
    status: str
    iterations: int
    terminal_value: float


def feasibility_scan(
    system: TransformedSystem,
    Q: np.ndarray,
    R: np.ndarray,
    terminal: TerminalIngredients,
    alpha: float,
    dx0: np.ndarray,
    horizons: Sequence[int],
    ipopt: IpoptSettings = IpoptSettings(),
    n_jobs: int = 1,
) -> tuple[FeasibilityResult, ...]:
    """Solve Problem 1 once from ``dx0`` for each horizon N (cold start), with Omega of level alpha.

    The solves are independent; ``n_jobs > 1`` runs them in that many joblib
    processes (same results, in the order of ``horizons``).

    Parameters
    ----------
    system : TransformedSystem
        Prediction model f~ (15), its reference and its sets Delta X, Delta U of (18d)-(18e).
    Q : ndarray (3, 3)
        State weight of (19b).
    R : ndarray (2, 2)
        Input weight of (19b) (1/N^2 units).
    terminal : TerminalIngredients
        Terminal penalty P (19c) and gain K of Section 3.1.
    alpha : float
        Level of the terminal region Omega (24) imposed by (18f), > 0.
    dx0 : ndarray (3,)
        Initial deviation dx(k) of (18c) (m/s, rad/s, m/s).
    horizons : sequence of int
        Prediction horizons N >= 1 to try.
    ipopt : IpoptSettings
        IPOPT's options of every solve.
    n_jobs : int
        Number of joblib processes, an integer >= 1 (1 solves in this process).

    Returns
    -------
    tuple of FeasibilityResult
        One per horizon, in the order of ``horizons``.

    Raises
    ------
    ValueError
        ``n_jobs`` is not an integer >= 1, or :class:`~drift.control.nmpc.NMPC` rejects
        the inputs (e.g. a horizon < 1, Q or R not positive definite, alpha <= 0).
    """
    if isinstance(n_jobs, bool) or int(n_jobs) != n_jobs or n_jobs < 1:
        raise ValueError(f"n_jobs must be an integer >= 1, got {n_jobs!r}")
    args = (system, Q, R, terminal, alpha, np.asarray(dx0, dtype=float), ipopt)
    if n_jobs == 1 or len(horizons) < 2:
        return tuple(_feasibility_point(int(N), *args) for N in horizons)
    import joblib

    return tuple(
        joblib.Parallel(n_jobs=int(n_jobs))(joblib.delayed(_feasibility_point)(int(N), *args) for N in horizons)
    )


def _feasibility_point(
    N: int,
    system: TransformedSystem,
    Q: np.ndarray,
    R: np.ndarray,
    terminal: TerminalIngredients,
    alpha: float,
    dx0: np.ndarray,
    ipopt: IpoptSettings,
) -> FeasibilityResult:
    ctrl = NMPC(system, Q, R, N, terminal, alpha, ipopt=ipopt)
    res = ctrl.solve(dx0)
    tv = float(terminal.V(res.dx_pred[-1])) if res.dx_pred is not None else float("inf")
    return FeasibilityResult(N, bool(res.success), res.status, int(res.iterations), tv)


def min_feasible_horizon(scan: Sequence[FeasibilityResult]) -> int | None:
    """Smallest horizon of ``scan`` whose solve succeeded, or None.

    Parameters
    ----------
    scan : sequence of FeasibilityResult
        As returned by :func:`feasibility_scan`.

    Returns
    -------
    int or None
        The smallest ``horizon`` with ``feasible`` True; None if no solve succeeded.
    """
    ok = [r.horizon for r in scan if r.feasible]
    return min(ok) if ok else None


def reachable_terminal_value(
    system: TransformedSystem,
    terminal: TerminalIngredients,
    dx0: np.ndarray,
    horizon: int,
    ipopt: IpoptSettings = IpoptSettings(),
) -> FeasibilityResult:
    """Smallest dx(N)'P dx(N) reachable from ``dx0`` in N steps under (18b)-(18e) (no terminal constraint).

    Problem 1 with terminal level alpha is feasible iff this value is <= alpha,
    so it measures how far the first step is from feasibility.  Solved as the
    NMPC with negligible stage weights (Q = 1e-8 I, R = 1e-14 I) and an
    inactive terminal constraint; ``feasible`` reports whether IPOPT solved it.

    Parameters
    ----------
    system : TransformedSystem
        Prediction model f~ (15), its reference and its sets Delta X, Delta U of (18d)-(18e).
    terminal : TerminalIngredients
        Terminal penalty P (19c) whose value dx(N)'P dx(N) is reported (its level is set to 1e12,
        so (18f) is inactive).
    dx0 : ndarray (3,)
        Initial deviation dx(k) of (18c) (m/s, rad/s, m/s).
    horizon : int
        Prediction horizon N >= 1.
    ipopt : IpoptSettings
        IPOPT's options.

    Returns
    -------
    FeasibilityResult
        ``terminal_value`` is dx(N)'P dx(N) of IPOPT's solution (``inf`` if it returned none), an
        upper bound of the true minimum.

    Raises
    ------
    ValueError
        :class:`~drift.control.nmpc.NMPC` rejects the inputs (e.g. ``horizon`` < 1).
    """
    ctrl = NMPC(system, 1e-8 * np.eye(3), 1e-14 * np.eye(2), horizon, terminal, alpha=1e12, ipopt=ipopt)
    res = ctrl.solve(np.asarray(dx0, dtype=float))
    tv = float(terminal.V(res.dx_pred[-1])) if res.dx_pred is not None else float("inf")
    return FeasibilityResult(int(horizon), bool(res.success), res.status, int(res.iterations), tv)


def feasibility_record(
    system: TransformedSystem,
    terminal: TerminalIngredients,
    alpha: float,
    dx0: np.ndarray,
    horizon: int,
    n_starts: int = 8,
    seed: int = 0,
    ipopt: IpoptSettings = IpoptSettings(max_iter=1000),
) -> dict:
    """Is Problem 1 with terminal level ``alpha`` feasible from ``dx0``?  What the computation here can say.

    Problem 1 is feasible iff the smallest terminal cost V(dx(N)) reachable
    under (18b)-(18e) is <= alpha.  The smallest value is searched by IPOPT
    (:func:`reachable_terminal_value`'s problem) from ``n_starts`` initial
    plans: the saturated LQR rollout, then seeded random input sequences in
    Delta U simulated from ``dx0``.  Every value found is an upper bound of
    the minimum, so a value <= alpha proves feasibility (the plan IPOPT
    returns satisfies (18b)-(18e) to its tolerance).  No global method is run,
    so infeasibility is never claimed: the only lower bound is V >= 0.

    Parameters
    ----------
    system : TransformedSystem
        The map f~ of (15) and the sets Delta X, Delta U.
    terminal : TerminalIngredients
        Its P defines V.
    alpha : float
        Terminal level of (18f), > 0.
    dx0 : ndarray (3,)
        Initial deviation (m/s, rad/s, m/s).
    horizon : int
        N.
    n_starts : int
        Initial plans tried, >= 1.
    seed : int
        Seed of the random initial plans (recorded).
    ipopt : IpoptSettings
        IPOPT's options.

    Returns
    -------
    dict
        ``{"verdict": "feasible" | "undecided", "method": str, "lower_bound": 0.0,
        "upper_bound": smallest V found, "alpha", "horizon", "n_starts", "starts_solved", "seed"}``
        (``"infeasible"`` would need a lower bound above alpha from a global method).

    Raises
    ------
    ValueError
        ``alpha`` <= 0 or ``n_starts`` < 1.
    """
    if not alpha > 0:
        raise ValueError(f"alpha must be > 0, got {alpha!r}")
    if isinstance(n_starts, bool) or int(n_starts) != n_starts or n_starts < 1:
        raise ValueError(f"n_starts must be an integer >= 1, got {n_starts!r}")
    dx0 = np.asarray(dx0, dtype=float)
    ctrl = NMPC(system, 1e-8 * np.eye(3), 1e-14 * np.eye(2), horizon, terminal, alpha=1e12, ipopt=ipopt)
    rng = np.random.default_rng(seed)
    box = ctrl.input_box
    values, solved = [], 0
    for start in range(int(n_starts)):
        ctrl.reset()
        if start:
            dus = rng.uniform(box.lb, box.ub, size=(ctrl.N, 2))
            xs = [dx0]
            for du in dus:
                nxt = system.step(xs[-1], du)
                xs.append(nxt if np.all(ctrl.state_box.contains(nxt)) else xs[-1])
            ctrl.set_plan(np.array(xs), dus, shift=False)
        res = ctrl.solve(dx0)
        if res.success and res.dx_pred is not None:
            solved += 1
            values.append(float(terminal.V(res.dx_pred[-1])))
    upper = min(values) if values else float("inf")
    verdict = "feasible" if upper <= alpha else "undecided"
    method = (
        f"IPOPT on min V(dx(N)) s.t. (18b)-(18e) from {n_starts} initial plans (LQR rollout and "
        f"{n_starts - 1} random ones, seed {seed}); {solved} solved. Local: an upper bound of the minimum only"
    )
    return {
        "verdict": verdict,
        "method": method,
        "lower_bound": 0.0,
        "upper_bound": upper,
        "alpha": float(alpha),
        "horizon": int(horizon),
        "n_starts": int(n_starts),
        "starts_solved": solved,
        "seed": int(seed),
    }
