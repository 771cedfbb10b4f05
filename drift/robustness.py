"""Robustness study of Section 4 and beyond: case tables, sweep sizes, rates, regions of attraction.

Study-level helpers for notebook 08 built on :mod:`drift.sweep`:

* :class:`SweepSizes` / :func:`sweep_sizes`: the grid sizes of ``make figures``
  (``"quick"``, about 20 s of sweeping on 2 cores with the real-time solvers of
  :mod:`drift.sweep_controllers`) and of the full study
  (``"full"``), chosen by the environment variable ``DRIFT_SWEEP``;
* :func:`case_summaries` and :func:`claim_holds`: the rows of the uncertainty
  cases (Figs. 9, 10, 16, 17) and the paper's "stabilized near the reference";
* :func:`rates_on_grid`, :func:`sweep_summary`, :func:`roa_codes`: outcome
  rates against a swept parameter, the record of the sweep, and the
  region-of-attraction map;
* :func:`plot_success_rates`, :func:`plot_roa`: the two figures beyond the paper.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Mapping, Sequence

import matplotlib.pyplot as plt
import numpy as np

from .closed_loop_plots import STATE_LABELS
from .params import PAPER_PARAMS
from .plotting import COLORS
from .sweep import SweepResult

__all__ = ["SweepSizes", "sweep_sizes", "case_summaries", "claim_holds", "rates_on_grid", "roa_codes",
           "sweep_summary", "plot_success_rates", "plot_roa", "ROA_SUCCESS", "ROA_CONVERGED", "ROA_FAILED"]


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
    """
    mode = os.environ.get("DRIFT_SWEEP", "quick") if mode is None else mode
    if mode == "quick":
        return SweepSizes("quick", _grid(0.5, 1.0, 6),
                          _grid(-0.3, 0.3, 5), 2, (1.0, 0.1, 2.0), 150,
                          (5, 5), (4.0, 0.4), 150)
    if mode == "full":
        return SweepSizes("full", _grid(0.5, 1.0, 11),
                          _grid(-0.3, 0.3, 13), 6, (1.0, 0.1, 2.0), 300,
                          (15, 15), (4.0, 0.4), 300)
    raise ValueError(f"sweep mode (DRIFT_SWEEP) must be 'quick' or 'full', got {mode!r}")


def case_summaries(result: SweepResult | Sequence, x_ref: Sequence[float]) -> dict[str, dict]:
    """Row per labelled run (of a sweep or a sequence of RunResult): :meth:`RunResult.summary`
    plus the steady-state error in % of |x_ref| per component."""
    x_ref = np.abs(np.asarray(x_ref, dtype=float))
    out = {}
    for run in (result.runs if isinstance(result, SweepResult) else result):
        if not run.case.label:
            raise ValueError("case_summaries needs labelled cases (RunCase.label)")
        row = run.summary()
        row["steady_state_error_percent"] = [float(v) for v in 100.0 * np.asarray(run.steady_state_error) / x_ref]
        out[run.case.label] = row
    return out


def claim_holds(rows: Mapping[str, dict], labels: Sequence[str]) -> bool:
    """True if every run in ``labels`` succeeded: settled within the tolerance of the
    :class:`~drift.sweep.SuccessCriterion`, constraints respected, no solver failure."""
    missing = [k for k in labels if k not in rows]
    if missing:
        raise ValueError(f"no case rows for {missing}")
    return all(bool(rows[k]["success"]) for k in labels)


def rates_on_grid(result: SweepResult, attribute: str, grid: Sequence[float], offset: float = 0.0,
                  outcome: str = "success") -> list[float]:
    """Rate of ``outcome`` at each grid value, where a run's value is ``case.<attribute> + offset``.

    E.g. ``rates_on_grid(res, "d_mu", mu_grid, offset=0.75)``.  Runs at other
    values are ignored; a grid value without runs raises :class:`ValueError`.
    """
    by = result.rate_by(attribute, outcome)
    out = []
    for g in grid:
        hits = [rate for value, rate in by.items() if abs(value + offset - g) < 1e-9]
        if not hits:
            raise ValueError(f"no runs at {attribute} + {offset} = {g}")
        out.append(hits[0])
    return out


