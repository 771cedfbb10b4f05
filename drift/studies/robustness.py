"""The robustness study of Section 4 and beyond (notebook 08): sizes, Monte-Carlo cases, the region-of-attraction
map, the rows of the paper's uncertainty cases (Figs. 9, 10, 16, 17) and the sweep's record with 95 % Wilson
intervals. ValueError for arguments out of range.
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
    """Monte-Carlo closed loops per controller."""
    mu_edges: tuple[float, ...]
    """Edges of the bins of the plant's mu (-); the first and last are its range."""
    dC_edges: tuple[float, ...]
    """Edges of the bins of Delta C = Delta C_x = Delta C_y (-); the first and last are its range."""
    initial_half_width: tuple[float, float, float]
    """Half widths of the box of initial deviations (m/s, rad/s, m/s)."""
    pulse_half_width: tuple[float, float, float]
    """Largest magnitude of each component of the disturbance pulse (m/s, rad/s, m/s per step)."""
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
    """The sizes of the study: ``"quick"`` (``make figures``) or ``"full"``; both draw mu in [0.5, 1.0], Delta C in
    [-0.3, 0.3] (bins of 0.1), initial deviations up to (1 m/s, 0.1 rad/s, 2 m/s) and a pulse of up to twice (47).

    Parameters
    ----------
    mode : {"quick", "full"} or None
        None reads the environment variable ``DRIFT_SWEEP`` (unset: ``"quick"``).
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
    """:meth:`RunResult.summary` of each run by its label (ValueError if it has none), plus
    ``"steady_state_error_percent"``.

    Parameters
    ----------
    result : SweepResult or sequence of RunResult
    x_ref : 3 floats
        Reference state (m/s, rad/s, m/s); the errors are in % of |x_ref_i|.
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
    """The paper's "stabilized near the reference" for every run in ``labels`` (True if there is none), by default
    *stabilized* (:class:`~drift.studies.sweep.SuccessCriterion`).

    Parameters
    ----------
    rows : mapping label -> dict
        Of :func:`case_summaries`; ValueError for a missing label.
    labels : sequence of str
    outcome : {"stabilized", "success", "settled", "converged"}
        The row entry that decides; ``"success"`` also demands no solver failure.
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
    """The record ``robustness.sweep``: per controller ``"<outcome>_rate"``, ``"<outcome>_by_mu"`` and
    ``"<outcome>_by_dC"`` for ``success``, ``stabilized``, ``settled`` (95 % Wilson intervals), beside the sizes, the
    seed, the criteria and the step counts (no solve times).

    Parameters
    ----------
    sweeps : mapping controller -> SweepResult
    sizes : SweepSizes
        Every run must fall in its bins.
    seed : int
        Recorded.
    criteria : mapping controller -> SuccessCriterion
    mu_nominal : float
        A run's mu is mu_nominal + d_mu (-).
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
"""Codes of :func:`roa_codes`: success; converged with constraint violations or solver fallbacks; failed."""


def roa_codes(result: SweepResult, shape: tuple[int, int]) -> np.ndarray:
    """Outcome code of each run of a :func:`roa_grid` sweep, ndarray (n_vy, n_gamma) of int.

    Parameters
    ----------
    result : SweepResult
        The sweep of :func:`roa_grid`'s cases, which must fill ``shape``.
    shape : (int, int)
    """
    if len(result.runs) != shape[0] * shape[1]:
        raise ValueError(f"{len(result.runs)} runs do not fill a {shape} grid")
    codes = [ROA_SUCCESS if r.success else ROA_CONVERGED if r.converged else ROA_FAILED for r in result.runs]
    return np.array(codes, dtype=int).reshape(shape)


def monte_carlo_sweep_cases(
    sizes: SweepSizes, seed: int, mu_nominal: float = PAPER_PARAMS.mu, max_consecutive_failures: int = 50
) -> list:
    """The Monte-Carlo cases of the sweep (:func:`drift.studies.sweep.monte_carlo_cases`), the same for every
    controller; a run stops after ``max_consecutive_failures`` solver failures in a row or outside X (12b).

    Parameters
    ----------
    sizes : SweepSizes
    seed : int
        Base seed, >= 0.
    mu_nominal : float
        Road friction mu of the model (-).
    max_consecutive_failures : int
        Solver failures in a row that stop a run, >= 0 (0 never stops).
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
    """(v_y values (m/s), gamma values (rad/s), cases) of the region-of-attraction map around ``x_ref``; a run stops
    at its first solver failure or outside X (12b), so the map shows where every solve succeeds.

    Parameters
    ----------
    sizes : SweepSizes
    x_ref : 3 floats
        Reference state (m/s, rad/s, m/s); every case starts at v_x = v_x^ref.
    """
    x_ref = np.asarray(x_ref, float)
    vy = x_ref[0] + np.linspace(-sizes.roa_half_width[0], sizes.roa_half_width[0], sizes.roa_shape[0])
    r = x_ref[1] + np.linspace(-sizes.roa_half_width[1], sizes.roa_half_width[1], sizes.roa_shape[1])
    cases = [
        replace(c, max_consecutive_failures=1, stop_outside_state_set=True)
        for c in roa_cases(x_ref, vy, r, n_steps=sizes.roa_steps)
    ]
    return vy, r, cases
