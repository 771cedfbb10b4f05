"""Figures of Section 2: tire curves, equilibria (Fig. 2) and phase planes (Fig. 3); degrees on the axes only.

The paper's colours tell the two unstable branches apart (its text: "a blue square and a black square" at delta_f = 0,
two mirror-image equilibria of one kind): ``color_by="branch"`` (default) draws the stable equilibrium red, gamma^eq > 0
blue and gamma^eq < 0 black; ``color_by="kind"`` colours by kind (saddle blue, unstable black).
"""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ..vehicle.equilibria import Equilibrium
from ..vehicle.params import VehicleParams
from ..vehicle.phase_plane import PhaseTrajectories, StabilityRegion
from ..vehicle.tire import front_lateral_force, peak_slip_angle, rear_lateral_force
from .style import COLORS

__all__ = [
    "MARKERS",
    "BRANCH_MARKERS",
    "marker_group",
    "figure_tire_curves",
    "figure_equilibria",
    "plot_equilibrium_markers",
    "plot_phase_portrait",
    "figure_phase_portraits",
    "label_panel",
]

MARKERS = {
    "stable": dict(marker="o", color=COLORS["stable"], mfc=COLORS["stable"], ms=7, ls="none"),
    "saddle": dict(marker="s", color=COLORS["saddle"], mfc=COLORS["saddle"], ms=6, ls="none"),
    "unstable": dict(marker="s", color=COLORS["unstable"], mfc=COLORS["unstable"], ms=6, ls="none"),
}
"""Markers by equilibrium kind (``color_by="kind"``)."""

BRANCH_MARKERS = {
    "stable": MARKERS["stable"],
    "gamma > 0": dict(marker="s", color=COLORS["saddle"], mfc=COLORS["saddle"], ms=6, ls="none"),
    "gamma < 0": dict(marker="s", color=COLORS["unstable"], mfc=COLORS["unstable"], ms=6, ls="none"),
}
"""Markers of the paper's figures (``color_by="branch"``)."""


def marker_group(e: Equilibrium, color_by: str = "branch") -> tuple[str, str]:
    """Key of :data:`BRANCH_MARKERS` or :data:`MARKERS`, and legend label, of an equilibrium.

    Parameters
    ----------
    e : Equilibrium
    color_by : {"branch", "kind"}
        Module docstring; another value raises ValueError.
    """
    if color_by == "kind":
        return e.kind, e.kind
    if color_by != "branch":
        raise ValueError(f"color_by must be 'branch' or 'kind', got {color_by!r}")
    if e.kind == "stable":
        return "stable", "stable"
    key = "gamma > 0" if e.x[1] > 0 else "gamma < 0"
    return key, f"{e.kind}, $\\gamma^{{eq}}$ {key[-3:]}"


def _style(key: str, color_by: str) -> dict:
    return dict((MARKERS if color_by == "kind" else BRANCH_MARKERS)[key])


_LINESTYLES = {"none": "-", "scale": "--", "clip": ":"}


def label_panel(ax: plt.Axes, letter: str) -> None:
    """Put the panel letter in the upper left corner, as in the paper.

    Parameters
    ----------
    ax : Axes
    letter : str
    """
    ax.text(-0.12, 1.04, f"({letter})", transform=ax.transAxes, fontweight="bold", va="bottom")


