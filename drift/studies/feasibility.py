"""Feasibility of Problem 1 from an initial state against the horizon N (notebook 04), as far as IPOPT finds: a local
solver's failure proves no infeasibility, and its smallest terminal value is an upper bound of the minimum.

Shared parameters: ``system`` (15), ``terminal`` (P (19c), K), ``alpha`` (level of Omega (24) in (18f), > 0), ``dx0``
(18c) (m/s, rad/s, m/s), ``horizon`` N >= 1, ``ipopt``. ValueError for inputs out of range.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..control.nmpc import NMPC, IpoptSettings
from ..control.terminal import TerminalIngredients
from ..scenarios import problem1_nmpc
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
    """One solve of Problem 1 at one horizon."""

    horizon: int
    """N."""
    feasible: bool
    """IPOPT reported success; ``status`` tells a detected infeasibility from a limit."""
    status: str
    """IPOPT's return status."""
    iterations: int
    """IPOPT's iterations."""
    terminal_value: float
    """dx(N)'P dx(N) of the solution (``inf`` if none)."""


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
    """Solve Problem 1 from ``dx0`` once per horizon, cold, with Omega of level alpha.

    Parameters
    ----------
    system, terminal, alpha, dx0, ipopt
        As in the module docstring.
    Q, R : ndarray (3, 3), ndarray (2, 2)
        Weights of (19b).
    horizons : sequence of int
    n_jobs : int
        joblib processes, >= 1; the results do not depend on it.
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
    ctrl = problem1_nmpc(system, Q, R, N, terminal, alpha, solver="ipopt", ipopt=ipopt)
    res = ctrl.solve(dx0)
    tv = float(terminal.V(res.dx_pred[-1])) if res.dx_pred is not None else float("inf")
    return FeasibilityResult(N, bool(res.success), res.status, int(res.iterations), tv)


def _terminal_value_nmpc(
    system: TransformedSystem, terminal: TerminalIngredients, horizon: int, ipopt: IpoptSettings
) -> NMPC:
    """The IPOPT NMPC whose solution minimizes dx(N)'P dx(N): negligible stage weights, (18f) inactive."""
    return problem1_nmpc(
        system, 1e-8 * np.eye(3), 1e-14 * np.eye(2), horizon, terminal, alpha=1e12, solver="ipopt", ipopt=ipopt
    )


def min_feasible_horizon(scan: Sequence[FeasibilityResult]) -> int | None:
    """Smallest horizon of ``scan`` whose solve succeeded, or None.

    Parameters
    ----------
    scan : sequence of FeasibilityResult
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
    """Smallest dx(N)'P dx(N) IPOPT reaches from ``dx0`` under (18b)-(18e) (Problem 1 is feasible iff it is <= alpha),
    by the NMPC with negligible stage weights and (18f) inactive.

    Parameters
    ----------
    system, terminal, dx0, horizon, ipopt
        As in the module docstring.
    """
    ctrl = _terminal_value_nmpc(system, terminal, horizon, ipopt)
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
    """Whether Problem 1 with level ``alpha`` is feasible from ``dx0``: :func:`reachable_terminal_value`'s problem from
    the saturated LQR rollout and seeded random plans in Delta U; a value <= alpha proves feasibility, and
    infeasibility is never claimed (``verdict`` ``"feasible"`` or ``"undecided"``, ``upper_bound`` the smallest V).

    Parameters
    ----------
    system, terminal, alpha, dx0, horizon, ipopt
        As in the module docstring.
    n_starts : int
        Initial plans tried, >= 1.
    seed : int
    """
    if not alpha > 0:
        raise ValueError(f"alpha must be > 0, got {alpha!r}")
    if isinstance(n_starts, bool) or int(n_starts) != n_starts or n_starts < 1:
        raise ValueError(f"n_starts must be an integer >= 1, got {n_starts!r}")
    dx0 = np.asarray(dx0, dtype=float)
    ctrl = _terminal_value_nmpc(system, terminal, horizon, ipopt)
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
