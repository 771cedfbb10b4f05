"""Robustness study of Section 4 and beyond: case tables, sweep sizes, rates, regions of attraction.

Study-level helpers for notebook 08 built on :mod:`drift.studies.sweep`:

* :class:`SweepSizes` / :func:`sweep_sizes`: the sizes of ``make figures``
  (``"quick"``: 200 Monte-Carlo runs per controller and a 15 x 15 region of
  attraction, on the real-time solvers of :mod:`drift.studies.sweep.factories`)
  and of the full study (``"full"``), chosen by the environment variable ``DRIFT_SWEEP``;
* :func:`monte_carlo_sweep_cases`, :func:`roa_grid`: the Monte-Carlo cases of the
  sweep and the cases of the region-of-attraction map;
* :func:`case_summaries` and :func:`claim_holds`: the rows of the uncertainty
  cases (Figs. 9, 10, 16, 17) and the paper's "stabilized near the reference";
* :func:`sweep_summary`, :func:`roa_codes`: the record of the sweep (rates with
  95 % Wilson intervals, overall and in bins of mu and Delta C) and the
  region-of-attraction map.

The figures are drawn by :mod:`drift.plots.robustness`.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from ..vehicle.params import PAPER_PARAMS
from .rates import binned_rates, wilson_interval
from .sweep.cases import roa_cases
from .sweep.parallel import SweepResult
from .sweep.runs import SuccessCriterion
from .sweep.sampling import monte_carlo_cases

__all__ = [
    "SweepSizes",
    "sweep_sizes",
    "case_summaries",
    "claim_holds",
    "roa_codes",
    "sweep_summary",
    "monte_carlo_sweep_cases",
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
    n_runs: int
    """Monte-Carlo closed loops per controller (:func:`monte_carlo_sweep_cases`)."""
    mu_edges: tuple[float, ...]
    """Edges of the bins of the plant's friction coefficient mu (-); the first and last are its range."""
    dC_edges: tuple[float, ...]
    """Edges of the bins of Delta C = Delta C_x = Delta C_y (-); the first and last are its range."""
    initial_half_width: tuple[float, float, float]
    """Half widths of the box the initial deviations are drawn from (m/s, rad/s, m/s)."""
    pulse_half_width: tuple[float, float, float]
    """Largest magnitude of each component of the random disturbance pulse (m/s, rad/s, m/s per step)."""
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

    ``mode=None`` reads the environment variable ``DRIFT_SWEEP`` (unset means ``"quick"``).  Both draw mu
    in [0.5, 1.0] and Delta C in [-0.3, 0.3] (rates in bins of 0.1), initial deviations in
    |dv_y| <= 1 m/s, |dgamma| <= 0.1 rad/s, |dv_x| <= 2 m/s and a pulse of up to twice the magnitude of
    (47).  Quick: 200 runs of 3 s per controller and a 15 x 15 map of 2 s runs.  Full: 1000 runs of 5 s
    and a 25 x 25 map of 3 s runs.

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
    common = dict(
        mu_edges=_grid(0.5, 1.0, 6),
        dC_edges=_grid(-0.3, 0.3, 7),
        initial_half_width=(1.0, 0.1, 2.0),
        pulse_half_width=(0.02, 0.02, 0.02),
        roa_half_width=(4.0, 0.4),
    )
    if mode == "quick":
        return SweepSizes("quick", n_runs=200, sweep_steps=300, roa_shape=(15, 15), roa_steps=200, **common)
    if mode == "full":
        return SweepSizes("full", n_runs=1000, sweep_steps=500, roa_shape=(25, 25), roa_steps=300, **common)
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