def figure_tire_curves(
    p: VehicleParams, Fxr_values: Sequence[float] = (2000.0, 4000.0, 5500.0), alpha_max: float = np.deg2rad(15.0)
) -> plt.Figure:
    """Tire curves of eq. (2): F_yf(alpha_f) (panel A) and F_yr(alpha_r) for each reading of (4c) (panel B).

    Parameters
    ----------
    p : VehicleParams
    Fxr_values : sequence of float (N), the rear curves' drive forces F_xr
    alpha_max : float (rad), the largest slip angle, default 15 deg
    """
    alpha = np.linspace(-alpha_max, alpha_max, 601)
    fig, (ax_f, ax_r) = plt.subplots(1, 2, figsize=(7.2, 2.9), sharey=True)
    a_pk = peak_slip_angle(p.B_sf, p.C_sf)
    ax_f.plot(np.rad2deg(alpha), front_lateral_force(alpha, p), color="black", label="$F_{yf}$, eq. (2a)")
    for s in (-1, 1):
        ax_f.axvline(np.rad2deg(s * a_pk), color="0.5", lw=0.8, ls="--")
    ax_f.axhline(p.Fyf_max, color=COLORS["constraint"], lw=0.8, ls="--", label=r"$\pm\mu F_{zf}$, eq. (4a)")
    ax_f.axhline(-p.Fyf_max, color=COLORS["constraint"], lw=0.8, ls="--")
    ax_f.plot([], [], color="0.5", lw=0.8, ls="--", label="peak slip angle")
    ax_f.set(xlabel=r"front slip angle $\alpha_f$ (deg)", ylabel="lateral force (N)", title="front tire")
    ax_f.legend(loc="upper right", fontsize=7)
    ax_r.plot(np.rad2deg(alpha), rear_lateral_force(alpha, 0.0, p, "none"), color="black", lw=1.2)
    colors = plt.cm.viridis(np.linspace(0.15, 0.8, len(Fxr_values)))
    for c, Fxr in zip(colors, Fxr_values):
        for reading in ("scale", "clip"):
            ax_r.plot(
                np.rad2deg(alpha), rear_lateral_force(alpha, Fxr, p, reading), color=c, ls=_LINESTYLES[reading], lw=1.1
            )
    handles = [Line2D([], [], color="black", label="reading 'none' (any $F_{xr}$)")]
    handles += [Line2D([], [], color="0.3", ls=_LINESTYLES[r], label=f"reading '{r}'") for r in ("scale", "clip")]
    handles += [Line2D([], [], color=c, label=f"$F_{{xr}}$ = {Fxr:.0f} N") for c, Fxr in zip(colors, Fxr_values)]
    ax_r.legend(handles=handles, loc="upper right", fontsize=6.5)
    ax_r.set(xlabel=r"rear slip angle $\alpha_r$ (deg)", title="rear tire, eq. (2b) with (4c)")
    label_panel(ax_f, "A")
    label_panel(ax_r, "B")
    fig.tight_layout()
    return fig


def plot_equilibrium_markers(
    equilibria: Sequence[Equilibrium],
    *,
    ax: plt.Axes | None = None,
    label: bool = True,
    hollow: bool = False,
    suffix: str = "",
    color_by: str = "branch",
) -> plt.Axes:
    """Draw equilibria at (v_y^eq, gamma^eq) with the Fig. 2 markers; raises as :func:`marker_group`.

    Parameters
    ----------
    equilibria : sequence of Equilibrium
    ax : Axes, optional
    label : bool
        One legend entry per marker group. Default: True.
    hollow : bool
        Open markers, for roots of (1) with the front tire past its peak. Default: False.
    suffix : str, appended to the legend labels
    color_by : {"branch", "kind"}
    """
    if ax is None:
        _, ax = plt.subplots(figsize=(5.0, 4.0))
    seen: set[str] = set()
    for e in equilibria:
        key, text = marker_group(e, color_by)
        kw = _style(key, color_by)
        if hollow:
            kw.update(mfc="white", mew=1.5, mec=kw["color"])
        else:
            kw.update(mec="white", mew=0.6)
        if label and key not in seen:
            kw["label"] = f"{text}{suffix}"
            seen.add(key)
        ax.plot(e.x[0], e.x[1], zorder=5, **kw)
    return ax


def figure_equilibria(equilibria: Sequence[Equilibrium], color_by: str = "branch") -> plt.Figure:
    """Fig. 2: gamma^eq (A) and v_y^eq (B) against delta_f^eq, with the paper's markers; raises as :func:`marker_group`.

    Parameters
    ----------
    equilibria : sequence of Equilibrium
        E.g. :func:`drift.vehicle.equilibria.equilibrium_sweep` at one v_x.
    color_by : {"branch", "kind"}
    """
    fig, axes = plt.subplots(1, 2, figsize=(7.2, 2.9))
    groups: dict[str, tuple[str, list[Equilibrium]]] = {}
    for e in equilibria:
        key, text = marker_group(e, color_by)
        groups.setdefault(key, (text, []))[1].append(e)
    for ax, idx, ylabel in (
        (axes[0], 1, r"yaw rate $\gamma^{eq}$ (rad/s)"),
        (axes[1], 0, r"lateral velocity $v_y^{eq}$ (m/s)"),
    ):
        for key, (text, sel) in groups.items():
            ax.plot([np.rad2deg(e.delta) for e in sel], [e.x[idx] for e in sel], label=text, **_style(key, color_by))
        ax.set(xlabel=r"steering angle $\delta_f^{eq}$ (deg)", ylabel=ylabel)
        ax.set_xticks(np.arange(-8, 9, 2))
    vx = equilibria[0].x[2] if equilibria else float("nan")
    axes[1].legend(loc="upper left", fontsize=7, frameon=True, framealpha=0.8)
    fig.suptitle(f"Equilibria of eq. (7), $v_x^{{eq}}$ = {vx:g} m/s", fontsize=9)
    label_panel(axes[0], "A")
    label_panel(axes[1], "B")
    fig.tight_layout()
    return fig


