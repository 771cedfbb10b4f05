"""The robustness study of Section 4 and beyond (notebook 08): sizes, Monte-Carlo cases, the region-of-attraction
map, the rows of the paper's uncertainty cases (Figs. 9, 10, 16, 17) and of the disturbance (47), judged by one rule
(:data:`CLAIM_OUTCOME`), and the records of the sweep and of the regions of attraction with 95 % Wilson intervals.
ValueError for arguments out of range.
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
    "CLAIM_OUTCOME",
    "CLAIM_COUNTS",
    "case_summaries",
    "claim_verdict",
    "claim_holds",
    "roa_codes",
    "roa_summary",
    "sweep_summary",
    "monte_carlo_sweep_cases",
    "roa_grid",
    "ROA_SUCCESS",
    "ROA_CONVERGED",
    "ROA_FAILED",
]


CLAIM_OUTCOME = "stabilized"
"""The one rule of the verdicts of Figs. 9, 10, 16, 17 and (47), for every controller: the entry of a run's row that
decides, *stabilized* of :class:`~drift.studies.sweep.SuccessCriterion`: the run ran all its steps, every |dx_i|
stayed within its tolerance over the last window, the states kept Delta X (17b) and the commanded inputs Delta U
(17a). The paper's claims are about the states; the counts of :data:`CLAIM_COUNTS` are shown beside the verdict
(:func:`claim_verdict`), not folded into it."""

CLAIM_COUNTS: tuple[tuple[str, str], ...] = (
    ("solver_failures", "solver failures"),
    ("reference_fallbacks", "reference fallbacks"),
    ("capped_steps", "capped steps"),
)
"""(row entry, text) of the counts shown beside a verdict of :data:`CLAIM_OUTCOME`."""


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
    ``"steady_state_error_percent"`` and ``"claim"``, the run's :func:`claim_verdict`.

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
        row["claim"] = claim_verdict({run.case.label: row}, [run.case.label])
        out[run.case.label] = row
    return out


def claim_verdict(rows: Mapping[str, dict], labels: Sequence[str]) -> dict:
    """The paper's "stabilized near the reference" for every run in ``labels`` by :data:`CLAIM_OUTCOME`:
    ``{"holds": bool, "shown": text}``, the text the verdict followed by the counts of :data:`CLAIM_COUNTS` (of each
    run, by label, if there are several); ``holds`` is True if there is no run.

    Parameters
    ----------
    rows : mapping label -> dict
        Of :func:`case_summaries` (or :meth:`RunResult.summary`); ValueError for a missing label.
    labels : sequence of str
    """
    missing = [k for k in labels if k not in rows]
    if missing:
        raise ValueError(f"no case rows for {missing}")
    holds = all(bool(rows[k][CLAIM_OUTCOME]) for k in labels)

    def counts(row: Mapping) -> str:
        return ", ".join(f"{text} {int(row[key])}" for key, text in CLAIM_COUNTS)

    if not labels:
        beside = "no runs"
    elif len(labels) == 1:
        beside = counts(rows[labels[0]])
    else:
        beside = "; ".join(f"{k}: {counts(rows[k])}" for k in labels)
    return {"holds": holds, "shown": f"{'true' if holds else 'false'} ({beside})"}


def claim_holds(rows: Mapping[str, dict], labels: Sequence[str]) -> bool:
    """``claim_verdict(rows, labels)["holds"]``: the verdict of :data:`CLAIM_OUTCOME` alone.

    Parameters
    ----------
    rows, labels
        As for :func:`claim_verdict`.
    """
    return claim_verdict(rows, labels)["holds"]


def sweep_summary(
    sweeps: Mapping[str, SweepResult],
    sizes: SweepSizes,
    seed: int,
    criteria: Mapping[str, SuccessCriterion],
    mu_nominal: float = PAPER_PARAMS.mu,
) -> dict:
    """The record ``robustness.sweep``: per controller ``"<outcome>_rate"``, ``"<outcome>_by_mu"`` and
    ``"<outcome>_by_dC"`` for ``success``, ``stabilized``, ``settled`` (95 % Wilson intervals), beside the sizes, the
    seed, the criteria and the step counts (no solve times); and under each controller's name the *strict* rates
    (:class:`~drift.studies.sweep.SuccessCriterion`: no reference fallback and no capped step either),
    ``"success_rate_strict"``, ``"success_strict_by_mu"`` and ``"success_strict_by_dC"``.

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
    counts = ("solver_failures", "reference_fallbacks", "capped_steps", "failed_steps", "clipped_steps", "slack_steps")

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
        **{k: total(k) for k in counts},
    }

    def rates(n: str, hits: list[bool]) -> tuple:  # overall, by mu, by Delta C, of controller n's outcomes hits
        v = runs[n]
        return (
            wilson_interval(sum(hits), len(hits)).as_dict(),
            binned_rates([mu_nominal + r.case.d_mu for r in v], hits, sizes.mu_edges),
            binned_rates([r.case.d_Cx for r in v], hits, sizes.dC_edges),
        )

    for outcome in ("success", "stabilized", "settled"):
        by = {n: rates(n, [bool(getattr(r, outcome)) for r in v]) for n, v in runs.items()}
        for i, suffix in enumerate(("rate", "by_mu", "by_dC")):
            out[f"{outcome}_{suffix}"] = {n: r[i] for n, r in by.items()}
    taken = sorted(set(runs) & set(out))
    if taken:
        raise ValueError(f"controller names {taken} are keys of the sweep record")
    for n, v in runs.items():
        strict = rates(n, [bool(r.strict) for r in v])
        out[n] = dict(zip(("success_rate_strict", "success_strict_by_mu", "success_strict_by_dC"), strict))
    return out


ROA_SUCCESS, ROA_CONVERGED, ROA_FAILED = 2, 1, 0
"""Codes of :func:`roa_codes`: success; converged with constraint violations or solver fallbacks; failed."""


def roa_summary(result: SweepResult, vy: Sequence[float], gamma: Sequence[float], n_steps: int) -> dict:
    """The record ``robustness.roa.<controller>`` of a :func:`roa_grid` sweep: ``fraction`` of the grid that
    succeeds (:class:`~drift.studies.sweep.SuccessCriterion`; reference fallbacks and capped steps count as solved)
    and ``fraction_strict`` that succeeds with neither, ``success_grid`` (0/1 per point), the grid, and the runs'
    totals of solver failures, reference fallbacks and capped steps.

    Parameters
    ----------
    result : SweepResult
        The sweep of the grid's cases, which must fill it.
    vy, gamma : sequence of float
        The grid's initial v_y (m/s) and gamma (rad/s), of :func:`roa_grid`.
    n_steps : int
        Closed-loop steps of a run (recorded).
    """
    codes = roa_codes(result, (len(vy), len(gamma)))
    strict = np.array([r.strict for r in result.runs], dtype=bool)
    return {
        "fraction": float(np.mean(codes == ROA_SUCCESS)),
        "fraction_strict": float(np.mean(strict)),
        "shape": list(codes.shape),
        "n_points": int(codes.size),
        "vy": vy,
        "gamma": gamma,
        "n_steps": n_steps,
        "success_grid": (codes == ROA_SUCCESS).astype(int),
        **{
            k: int(sum(getattr(r, k) for r in result.runs))
            for k in ("solver_failures", "reference_fallbacks", "capped_steps")
        },
    }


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