def sweep_summary(
    sweeps: Mapping[str, SweepResult],
    sizes: SweepSizes,
    seed: int,
    criteria: Mapping[str, SuccessCriterion],
    mu_nominal: float = PAPER_PARAMS.mu,
) -> dict:
    """The record ``robustness.sweep``: outcome rates of each controller with 95 % Wilson intervals.

    Solve times are left out: they change between reruns.

    Parameters
    ----------
    sweeps : mapping controller -> SweepResult
        The Monte-Carlo sweep of each controller (the cases of :func:`monte_carlo_sweep_cases`).
    sizes : SweepSizes
        The study's sizes and bins.
    seed : int
        Base seed of the cases (recorded).
    criteria : mapping controller -> SuccessCriterion
        The success criterion each controller was judged with (recorded: ``rel_tol``, ``window``,
        ``constraint_tol``, ``tracked``).
    mu_nominal : float
        Nominal road friction mu of Table 1; a run's mu is mu_nominal + d_mu (-).

    Returns
    -------
    dict
        JSON-ready: ``"n_runs"``, ``"runs_per_controller"`` (the smallest over the controllers),
        ``"seed"``, ``"mode"``, ``"n_steps"``, ``"mu_edges"``, ``"dC_edges"``, ``"initial_half_width"``,
        ``"pulse_half_width"``, ``"criteria"``; per controller the counts ``"solver_failures"``,
        ``"reference_fallbacks"``, ``"failed_steps"``, ``"clipped_steps"``, ``"slack_steps"``; and for each
        outcome ``success``, ``stabilized``, ``settled``: ``"<outcome>_rate"`` (a
        :meth:`~drift.studies.rates.Rate.as_dict` per controller), ``"<outcome>_by_mu"`` and
        ``"<outcome>_by_dC"`` (:func:`~drift.studies.rates.binned_rates` per controller).

    Raises
    ------
    ValueError
        A controller without a criterion, or a run outside the bins (:func:`binned_rates`).
    """
    missing = sorted(set(sweeps) - set(criteria))
    if missing:
        raise ValueError(f"no success criterion for {missing}")
    runs = {n: list(s.runs) for n, s in sweeps.items()}

    def total(attr):
        return {n: int(sum(getattr(r, attr) for r in v)) for n, v in runs.items()}

    out: dict = {
        "n_runs": sum(len(v) for v in runs.values()),
        "runs_per_controller": min((len(v) for v in runs.values()), default=0),
        "seed": seed,
        "mode": sizes.mode,
        "n_steps": sizes.sweep_steps,
        "mu_edges": list(sizes.mu_edges),
        "dC_edges": list(sizes.dC_edges),
        "initial_half_width": list(sizes.initial_half_width),
        "pulse_half_width": list(sizes.pulse_half_width),
        "criteria": {
            n: {
                "rel_tol": c.rel_tol,
                "window": c.window,
                "constraint_tol": c.constraint_tol,
                "tracked": list(c.tracked),
            }
            for n, c in criteria.items()
            if n in runs
        },
        **{
            k: total(k)
            for k in ("solver_failures", "reference_fallbacks", "failed_steps", "clipped_steps", "slack_steps")
        },
    }
    for outcome in ("success", "stabilized", "settled"):
        hits = {n: [bool(getattr(r, outcome)) for r in v] for n, v in runs.items()}
        out[f"{outcome}_rate"] = {n: wilson_interval(sum(h), len(h)).as_dict() for n, h in hits.items()}
        out[f"{outcome}_by_mu"] = {
            n: binned_rates([mu_nominal + r.case.d_mu for r in runs[n]], h, sizes.mu_edges) for n, h in hits.items()
        }
        out[f"{outcome}_by_dC"] = {
            n: binned_rates([r.case.d_Cx for r in runs[n]], h, sizes.dC_edges) for n, h in hits.items()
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


def monte_carlo_sweep_cases(
    sizes: SweepSizes, seed: int, mu_nominal: float = PAPER_PARAMS.mu, max_consecutive_failures: int = 50
) -> list:
    """The Monte-Carlo cases of the sweep (:func:`drift.studies.sweep.monte_carlo_cases` with ``sizes``).

    Every controller runs the same ``sizes.n_runs`` cases: mu and Delta C uniform over the ranges of the
    bins, initial deviations uniform in ``sizes.initial_half_width`` and a random pulse of the form of (47)
    up to ``sizes.pulse_half_width``.  Runs stop early (as failures) after ``max_consecutive_failures``
    solver failures in a row or when the state leaves X (12b).

    Parameters
    ----------
    sizes : SweepSizes
        Number of runs, ranges, half widths and steps.
    seed : int
        Base seed, >= 0.
    mu_nominal : float
        Nominal road friction mu (-); each case stores Delta mu = mu - mu_nominal.
    max_consecutive_failures : int
        Solver failures in a row that stop a run, >= 0 (0 never stops).

    Returns
    -------
    list of RunCase

    Raises
    ------
    ValueError
        From :func:`~drift.studies.sweep.monte_carlo_cases` or :class:`~drift.studies.sweep.RunCase`.
    """
    cases = monte_carlo_cases(
        sizes.n_runs,
        seed,
        mu_nominal,
        mu_range=(sizes.mu_edges[0], sizes.mu_edges[-1]),
        dC_range=(sizes.dC_edges[0], sizes.dC_edges[-1]),
        dx0_half_width=sizes.initial_half_width,
        pulse_half_width=sizes.pulse_half_width,
        n_steps=sizes.sweep_steps,
    )
    return [replace(c, max_consecutive_failures=max_consecutive_failures, stop_outside_state_set=True) for c in cases]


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