def plot_phase_portrait(
    trajectories: PhaseTrajectories,
    equilibria: Sequence[Equilibrium],
    *,
    ax: plt.Axes | None = None,
    region: StabilityRegion | None = None,
    window: Sequence[float] | None = None,
    legend: bool = True,
    past_peak: Sequence[Equilibrium] = (),
    color_by: str = "branch",
    title: str | None = None,
) -> plt.Axes:
    """One panel of Fig. 3: grey trajectories, black initial states, equilibria, the stability region in red.

    Parameters
    ----------
    trajectories : PhaseTrajectories
    equilibria : sequence of Equilibrium
    ax : Axes, optional
    region : StabilityRegion, optional
    window : (vy_min, vy_max, r_min, r_max), optional, axis limits (m/s, rad/s)
    legend : bool
    past_peak : sequence of Equilibrium
        Roots of (1) with the front tire past its peak, open markers.
    color_by : {"branch", "kind"}, as in :func:`marker_group`
    title : str, optional, default the steering angle
    """
    if ax is None:
        _, ax = plt.subplots(figsize=(3.6, 3.6))
    if region is not None and region.mask.any():
        ax.contourf(
            region.vy,
            region.r,
            region.mask.T.astype(float),
            levels=[0.5, 1.5],
            colors=[COLORS["stable"]],
            alpha=0.25,
            zorder=0,
        )
    for j in range(trajectories.states.shape[1]):
        z = trajectories.trajectory(j)
        ax.plot(z[:, 0], z[:, 1], color="0.55", lw=0.7, zorder=1)
    z0 = trajectories.states[0]
    ax.plot(z0[:, 0], z0[:, 1], "o", color="black", ms=2.5, zorder=2)
    plot_equilibrium_markers(equilibria, ax=ax, label=legend, color_by=color_by)
    plot_equilibrium_markers(
        past_peak, ax=ax, label=legend, hollow=True, suffix=", front tire past peak", color_by=color_by
    )
    if window is not None:
        ax.set_xlim(window[0], window[1])
        ax.set_ylim(window[2], window[3])
    ax.set(
        xlabel=r"lateral velocity $v_y$ (m/s)",
        ylabel=r"yaw rate $\gamma$ (rad/s)",
        title=rf"$\delta_f$ = {np.rad2deg(trajectories.delta):g}°" if title is None else title,
    )
    if legend:
        handles, _ = ax.get_legend_handles_labels()
        handles = [
            Line2D([], [], color="0.55", lw=0.7, label="trajectory"),
            Line2D([], [], marker="o", color="black", ms=2.5, ls="none", label="initial state"),
        ] + handles
        if region is not None and region.mask.any():
            handles.append(Patch(color=COLORS["stable"], alpha=0.25, label="stability region"))
        ax.legend(handles=handles, loc="lower left", fontsize=6.5, frameon=True, framealpha=0.85)
    return ax


def figure_phase_portraits(
    trajectories: Sequence[PhaseTrajectories],
    equilibria: Sequence[Sequence[Equilibrium]],
    regions: Sequence[StabilityRegion | None],
    *,
    past_peak: Sequence[Sequence[Equilibrium]] | None = None,
    window: Sequence[float] | None = None,
    legend_panels: Sequence[int] = (0, -1),
    titles: Sequence[str] | None = None,
    share_y: bool = False,
) -> plt.Figure:
    """Fig. 3: phase portraits in one row, panels lettered A, B, C, ...

    Raises :class:`ValueError` if the per-panel sequences differ in length.

    Parameters
    ----------
    trajectories : sequence of PhaseTrajectories
    equilibria : sequence of sequences of Equilibrium
    regions : sequence of StabilityRegion or None
    past_peak : sequence of sequences of Equilibrium, optional
    window : (vy_min, vy_max, r_min, r_max), optional, axis limits of every panel (m/s, rad/s)
    legend_panels : sequence of int, panels with a legend, default the first and the last
    titles : sequence of str, optional
    share_y : bool, share the gamma axis, default False
    """
    n = len(trajectories)
    if not (len(equilibria) == len(regions) == n) or (past_peak is not None and len(past_peak) != n):
        raise ValueError(
            f"one trajectory set, equilibrium list and region per panel: got {n}, {len(equilibria)}, {len(regions)}"
        )
    fig, axes = plt.subplots(1, n, figsize=(3.5 * n + 0.2, 3.6), sharey=share_y, squeeze=False)
    legends = {i % n for i in legend_panels}
    for i, ax in enumerate(axes[0]):
        plot_phase_portrait(
            trajectories[i],
            equilibria[i],
            ax=ax,
            region=regions[i],
            window=window,
            legend=i in legends,
            past_peak=() if past_peak is None else past_peak[i],
            title=None if titles is None else titles[i],
        )
        if share_y and i:
            ax.set_ylabel("")
        label_panel(ax, "ABCDEFGH"[i])
    fig.tight_layout()
    return fig
