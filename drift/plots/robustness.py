"""Figures of the robustness study (Section 4 on): Figs. 9, 10, 16, 17, sweep rates, regions of attraction, from
:mod:`drift.studies.robustness` and :mod:`~drift.studies.sweep`; ``x_ref``, ``ax`` as in :mod:`drift.plots.closed_loop`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib.pyplot as plt
import numpy as np

from ..simulation import ClosedLoopResult
from ..studies.robustness import ROA_CONVERGED, ROA_FAILED, ROA_SUCCESS
from ..vehicle.phase_plane import StabilityRegion
from .closed_loop import STATE_LABELS, ellipse_projection, plot_state_evolution
from .style import COLORS

__all__ = [
    "CASE_TEXT",
    "plot_success_rates",
    "plot_roa",
    "figure_uncertainty_cases",
    "figure_variant_cases",
    "figure_sweep_rates",
    "figure_regions_of_attraction",
    "terminal_outline",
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
    bins: Mapping[str, Sequence[Mapping]],
    *,
    ax: plt.Axes | None = None,
    xlabel: str = "",
    nominal: float | None = None,
) -> plt.Axes:
    """Rate in each bin of a swept parameter with its 95 % Wilson interval, one series per controller.

    Parameters
    ----------
    bins : mapping controller -> sequence of dict
        :func:`drift.studies.rates.binned_rates` of each controller; the series are offset slightly along x.
    ax : Axes, optional
    xlabel : str, the swept parameter's label
    nominal : float, optional, the nominal value, marked by a dotted line
    """
    if ax is None:
        _, ax = plt.subplots(figsize=(4.5, 3.4))
    markers = ("o", "s", "^", "D", "v", "P")
    colors = ("black", COLORS["comparison"], "tab:green", "tab:orange", "tab:purple", "tab:brown")
    n = max(len(bins), 1)
    for i, (name, rows) in enumerate(bins.items()):
        rows = [r for r in rows if r["n"] > 0]
        if not rows:
            continue
        width = rows[0]["high_edge"] - rows[0]["low_edge"]
        x = np.array([r["centre"] for r in rows]) + (i - (n - 1) / 2) * 0.5 * width / n
        rate = np.array([r["rate"] for r in rows], dtype=float)
        err = np.array([[r["rate"] - r["low"] for r in rows], [r["high"] - r["rate"] for r in rows]], dtype=float)
        ax.errorbar(
            x,
            rate,
            yerr=err,
            marker=markers[i % 6],
            color=colors[i % 6],
            linestyle="-",
            markersize=5,
            capsize=2,
            linewidth=1.0,
            label=name,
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
    """Region-of-attraction map in the v_y-gamma plane: black dots success, grey converged with failures, red x failed.

    Parameters
    ----------
    vy, gamma : sequence of float
        Grid of initial lateral velocities (m/s) and yaw rates (rad/s).
    codes : ndarray (len(vy), len(gamma)) of int
        From :func:`drift.studies.robustness.roa_codes`.
    x_ref : sequence of float, marked by a square
    ax : Axes, optional
    regions : mapping label -> ndarray (M, 2), optional
        Closed polygons (terminal sets) in absolute coordinates.
    title : str
    stability : StabilityRegion, optional, outlined in green if not empty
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
    """Figs. 9/16 (``which="mu"``) or 10/17 (``"C"``): the states over time, nominal solid, minus dash-dot, plus dotted.

    Parameters
    ----------
    runs : mapping case label -> ClosedLoopResult
        The runs of the labels of :data:`CASE_TEXT`.
    x_ref : sequence of 3 floats
    which : {"mu", "C"}; another value raises ValueError
    """
    if which not in CASE_TEXT:
        raise ValueError(f"which must be one of {tuple(CASE_TEXT)}, got {which!r}")
    picked = {text: runs[key] for key, text in CASE_TEXT[which]}
    fig, axes = plt.subplots(3, 1, figsize=(5.5, 6.5), sharex=True)
    plot_state_evolution(picked, x_ref, styles=_case_styles(which), axes=axes)
    return fig


