"""Figures of Section 2: tire curves, equilibria (Fig. 2) and phase planes (Fig. 3).

Plotting only; every number comes from :mod:`drift.tire`,
:mod:`drift.equilibria` and :mod:`drift.phase_plane`.  Degrees appear on the
axes, the library values are in rad.

Markers.  The paper draws the stable equilibrium as a red circle and the
unstable ones as blue or black squares.  Its text shows what the two square
colours mean: Fig. 3A (delta_f = 0) has "a blue square and a black square",
the two mirror-image unstable equilibria, which are of the same kind; and
outside [-3, 3] deg the single equilibrium is "a blue square or a black
square".  The colours therefore distinguish the two unstable *branches*:
``color_by="branch"`` (default) draws the branch with gamma^eq > 0 in blue
and the branch with gamma^eq < 0 in black.  ``color_by="kind"`` colours by
:attr:`drift.equilibria.Equilibrium.kind` instead (saddle blue, unstable
black).
"""

from __future__ import annotations

from typing import Sequence

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from .equilibria import Equilibrium
from .params import VehicleParams
from .phase_plane import PhaseTrajectories, StabilityRegion
from .plotting import COLORS
from .tire import front_lateral_force, peak_slip_angle, rear_lateral_force

__all__ = [
    "MARKERS",
    "BRANCH_MARKERS",
    "marker_group",
    "plot_tire_curves",
    "plot_equilibria",
    "plot_equilibrium_markers",
    "plot_phase_plane",
    "label_panel",
    "figure_preview",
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
"""Markers of the paper's figures (``color_by="branch"``): red circle, blue and black squares."""


def marker_group(e: Equilibrium, color_by: str = "branch") -> tuple[str, str]:
    """Marker key and legend label of an equilibrium for ``color_by`` = "branch" or "kind"."""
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
    """Put the panel letter (A, B, C) in the upper left corner, as in the paper."""
    ax.text(-0.12, 1.04, f"({letter})", transform=ax.transAxes, fontweight="bold", va="bottom")


def plot_tire_curves(p: VehicleParams, Fxr_values: Sequence[float] = (2000.0, 4000.0, 5500.0),
                     alpha_max: float = np.deg2rad(15.0)) -> plt.Figure:
    """Tire curves of eq. (2): F_yf(alpha_f) and F_yr(alpha_r) for each reading of (4c).

    Parameters
    ----------
    p : VehicleParams
        Tire parameters (Table 1).
    Fxr_values : sequence of float
        Rear drive forces F_xr (N) for the rear curves.
    alpha_max : float
        Largest slip angle plotted (rad).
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
            ax_r.plot(np.rad2deg(alpha), rear_lateral_force(alpha, Fxr, p, reading), color=c,
                      ls=_LINESTYLES[reading], lw=1.1)
    handles = [Line2D([], [], color="black", label="reading 'none' (any $F_{xr}$)")]
    handles += [Line2D([], [], color="0.3", ls=_LINESTYLES[r], label=f"reading '{r}'") for r in ("scale", "clip")]
    handles += [Line2D([], [], color=c, label=f"$F_{{xr}}$ = {Fxr:.0f} N") for c, Fxr in zip(colors, Fxr_values)]
    ax_r.legend(handles=handles, loc="upper right", fontsize=6.5)
    ax_r.set(xlabel=r"rear slip angle $\alpha_r$ (deg)", title="rear tire, eq. (2b) with (4c)")
    label_panel(ax_f, "A")
    label_panel(ax_r, "B")
    fig.tight_layout()
    return fig


def plot_equilibrium_markers(ax: plt.Axes, equilibria: Sequence[Equilibrium], label: bool = True,
                             hollow: bool = False, suffix: str = "", color_by: str = "branch") -> None:
    """Draw equilibria in the v_y-gamma plane with the Fig. 2 markers.

    ``hollow=True`` draws open markers (used for roots of eq. (1) with the
    front tire past its peak, which are not equilibria of system (6)).
    """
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


def plot_equilibria(equilibria: Sequence[Equilibrium], color_by: str = "branch") -> plt.Figure:
    """Fig. 2: A, gamma^eq vs delta_f; B, v_y^eq vs delta_f, with the paper's markers."""
    fig, axes = plt.subplots(1, 2, figsize=(7.2, 2.9))
    groups: dict[str, tuple[str, list[Equilibrium]]] = {}
    for e in equilibria:
        key, text = marker_group(e, color_by)
        groups.setdefault(key, (text, []))[1].append(e)
    for ax, idx, ylabel in ((axes[0], 1, r"yaw rate $\gamma^{eq}$ (rad/s)"),
                            (axes[1], 0, r"lateral velocity $v_y^{eq}$ (m/s)")):
        for key, (text, sel) in groups.items():
            ax.plot([np.rad2deg(e.delta) for e in sel], [e.x[idx] for e in sel], label=text,
                    **_style(key, color_by))
        ax.set(xlabel=r"steering angle $\delta_f^{eq}$ (deg)", ylabel=ylabel)
        ax.set_xticks(np.arange(-8, 9, 2))
    vx = equilibria[0].x[2] if equilibria else float("nan")
    axes[1].legend(loc="upper left", fontsize=7, frameon=True, framealpha=0.8)
    fig.suptitle(f"Equilibria of eq. (7), $v_x^{{eq}}$ = {vx:g} m/s", fontsize=9)
    label_panel(axes[0], "A")
    label_panel(axes[1], "B")
    fig.tight_layout()
    return fig


def plot_phase_plane(ax: plt.Axes, trajectories: PhaseTrajectories, equilibria: Sequence[Equilibrium],
                     region: StabilityRegion | None = None, window: Sequence[float] | None = None,
                     legend: bool = True, past_peak: Sequence[Equilibrium] = (),
                     color_by: str = "branch") -> None:
    """One panel of Fig. 3: grey trajectories, black initial dots, equilibria, red region.

    Parameters
    ----------
    ax : matplotlib Axes
        Target axes.
    trajectories : PhaseTrajectories
        From :func:`drift.phase_plane.phase_trajectories`.
    equilibria : sequence of Equilibrium
        Drawn with the Fig. 2 markers.
    region : StabilityRegion, optional
        Shaded in red where ``mask`` is True.
    window : (vy_min, vy_max, r_min, r_max), optional
        Axis limits (m/s, rad/s).
    legend : bool
        Draw a legend.
    past_peak : sequence of Equilibrium
        Roots of eq. (1) with the front tire past its peak (``front_branch="any"``
        only), drawn with open markers.
    color_by : {"branch", "kind"}
        Marker colours, see the module docstring.
    """
    if region is not None and region.mask.any():
        ax.contourf(region.vy, region.r, region.mask.T.astype(float), levels=[0.5, 1.5],
                    colors=[COLORS["stable"]], alpha=0.25, zorder=0)
    for j in range(trajectories.states.shape[1]):
        z = trajectories.trajectory(j)
        ax.plot(z[:, 0], z[:, 1], color="0.55", lw=0.7, zorder=1)
    z0 = trajectories.states[0]
    ax.plot(z0[:, 0], z0[:, 1], "o", color="black", ms=2.5, zorder=2)
    plot_equilibrium_markers(ax, equilibria, label=legend, color_by=color_by)
    plot_equilibrium_markers(ax, past_peak, label=legend, hollow=True, suffix=", front tire past peak",
                             color_by=color_by)
    if window is not None:
        ax.set_xlim(window[0], window[1])
        ax.set_ylim(window[2], window[3])
    ax.set(xlabel=r"lateral velocity $v_y$ (m/s)", ylabel=r"yaw rate $\gamma$ (rad/s)",
           title=rf"$\delta_f$ = {np.rad2deg(trajectories.delta):g}°")
    if legend:
        handles, _ = ax.get_legend_handles_labels()
        handles = [Line2D([], [], color="0.55", lw=0.7, label="trajectory"),
                   Line2D([], [], marker="o", color="black", ms=2.5, ls="none", label="initial state")] + handles
        if region is not None and region.mask.any():
            handles.append(Patch(color=COLORS["stable"], alpha=0.25, label="stability region"))
        ax.legend(handles=handles, loc="lower left", fontsize=6.5, frameon=True, framealpha=0.85)


def figure_preview(fig: plt.Figure, dpi: int = 60):
    """A small PNG of ``fig`` for display in a notebook (IPython ``Image``), without metadata.

    The saved figures (:func:`drift.plotting.save_figure`) keep full resolution;
    the preview keeps the notebooks small.  The figure is closed.
    """
    import io

    from IPython.display import Image

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None}, bbox_inches="tight")
    plt.close(fig)
    return Image(data=buf.getvalue())
