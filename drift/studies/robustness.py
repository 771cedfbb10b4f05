"""Robustness study of Section 4 and beyond: case tables, sweep sizes, rates, regions of attraction.

Study-level helpers for notebook 08 built on :mod:`drift.studies.sweep`:

* :class:`SweepSizes` / :func:`sweep_sizes`: the grid sizes of ``make figures``
  (``"quick"``, about 20 s of sweeping on 2 cores with the real-time solvers of
  :mod:`drift.studies.sweep.factories`) and of the full study
  (``"full"``), chosen by the environment variable ``DRIFT_SWEEP``;
* :func:`uncertainty_sweep_cases`, :func:`roa_grid`: the cases of the sweeps
  and of the region-of-attraction map;
* :func:`case_summaries` and :func:`claim_holds`: the rows of the uncertainty
  cases (Figs. 9, 10, 16, 17) and the paper's "stabilized near the reference";
* :func:`rates_on_grid`, :func:`sweep_summary`, :func:`roa_codes`: outcome
  rates against a swept parameter, the record of the sweep, and the
  region-of-attraction map.

The figures are drawn by :mod:`drift.plots.robustness`.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from ..vehicle.params import PAPER_PARAMS
from .sweep.cases import random_initial_states, roa_cases, uncertainty_grid
from .sweep.parallel import SweepResult
from .sweep.runs import SuccessCriterion

__all__ = [
    "SweepSizes",
    "sweep_sizes",
    "case_summaries",
    "claim_holds",
    "rates_on_grid",
    "roa_codes",
    "sweep_summary",
    "uncertainty_sweep_cases",
    "roa_grid",
    "ROA_SUCCESS",
    "ROA_CONVERGED",
    "ROA_FAILED",
]


@dataclass(frozen=True)
class SweepSizes:
    """Sizes of the study (one mode of :func:`sweep_sizes`)."""

    mode: str
    """``"quick"`` or ``"full"``."""
    mu_grid: tuple[float, ...]
    """Plant friction coefficients mu of the sweep (-)."""
    dC_grid: tuple[float, ...]
    """Air-resistance deviations Delta C_x = Delta C_y of the sweep (-)."""
    n_initial: int
    """Random initial deviations per parameter value."""
    initial_half_width: tuple[float, float, float]
    """Half widths of the box the initial deviations are drawn from (m/s, rad/s, m/s)."""
    sweep_steps: int
    """Closed-loop steps of a sweep run (T_s = 0.01 s)."""
    roa_shape: tuple[int, int]
    """Grid (n_vy, n_gamma) of the region-of-attraction map."""
    roa_half_width: tuple[float, float]
    """Half widths of the map around the reference (m/s, rad/s)."""
    roa_steps: int
    """Closed-loop steps of a region-of-attraction run."""


def _grid(lo: float, hi: float, n: int) -> tuple[float, ...]:
    return tuple(float(v) for v in np.round(np.linspace(lo, hi, n), 6))


def sweep_sizes(mode: str | None = None) -> SweepSizes:
    """The ``"quick"`` (default, ``make figures``) or ``"full"`` study sizes.

    ``mode=None`` reads the environment variable ``DRIFT_SWEEP`` (unset means
    ``"quick"``).  Quick: 6 values of mu in [0.5, 1.0] and 5 of Delta C in
    [-0.3, 0.3] with two seeded initial states each (22 runs of 1.5 s per
    controller), and a 5 x 5 map of 1.5 s runs: with the uncertainty cases,
    about 20 s on 2 cores in all.  Full: 11 and 13 values with 6 initial
    states each (144 runs of 3 s per controller) and a 15 x 15 map of 3 s runs.

    Parameters
    ----------
    mode : {"quick", "full"} or None
        The study size; None reads ``DRIFT_SWEEP``.

    Returns
    -------
    SweepSizes

    Raises
    ------
    ValueError
        The mode (given or read from ``DRIFT_SWEEP``) is neither ``"quick"`` nor ``"full"``.
    """
    mode = os.environ.get("DRIFT_SWEEP", "quick") if mode is None else mode
    if mode == "quick":
        return SweepSizes(
            "quick", _grid(0.5, 1.0, 6), _grid(-0.3, 0.3, 5), 2, (1.0, 0.1, 2.0), 150, (5, 5), (4.0, 0.4), 150
        )
    if mode == "full":
        return SweepSizes(
            "full", _grid(0.5, 1.0, 11), _grid(-0.3, 0.3, 13), 6, (1.0, 0.1, 2.0), 300, (15, 15), (4.0, 0.4), 300
        )
    raise ValueError(f"sweep mode (DRIFT_SWEEP) must be 'quick' or 'full', got {mode!r}")


def case_summaries(result: SweepResult | Sequence, x_ref: Sequence[float]) -> dict[str, dict]:
    """Row per labelled run (of a sweep or a sequence of RunResult): :meth:`RunResult.summary`
    plus the steady-state error in % of |x_ref| per component.

    Parameters
    ----------
    result : SweepResult or sequence of RunResult
        The runs (e.g. of the cases of :func:`drift.studies.sweep.paper_cases`).
    x_ref : 3 floats
        Reference state [v_y, gamma, v_x] (m/s, rad/s, m/s) of the controller.

    Returns
    -------
    dict label -> dict
        :meth:`RunResult.summary` of each run, keyed by ``case.label``, with the extra key
        ``"steady_state_error_percent"`` (3 floats, % of |x_ref_i|).

    Raises
    ------
    ValueError
        A run's case has no label.
    """
    x_ref = np.abs(np.asarray(x_ref, dtype=float))
    out = {}
    for run in result.runs if isinstance(result, SweepResult) else result:
        if not run.case.label:
            raise ValueError("case_summaries needs labelled cases (RunCase.label)")
        row = run.summary()
        row["steady_state_error_percent"] = [float(v) for v in 100.0 * np.asarray(run.steady_state_error) / x_ref]
        out[run.case.label] = row
    return out


def claim_holds(rows: Mapping[str, dict], labels: Sequence[str], outcome: str = "stabilized") -> bool:
    """The paper's "stabilized near the reference" for every run in ``labels``, judged on the states.

    By default a run holds the claim if it is *stabilized*
    (:class:`~drift.studies.sweep.SuccessCriterion`): all steps ran, the states settled
    within the tolerance of the reference and the constraints held.  Solver failures
    are not part of the claim (the documented fallback inputs are part of the
    controller); the rows report them beside it (``solver_failures``,
    ``reference_fallbacks``).

    Parameters
    ----------
    rows : mapping label -> dict
        Rows as returned by :func:`case_summaries`.
    labels : sequence of str
        Labels of the runs the claim is about.
    outcome : {"stabilized", "success", "settled", "converged"}
        The row entry that decides the claim; ``"success"`` also demands no solver failure.

    Returns
    -------
    bool
        ``rows[label][outcome]`` for every label (True if ``labels`` is empty).

    Raises
    ------
    ValueError
        A label has no row in ``rows``, or an unknown ``outcome``.
    """
    if outcome not in ("stabilized", "success", "settled", "converged"):
        raise ValueError(f"outcome must be 'stabilized', 'success', 'settled' or 'converged', got {outcome!r}")
    missing = [k for k in labels if k not in rows]
    if missing:
        raise ValueError(f"no case rows for {missing}")
    return all(bool(rows[k][outcome]) for k in labels)


def rates_on_grid(
    result: SweepResult, attribute: str, grid: Sequence[float], offset: float = 0.0, outcome: str = "success"
) -> list[float]:
    """Rate of ``outcome`` at each grid value, where a run's value is ``case.<attribute> + offset``.

    E.g. ``rates_on_grid(res, "d_mu", mu_grid, offset=0.75)``.  Runs at other
    values are ignored; a grid value without runs raises :class:`ValueError`.

    Parameters
    ----------
    result : SweepResult
        The sweep.
    attribute : str
        :class:`~drift.studies.sweep.RunCase` attribute swept, e.g. ``"d_mu"`` or ``"d_Cx"``.
    grid : sequence of float
        Values of ``case.<attribute> + offset`` at which to report the rate (units of the attribute);
        values match within 1e-9.
    offset : float
        Added to the attribute, e.g. the nominal mu to turn Delta mu into mu (units of the attribute).
    outcome : {"success", "stabilized", "settled"}
        The outcome whose rate is reported.

    Returns
    -------
    list of float
        Fraction of the runs at each grid value with ``outcome`` true, in the order of ``grid``.

    Raises
    ------
    ValueError
        A grid value has no runs, or ``outcome`` is not one of the three outcomes.
    """
    by = result.rate_by(attribute, outcome)
    out = []
    for g in grid:
        hits = [rate for value, rate in by.items() if abs(value + offset - g) < 1e-9]
        if not hits:
            raise ValueError(f"no runs at {attribute} + {offset} = {g}")
        out.append(hits[0])
    return out


def sweep_summary(
    sweeps: Mapping[str, Mapping[str, SweepResult]],
    sizes: SweepSizes,
    seed: int,
    criterion: SuccessCriterion,
    x_refs: Mapping[str, Sequence[float]],
    mu_nominal: float = PAPER_PARAMS.mu,
) -> dict:
    """The record ``robustness.sweep``: outcome rates of each controller, overall and on the grids.

    Solve times are left out: they change between reruns.

    Parameters
    ----------
    sweeps : mapping controller -> {"mu": SweepResult, "C": SweepResult}
        The friction sweep (cases vary ``d_mu``) and the air-resistance sweep
        (cases vary ``d_Cx`` = ``d_Cy``) of :func:`uncertainty_sweep_cases`.
    sizes : SweepSizes
        The grids swept.
    seed : int
        Base seed of the random initial states (recorded).
    criterion : SuccessCriterion
        The success criterion used (recorded with its absolute tolerances).
    x_refs : mapping name -> x_ref
        References whose absolute tolerances are recorded (e.g. ``{"20mps": ..., "30mps": ...}``).
    mu_nominal : float
        Nominal road friction mu of Table 1; the mu grid is mu_nominal + d_mu (-).

    Returns
    -------
    dict
        JSON-ready: ``"n_runs"``, ``"runs_per_controller"``, the grids ``"mu_grid"``, ``"dC_grid"``,
        ``"solver_failures"`` per controller, the recorded ``"seed"``, ``"mode"``, ``"n_initial"``,
        ``"n_steps"``, ``"initial_half_width"`` and ``"tolerance"`` (``rel_tol``, ``window``,
        ``constraint_tol`` and ``abs_<name>`` of each reference), and for each outcome ``success``,
        ``stabilized``, ``settled``: ``"<outcome>_rate"`` (over both sweeps), ``"<outcome>_by_mu"``
        and ``"<outcome>_by_dC"`` (:func:`rates_on_grid`), each keyed by controller.

    Raises
    ------
    ValueError
        A grid value of ``sizes`` has no runs in a sweep (:func:`rates_on_grid`).
    """
    all_runs = {n: s["mu"].runs + s["C"].runs for n, s in sweeps.items()}

    def rate(runs, outcome):
        return float(np.mean([getattr(r, outcome) for r in runs]))

    out: dict = {
        "n_runs": sum(len(v) for v in all_runs.values()),
        "runs_per_controller": len(next(iter(all_runs.values()))),
        "mu_grid": list(sizes.mu_grid),
        "dC_grid": list(sizes.dC_grid),
        "solver_failures": {n: int(sum(r.solver_failures for r in v)) for n, v in all_runs.items()},
        "reference_fallbacks": {n: int(sum(r.reference_fallbacks for r in v)) for n, v in all_runs.items()},
        "failed_steps": {n: int(sum(r.failed_steps for r in v)) for n, v in all_runs.items()},
        "clipped_steps": {n: int(sum(r.clipped_steps for r in v)) for n, v in all_runs.items()},
        "seed": seed,
        "mode": sizes.mode,
        "n_initial": sizes.n_initial,
        "n_steps": sizes.sweep_steps,
        "initial_half_width": list(sizes.initial_half_width),
        "tolerance": {
            "rel_tol": criterion.rel_tol,
            "window": criterion.window,
            "constraint_tol": criterion.constraint_tol,
            **{f"abs_{k}": criterion.tolerance(x) for k, x in x_refs.items()},
        },
    }
    for outcome in ("success", "stabilized", "settled"):
        out[f"{outcome}_rate"] = {n: rate(v, outcome) for n, v in all_runs.items()}
        out[f"{outcome}_by_mu"] = {
            n: rates_on_grid(s["mu"], "d_mu", sizes.mu_grid, mu_nominal, outcome) for n, s in sweeps.items()
        }
        out[f"{outcome}_by_dC"] = {
            n: rates_on_grid(s["C"], "d_Cx", sizes.dC_grid, 0.0, outcome) for n, s in sweeps.items()
        }
    return out


ROA_SUCCESS, ROA_CONVERGED, ROA_FAILED = 2, 1, 0
"""Codes of :func:`roa_codes`: success; converged to the reference but with constraint
violations or solver fallbacks; failed."""


def roa_codes(result: SweepResult, shape: tuple[int, int]) -> np.ndarray:
    """Outcome code of each run of a :func:`drift.studies.sweep.roa_cases` grid, shape (n_vy, n_gamma).

    Parameters
    ----------
    result : SweepResult
        The sweep of the cases of :func:`roa_grid` (gamma varying fastest).
    shape : (int, int)
        Grid (n_vy, n_gamma).

    Returns
    -------
    ndarray (n_vy, n_gamma) of int
        :data:`ROA_SUCCESS` where the run succeeded, else :data:`ROA_CONVERGED` where it converged,
        else :data:`ROA_FAILED`.

    Raises
    ------
    ValueError
        The number of runs is not n_vy * n_gamma.
    """
    if len(result.runs) != shape[0] * shape[1]:
        raise ValueError(f"{len(result.runs)} runs do not fill a {shape} grid")
    codes = [ROA_SUCCESS if r.success else ROA_CONVERGED if r.converged else ROA_FAILED for r in result.runs]
    return np.array(codes, dtype=int).reshape(shape)


def uncertainty_sweep_cases(
    sizes: SweepSizes, seed: int, mu_nominal: float = PAPER_PARAMS.mu, max_consecutive_failures: int = 50
) -> dict[str, list]:
    """Cases of the sweeps ``{"mu": [...], "C": [...]}``: every value of ``sizes.mu_grid``
    (with Delta C = 0) and of ``sizes.dC_grid`` (with Delta mu = 0), each with the same
    ``sizes.n_initial`` initial deviations drawn with ``seed``.

    Runs stop early (as failures) after ``max_consecutive_failures`` solver
    failures in a row or when the state leaves X (12b).

    Parameters
    ----------
    sizes : SweepSizes
        Grids, number of initial deviations, their half widths and the steps of a run.
    seed : int
        Seed of the initial deviations (:func:`drift.studies.sweep.random_initial_states`), >= 0.
    mu_nominal : float
        Nominal road friction mu (-); the cases use Delta mu = mu - mu_nominal for mu in ``sizes.mu_grid``.
    max_consecutive_failures : int
        Solver failures in a row that stop a run, >= 0 (0 never stops).

    Returns
    -------
    dict {"mu": list of RunCase, "C": list of RunCase}
        The friction sweep and the air-resistance sweep (Delta C_x = Delta C_y).

    Raises
    ------
    ValueError
        ``seed`` or ``max_consecutive_failures`` is negative or not an integer, or a half width is invalid.
    """
    dx0s = random_initial_states(sizes.n_initial, seed, sizes.initial_half_width)
    grids = {
        "mu": uncertainty_grid(dx0s, d_mu=[m - mu_nominal for m in sizes.mu_grid], n_steps=sizes.sweep_steps),
        "C": uncertainty_grid(dx0s, d_C=sizes.dC_grid, n_steps=sizes.sweep_steps),
    }
    return {
        k: [replace(c, max_consecutive_failures=max_consecutive_failures, stop_outside_state_set=True) for c in v]
        for k, v in grids.items()
    }


def roa_grid(sizes: SweepSizes, x_ref: Sequence[float]) -> tuple[np.ndarray, np.ndarray, list]:
    """(v_y values, gamma values, cases) of the region-of-attraction map around ``x_ref``.

    Each run stops at its first solver failure or when the state leaves X
    (12b): the map shows where the controller stabilizes the drift with every
    solve succeeding.

    Parameters
    ----------
    sizes : SweepSizes
        Shape ``roa_shape`` (n_vy, n_gamma), half widths ``roa_half_width`` (m/s, rad/s) and steps
        ``roa_steps`` of the map.
    x_ref : 3 floats
        Reference state [v_y, gamma, v_x] (m/s, rad/s, m/s); every case starts at v_x = v_x^ref.

    Returns
    -------
    vy : ndarray (n_vy,)
        Absolute lateral velocities v_y of the grid (m/s).
    gamma : ndarray (n_gamma,)
        Absolute yaw rates gamma of the grid (rad/s).
    cases : list of RunCase
        n_vy * n_gamma cases, gamma varying fastest (:func:`drift.studies.sweep.roa_cases`).

    Raises
    ------
    ValueError
        ``x_ref`` is not 3 finite numbers.
    """
    x_ref = np.asarray(x_ref, float)
    vy = x_ref[0] + np.linspace(-sizes.roa_half_width[0], sizes.roa_half_width[0], sizes.roa_shape[0])
    r = x_ref[1] + np.linspace(-sizes.roa_half_width[1], sizes.roa_half_width[1], sizes.roa_shape[1])
    cases = [
        replace(c, max_consecutive_failures=1, stop_outside_state_set=True)
        for c in roa_cases(x_ref, vy, r, n_steps=sizes.roa_steps)
    ]
    return vy, r, cases