def sweep_summary(sweeps: Mapping[str, Mapping[str, SweepResult]], sizes: SweepSizes, seed: int,
                  criterion, x_refs: Mapping[str, Sequence[float]], mu_nominal: float = PAPER_PARAMS.mu) -> dict:
    """The record ``robustness.sweep``: outcome rates of each controller, overall and on the grids.

    Parameters
    ----------
    sweeps : mapping controller -> {"mu": SweepResult, "C": SweepResult}
        The friction sweep (cases vary ``d_mu``) and the air-resistance sweep
        (cases vary ``d_Cx`` = ``d_Cy``) of :func:`uncertainty_sweep_cases`.
    sizes : SweepSizes
        The grids swept.
    seed : int
        Base seed of the random initial states (recorded).
    criterion : drift.sweep.SuccessCriterion
        The success criterion used (recorded with its absolute tolerances).
    x_refs : mapping name -> x_ref
        References whose absolute tolerances are recorded (e.g. ``{"20mps": ..., "30mps": ...}``).
    mu_nominal : float
        Nominal road friction mu of Table 1; the mu grid is mu_nominal + d_mu.

    Solve times are left out: they change between reruns.
    """
    all_runs = {n: s["mu"].runs + s["C"].runs for n, s in sweeps.items()}

    def rate(runs, outcome):
        return float(np.mean([getattr(r, outcome) for r in runs]))

    out: dict = {
        "n_runs": sum(len(v) for v in all_runs.values()),
        "runs_per_controller": len(next(iter(all_runs.values()))),
        "mu_grid": list(sizes.mu_grid), "dC_grid": list(sizes.dC_grid),
        "solver_failures": {n: int(sum(r.solver_failures for r in v)) for n, v in all_runs.items()},
        "seed": seed, "mode": sizes.mode, "n_initial": sizes.n_initial, "n_steps": sizes.sweep_steps,
        "initial_half_width": list(sizes.initial_half_width),
        "tolerance": {"rel_tol": criterion.rel_tol, "window": criterion.window, "constraint_tol": criterion.constraint_tol,
                      **{f"abs_{k}": criterion.tolerance(x) for k, x in x_refs.items()}},
    }
    for outcome in ("success", "stabilized", "settled"):
        out[f"{outcome}_rate"] = {n: rate(v, outcome) for n, v in all_runs.items()}
        out[f"{outcome}_by_mu"] = {n: rates_on_grid(s["mu"], "d_mu", sizes.mu_grid, mu_nominal, outcome)
                                   for n, s in sweeps.items()}
        out[f"{outcome}_by_dC"] = {n: rates_on_grid(s["C"], "d_Cx", sizes.dC_grid, 0.0, outcome) for n, s in sweeps.items()}
    return out


ROA_SUCCESS, ROA_CONVERGED, ROA_FAILED = 2, 1, 0
"""Codes of :func:`roa_codes`: success; converged to the reference but with constraint
violations or solver fallbacks; failed."""


def roa_codes(result: SweepResult, shape: tuple[int, int]) -> np.ndarray:
    """Outcome code of each run of a :func:`drift.sweep_cases.roa_cases` grid, shape (n_vy, n_gamma)."""
    if len(result.runs) != shape[0] * shape[1]:
        raise ValueError(f"{len(result.runs)} runs do not fill a {shape} grid")
    codes = [ROA_SUCCESS if r.success else ROA_CONVERGED if r.converged else ROA_FAILED for r in result.runs]
    return np.array(codes, dtype=int).reshape(shape)


def plot_success_rates(ax: plt.Axes, grid: Sequence[float], rates: Mapping[str, Sequence[float]], xlabel: str,
                       nominal: float | None = None, settled: Mapping[str, Sequence[float]] | None = None) -> plt.Axes:
    """Success rate (-) against a swept parameter, one solid line with filled markers per controller;
    optionally the rate of settled runs (at rest, possibly at an offset) dashed with hollow markers."""
    markers = ("o", "s", "^", "D")
    colors = ("black", COLORS["comparison"], "tab:green", "tab:orange")
    sizes = (10.0, 7.0, 4.5, 3.0)  # decreasing, so that coinciding points stay visible
    for i, (name, r) in enumerate(rates.items()):
        c, m, ms = colors[i % 4], markers[i % 4], sizes[i % 4]
        ax.plot(grid, r, marker=m, color=c, linestyle="-", markersize=ms, label=f"{name}: success")
        if settled is not None and name in settled:
            ax.plot(grid, settled[name], marker=m, color=c, linestyle="--", markerfacecolor="none",
                    markersize=ms + 3, linewidth=1.0, label=f"{name}: settled")
    if nominal is not None:
        ax.axvline(nominal, color=COLORS["reference"], linestyle=":", linewidth=1.0, label="nominal")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("rate (-)")
    ax.set_ylim(-0.05, 1.05)
    return ax


def plot_roa(ax: plt.Axes, vy: Sequence[float], gamma: Sequence[float], codes: np.ndarray, x_ref: Sequence[float],
             regions: Mapping[str, np.ndarray] | None = None, title: str = "") -> plt.Axes:
    """Region-of-attraction map in the v_y-gamma plane (absolute m/s, rad/s).

    Filled black dots: success; grey dots: converged to the reference but
    left Delta U / Delta X or used solver fallbacks; red crosses: failed.  ``regions`` maps a legend label to a
    closed polygon (M, 2) in absolute coordinates (terminal sets, the
    phase-plane stability region).
    """
    VY, R = np.meshgrid(np.asarray(vy, float), np.asarray(gamma, float), indexing="ij")
    styles = {ROA_SUCCESS: dict(marker="o", color="black", label="success"),
              ROA_CONVERGED: dict(marker="o", color="0.65", label="converged, constraints or solves failed"),
              ROA_FAILED: dict(marker="x", color=COLORS["reference"], label="failed")}
    for code, st in styles.items():
        m = codes == code
        if np.any(m):
            ax.plot(VY[m], R[m], linestyle="none", markersize=5, **st)
    for j, (label, poly) in enumerate((regions or {}).items()):
        poly = np.asarray(poly, float)
        ax.plot(poly[:, 0], poly[:, 1], color=("0.35", COLORS["comparison"], "tab:green")[j % 3],
                linestyle=("-", "--", ":")[j % 3], label=label)
    ax.plot(x_ref[0], x_ref[1], marker="s", color=COLORS["comparison"], linestyle="none", label="equilibrium")
    ax.set_xlabel(STATE_LABELS[0])
    ax.set_ylabel(STATE_LABELS[1])
    if title:
        ax.set_title(title)
    return ax