def _case_styles(which: str) -> dict[str, dict]:
    return {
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


def figure_variant_cases(
    runs: Mapping[str, Mapping[str, ClosedLoopResult]],
    titles: Mapping[str, str],
    x_ref: Sequence[float],
    which: str,
) -> plt.Figure:
    """Figs. 9/16 or 10/17 for several controller variants, one column each, on shared axes.

    Raises :class:`ValueError` for another ``which`` or a variant of ``titles`` without runs.

    Parameters
    ----------
    runs : mapping variant -> mapping case label -> ClosedLoopResult
    titles : mapping variant -> str, the column titles, in column order
    x_ref : sequence of 3 floats
    which : {"mu", "C"}
    """
    if which not in CASE_TEXT:
        raise ValueError(f"which must be one of {tuple(CASE_TEXT)}, got {which!r}")
    missing = [v for v in titles if v not in runs]
    if missing:
        raise ValueError(f"no runs for the variants {missing}")
    fig, axes = plt.subplots(3, len(titles), figsize=(4.6 * len(titles), 6.5), sharex=True, sharey="row", squeeze=False)
    for col, (variant, title) in enumerate(titles.items()):
        picked = {text: runs[variant][key] for key, text in CASE_TEXT[which]}
        plot_state_evolution(picked, x_ref, styles=_case_styles(which), axes=axes[:, col])
        axes[0, col].set_title(title)
        if col:
            for ax in axes[:, col]:
                ax.set_ylabel("")
    return fig


def figure_sweep_rates(
    summary: Mapping, labels: Mapping[str, str], mu_nominal: float, outcome: str = "success"
) -> plt.Figure:
    """Rates of ``outcome`` of every controller in bins of mu (left) and Delta C (right), with 95 % intervals.

    Parameters
    ----------
    summary : mapping
        :func:`drift.studies.robustness.sweep_summary` (``<outcome>_by_mu``, ``<outcome>_by_dC``).
    labels : mapping controller -> str
        Legend names, in legend order; other controllers are left out.
    mu_nominal : float
    outcome : {"success", "stabilized", "settled"}
    """
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9.5, 3.6), sharey=True)
    for ax, by, xlabel, nominal in (
        (a1, "mu", r"road friction $\mu$ of the plant (-)", mu_nominal),
        (a2, "dC", r"$\Delta C_x = \Delta C_y$ of the plant (-)", 0.0),
    ):
        rows = summary[f"{outcome}_by_{by}"]
        plot_success_rates(
            {lab: rows[n] for n, lab in labels.items() if n in rows}, ax=ax, xlabel=xlabel, nominal=nominal
        )
    a1.set_ylabel(f"{outcome} rate (-)")
    a2.set_ylabel("")
    a2.legend(loc="center left", bbox_to_anchor=(1.02, 0.5), fontsize=7)
    return fig


def figure_regions_of_attraction(
    maps: Mapping[str, tuple],
    regions: Mapping[str, Mapping[str, np.ndarray]],
    titles: Mapping[str, str],
    stability: Mapping[str, StabilityRegion | None] | None = None,
) -> plt.Figure:
    """Regions of attraction of several controllers, three panels a row, one legend below.

    Parameters
    ----------
    maps : mapping controller -> (vy, gamma, codes, x_ref)
        The arguments of :func:`plot_roa` of each panel.
    regions : mapping controller -> mapping label -> polygon
    titles : mapping controller -> str
    stability : mapping controller -> StabilityRegion, optional
    """
    n = len(maps)
    ncol = min(n, 3)
    nrow = -(-n // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.0 * ncol, 3.8 * nrow), squeeze=False)
    flat = list(axes.ravel())
    for ax in flat[n:]:
        ax.set_visible(False)
    for ax, (name, (vy, r, codes, x_ref)) in zip(flat, maps.items()):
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
    for ax in flat[:n]:
        for h, label in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(label, h)
    fig.tight_layout()
    fig.legend(handles.values(), handles.keys(), loc="upper center", ncol=4, fontsize=8, bbox_to_anchor=(0.5, 0.0))
    return fig


def terminal_outline(controller: object, x_ref: Sequence[float]) -> tuple[str, np.ndarray] | None:
    """(legend label, closed polygon (n, 2)) of a controller's terminal set projected on (v_y, gamma), or None.

    The controller is unwrapped through ``inner`` (offset-free) and ``reference`` (a real-time path) until it has an
    NMPC's terminal ellipsoid (24) (``terminal.P``, ``alpha``) or a Koopman-MPC's terminal polytope X_f (33f)
    (``terminal_set``); None for one without (the LQR).

    Parameters
    ----------
    controller : object, a controller of :mod:`drift.scenarios.specs`
    x_ref : sequence of 3 floats
        State (m/s, rad/s, m/s) the set is centred on; an offset-free variant moves it to its target.
    """
    centre = np.asarray(x_ref, dtype=float)[:2]
    seen = controller
    for _ in range(4):
        terminal = getattr(seen, "terminal", None)
        if terminal is not None and getattr(seen, "alpha", None) is not None:
            return (
                rf"terminal region $\Omega$, $\alpha$ = {seen.alpha:.4g} (projection)",
                ellipse_projection(terminal.P, seen.alpha, center=centre),
            )
        polytope = getattr(seen, "terminal_set", None)
        if polytope is not None:
            xf = polytope.vertices_2d((0, 1)) + centre
            return r"terminal set $X_f$ (projection)", np.vstack([xf, xf[:1]])
        seen = getattr(seen, "inner", None) or getattr(seen, "reference", None)
        if seen is None:
            return None
    return None
