"""Figures of the robustness study (Section 4 and beyond): Figs. 9, 10, 16, 17, sweep rates, regions of attraction.

The numbers come from :mod:`drift.studies.robustness` and :mod:`drift.studies.sweep`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib.pyplot as plt
import numpy as np

from ..simulation import ClosedLoopResult
from ..studies.robustness import ROA_CONVERGED, ROA_FAILED, ROA_SUCCESS
from ..vehicle.phase_plane import StabilityRegion
from .closed_loop import STATE_LABELS, plot_state_evolution
from .style import COLORS

__all__ = [
    "CASE_TEXT",
    "plot_success_rates",
    "plot_roa",
    "figure_uncertainty_cases",
    "figure_sweep_rates",
    "figure_regions_of_attraction",
]

CASE_TEXT = {
    "mu": (("nominal", r"$\Delta\mu = 0$"), ("mu-0.05", r"$\Delta\mu = -0.05$"), ("mu+0.05", r"$\Delta\mu = +0.05$")),
    "C": (
        ("nominal", r"$\Delta C_x = \Delta C_y = 0$"),
        ("C-0.1", r"$\Delta C_x = \Delta C_y = -0.1$"),
        ("C+0.1", r"$\Delta C_x = \Delta C_y = +0.1$"),
    ),
}
"""Legend text of the uncertainty cases of Figs. 9/16 (``"mu"``) and 10/17 (``"C"``), by case label."""


def plot_success_rates(
    grid: Sequence[float],
    rates: Mapping[str, Sequence[float]],
    *,
    ax: plt.Axes | None = None,
    xlabel: str = "",
    nominal: float | None = None,
    settled: Mapping[str, Sequence[float]] | None = None,
) -> plt.Axes:
    """Success rate (-) against a swept parameter, one solid line with filled markers per controller.

    Parameters
    ----------
    grid : sequence of float
        The swept values.
    rates : mapping controller -> sequence of float
        Success rate at each grid value (-).
    ax : Axes, optional
        Target axes; a new figure is made if omitted.
    xlabel : str
        Label of the swept parameter.
    nominal : float, optional
        Nominal value, marked by a dotted line.
    settled : mapping controller -> sequence of float, optional
        Rate of settled runs (at rest, possibly at an offset), dashed with hollow markers.

    Returns
    -------
    Axes
    """
    if ax is None:
        _, ax = plt.subplots(figsize=(4.5, 3.4))
    markers = ("o", "s", "^", "D")
    colors = ("black", COLORS["comparison"], "tab:green", "tab:orange")
    sizes = (10.0, 7.0, 4.5, 3.0)  # decreasing, so that coinciding points stay visible
    for i, (name, r) in enumerate(rates.items()):
        c, m, ms = colors[i % 4], markers[i % 4], sizes[i % 4]
        ax.plot(grid, r, marker=m, color=c, linestyle="-", markersize=ms, label=f"{name}: success")
        if settled is not None and name in settled:
            ax.plot(
                grid,
                settled[name],
                marker=m,
                color=c,
                linestyle="--",
                markerfacecolor="none",
                markersize=ms + 3,
                linewidth=1.0,
                label=f"{name}: settled",
            )
    if nominal is not None:
        ax.axvline(nominal, color=COLORS["reference"], linestyle=":", linewidth=1.0, label="nominal")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("rate (-)")
    ax.set_ylim(-0.05, 1.05)
    return ax


def plot_roa(
    vy: Sequence[float],
    gamma: Sequence[float],
    codes: np.ndarray,
    x_ref: Sequence[float],
    *,
    ax: plt.Axes | None = None,
    regions: Mapping[str, np.ndarray] | None = None,
    title: str = "",
    stability: StabilityRegion | None = None,
) -> plt.Axes:
    """Region-of-attraction map in the v_y-gamma plane (absolute m/s, rad/s).

    Filled black dots: success; grey dots: converged to the reference but
    left Delta U / Delta X or used solver fallbacks; red crosses: failed.

    Parameters
    ----------
    vy, gamma : sequence of float
        The grid of initial lateral velocities (m/s) and yaw rates (rad/s).
    codes : ndarray (len(vy), len(gamma)) of int
        Outcome codes of :func:`drift.studies.robustness.roa_codes`.
    x_ref : sequence of float
        Reference state (m/s, rad/s, ...), marked by a square.
    ax : Axes, optional
        Target axes; a new figure is made if omitted.
    regions : mapping label -> ndarray (M, 2), optional
        Closed polygons in absolute coordinates (terminal sets).
    title : str
        Panel title.
    stability : StabilityRegion, optional
        Phase-plane stability region, outlined in green if not empty.

    Returns
    -------
    Axes
    """
    if ax is None:
        _, ax = plt.subplots(figsize=(4.0, 3.8))
    VY, R = np.meshgrid(np.asarray(vy, float), np.asarray(gamma, float), indexing="ij")
    styles = {
        ROA_SUCCESS: dict(marker="o", color="black", label="success"),
        ROA_CONVERGED: dict(marker="o", color="0.65", label="converged, constraints or solves failed"),
        ROA_FAILED: dict(marker="x", color=COLORS["reference"], label="failed"),
    }
    for code, st in styles.items():
        m = codes == code
        if np.any(m):
            ax.plot(VY[m], R[m], linestyle="none", markersize=5, **st)
    for j, (label, poly) in enumerate((regions or {}).items()):
        poly = np.asarray(poly, float)
        ax.plot(
            poly[:, 0],
            poly[:, 1],
            color=("0.35", COLORS["comparison"], "tab:green")[j % 3],
            linestyle=("-", "--", ":")[j % 3],
            label=label,
        )
    if stability is not None and not stability.empty:
        ax.contour(
            stability.vy, stability.r, stability.mask.T.astype(float), levels=[0.5], colors="tab:green", linewidths=1.0
        )
    ax.plot(x_ref[0], x_ref[1], marker="s", color=COLORS["comparison"], linestyle="none", label="equilibrium")
    ax.set_xlabel(STATE_LABELS[0])
    ax.set_ylabel(STATE_LABELS[1])
    if title:
        ax.set_title(title)
    return ax


def figure_uncertainty_cases(runs: Mapping[str, ClosedLoopResult], x_ref: Sequence[float], which: str) -> plt.Figure:
    """Figs. 9/16 (``which="mu"``) or 10/17 (``which="C"``): the three states over time.

    Solid = nominal, dash-dot = minus, dotted = plus (the paper's line styles).

    Parameters
    ----------
    runs : mapping case label -> ClosedLoopResult
        The runs of the labels of :data:`drift.scenarios.PAPER_CASE_LABELS`.
    x_ref : sequence of 3 floats
        Reference state (m/s, rad/s, m/s).
    which : {"mu", "C"}
        Friction cases or air-resistance cases.

    Returns
    -------
    Figure

    Raises
    ------
    ValueError
        An unknown ``which``.
    """
    if which not in CASE_TEXT:
        raise ValueError(f"which must be one of {tuple(CASE_TEXT)}, got {which!r}")
    picked = {text: runs[key] for key, text in CASE_TEXT[which]}
    styles = {
        text: st
        for (_, text), st in zip(
            CASE_TEXT[which],
            (
                {"color": "black", "linestyle": "-"},
                {"color": COLORS["comparison"], "linestyle": "-."},
                {"color": "tab:green", "linestyle": ":", "linewidth": 1.8},
            ),
        )
    }
    fig, axes = plt.subplots(3, 1, figsize=(5.5, 6.5), sharex=True)
    plot_state_evolution(picked, x_ref, styles=styles, axes=axes)
    return fig


def figure_sweep_rates(summary: Mapping, labels: Mapping[str, str], mu_nominal: float) -> plt.Figure:
    """Success and settled rates of every controller against mu (left) and Delta C (right).

    Parameters
    ----------
    summary : mapping
        The record of :func:`drift.studies.robustness.sweep_summary` (``mu_grid``, ``dC_grid``,
        ``success_by_mu``, ``success_by_dC``, ``settled_by_mu``, ``settled_by_dC``).
    labels : mapping controller -> str
        Legend names of the controllers.
    mu_nominal : float
        Nominal friction coefficient (marked).

    Returns
    -------
    Figure
    """
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9.0, 3.4), sharey=True)
    for ax, grid_key, by, xlabel, nominal in (
        (a1, "mu_grid", "mu", r"road friction $\mu$ (-)", mu_nominal),
        (a2, "dC_grid", "dC", r"$\Delta C_x = \Delta C_y$ (-)", 0.0),
    ):
        plot_success_rates(
            summary[grid_key],
            {labels[n]: r for n, r in summary[f"success_by_{by}"].items()},
            ax=ax,
            xlabel=xlabel,
            nominal=nominal,
            settled={labels[n]: r for n, r in summary[f"settled_by_{by}"].items()},
        )
    a2.legend(loc="center left", bbox_to_anchor=(1.02, 0.5), fontsize=7)
    return fig


def figure_regions_of_attraction(
    maps: Mapping[str, tuple],
    regions: Mapping[str, Mapping[str, np.ndarray]],
    titles: Mapping[str, str],
    stability: Mapping[str, StabilityRegion | None] | None = None,
) -> plt.Figure:
    """Regions of attraction of several controllers side by side, one legend below.

    Parameters
    ----------
    maps : mapping controller -> (vy, gamma, codes, x_ref)
        The arguments of :func:`plot_roa` for each panel.
    regions : mapping controller -> mapping label -> polygon
        Terminal sets drawn in each panel.
    titles : mapping controller -> str
        Panel titles.
    stability : mapping controller -> StabilityRegion, optional
        Phase-plane stability region outlined in each panel.

    Returns
    -------
    Figure
    """
    n = len(maps)
    fig, axes = plt.subplots(1, n, figsize=(4.0 * n, 3.8), squeeze=False)
    for ax, (name, (vy, r, codes, x_ref)) in zip(axes[0], maps.items()):
        plot_roa(
            vy,
            r,
            codes,
            x_ref,
            ax=ax,
            regions=regions.get(name),
            title=titles.get(name, name),
            stability=None if stability is None else stability.get(name),
        )
    handles: dict = {}
    for ax in axes[0]:
        for h, label in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(label, h)
    fig.tight_layout()
    fig.legend(handles.values(), handles.keys(), loc="upper center", ncol=4, fontsize=8, bbox_to_anchor=(0.5, 0.0))
    return fig