def uncertainty_sweep_cases(sizes: SweepSizes, seed: int, mu_nominal: float = 0.75,
                            max_consecutive_failures: int = 50) -> dict[str, list]:
    """Cases of the sweeps ``{"mu": [...], "C": [...]}``: every value of ``sizes.mu_grid``
    (with Delta C = 0) and of ``sizes.dC_grid`` (with Delta mu = 0), each with the same
    ``sizes.n_initial`` initial deviations drawn with ``seed``.

    Runs stop early (as failures) after ``max_consecutive_failures`` solver
    failures in a row or when the state leaves X (12b).
    """
    from dataclasses import replace

    from .sweep_cases import random_initial_states, uncertainty_grid

    dx0s = random_initial_states(sizes.n_initial, seed, sizes.initial_half_width)
    grids = {"mu": uncertainty_grid(dx0s, d_mu=[m - mu_nominal for m in sizes.mu_grid], n_steps=sizes.sweep_steps),
             "C": uncertainty_grid(dx0s, d_C=sizes.dC_grid, n_steps=sizes.sweep_steps)}
    return {k: [replace(c, max_consecutive_failures=max_consecutive_failures, stop_outside_state_set=True) for c in v]
            for k, v in grids.items()}


def roa_grid(sizes: SweepSizes, x_ref: Sequence[float]) -> tuple[np.ndarray, np.ndarray, list]:
    """(v_y values, gamma values, cases) of the region-of-attraction map around ``x_ref``.

    Each run stops at its first solver failure or when the state leaves X
    (12b): the map shows where the controller stabilizes the drift with every
    solve succeeding.
    """
    from dataclasses import replace

    from .sweep_cases import roa_cases

    x_ref = np.asarray(x_ref, float)
    vy = x_ref[0] + np.linspace(-sizes.roa_half_width[0], sizes.roa_half_width[0], sizes.roa_shape[0])
    r = x_ref[1] + np.linspace(-sizes.roa_half_width[1], sizes.roa_half_width[1], sizes.roa_shape[1])
    cases = [replace(c, max_consecutive_failures=1, stop_outside_state_set=True)
             for c in roa_cases(x_ref, vy, r, n_steps=sizes.roa_steps)]
    return vy, r, cases


def disturbance_rejected(run, k_start: int) -> bool:
    """Whether a run with the disturbance (47) from step ``k_start`` on settled back within the
    tolerance (``run.converged``), kept the constraints and had no solver failure from ``k_start`` on."""
    return bool(run.converged and run.constraints_ok and np.all(run.step_success[k_start:]))


_CASE_LABELS = {"mu": (("nominal", r"$\Delta\mu = 0$"), ("mu-0.05", r"$\Delta\mu = -0.05$"),
                       ("mu+0.05", r"$\Delta\mu = +0.05$")),
                "C": (("nominal", r"$\Delta C_x = \Delta C_y = 0$"), ("C-0.1", r"$\Delta C_x = \Delta C_y = -0.1$"),
                      ("C+0.1", r"$\Delta C_x = \Delta C_y = +0.1$"))}


def plot_uncertainty_cases(runs: Mapping, x_ref: Sequence[float], which: str) -> plt.Figure:
    """Figs. 9/16 (``which="mu"``) or 10/17 (``which="C"``): the three states over time,
    solid = nominal, dash-dot = minus, dotted = plus (the paper's line styles).

    ``runs`` maps the labels of :data:`drift.sweep_cases.PAPER_CASE_LABELS` to
    :class:`~drift.simulation.ClosedLoopResult` s.
    """
    from .closed_loop_plots import plot_state_evolution

    if which not in _CASE_LABELS:
        raise ValueError(f"which must be 'mu' or 'C', got {which!r}")
    picked = {text: runs[key] for key, text in _CASE_LABELS[which]}
    styles = {text: st for (_, text), st in zip(_CASE_LABELS[which], (
        {"color": "black", "linestyle": "-"}, {"color": COLORS["comparison"], "linestyle": "-."},
        {"color": "tab:green", "linestyle": ":", "linewidth": 1.8}))}
    fig, axes = plt.subplots(3, 1, figsize=(5.5, 6.5), sharex=True)
    plot_state_evolution(picked, x_ref, styles=styles, axes=axes)
    return fig


__all__ += ["uncertainty_sweep_cases", "roa_grid", "disturbance_rejected", "plot_uncertainty_cases"]
