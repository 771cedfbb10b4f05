"""Plots of closed-loop runs: states over time, the v_y-gamma plane, inputs (Figs. 4-7, 9, 10, 12-18).

``runs`` maps labels to ClosedLoopResult, in legend order, drawn in the paper's convention: the first solid black
(the proposed controller), the second blue dash-dot (the comparison), further ones dotted or dashed, the reference
``x_ref`` (3 floats, m/s, rad/s, m/s) red dashed; ``styles`` overrides it (:func:`run_styles`), e.g.
``{"mu-0.05": {"color": "k", "linestyle": "-."}}``. ``ax`` or ``axes`` are the targets, a new figure if omitted.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib.pyplot as plt
import numpy as np

from ..simulation import ClosedLoopResult
from ..vehicle.constraints import Box
from .style import COLORS, REFERENCE_LINE

__all__ = [
    "DEFAULT_STYLES",
    "STATE_LABELS",
    "INPUT_LABELS",
    "run_styles",
    "ellipse_projection",
    "plot_state",
    "plot_state_evolution",
    "plot_phase_plane",
    "plot_inputs",
    "plot_terminal_regions",
    "figure_states_and_inputs",
    "figure_disturbance_rejection",
]

DEFAULT_STYLES: tuple[dict, ...] = (
    {"color": COLORS["proposed"], "linestyle": "-"},
    {"color": COLORS["comparison"], "linestyle": "-."},
    {"color": "tab:green", "linestyle": ":"},
    {"color": "tab:orange", "linestyle": "--"},
    {"color": "tab:purple", "linestyle": (0, (5, 1, 1, 1, 1, 1))},
)
"""Line styles given to the runs in order."""

STATE_LABELS = (r"$v_y$ (m/s)", r"$\gamma$ (rad/s)", r"$v_x$ (m/s)")
"""Axis labels of the states [v_y, gamma, v_x]."""

INPUT_LABELS = (r"$F_{yf}$ (N)", r"$F_{xr}$ (N)")
"""Axis labels of the inputs [F_yf, F_xr]."""


def run_styles(labels: Sequence[str], styles: Mapping[str, dict] | None = None) -> dict[str, dict]:
    """Line style of each run: :data:`DEFAULT_STYLES` in order, with ``styles[label]`` merged over it.

    Raises :class:`ValueError` if ``styles`` names a run that is not plotted.

    Parameters
    ----------
    labels : sequence of str
    styles : mapping label -> dict of ``Axes.plot`` keywords, optional
    """
    styles = {} if styles is None else dict(styles)
    unknown = set(styles) - set(labels)
    if unknown:
        raise ValueError(f"styles name runs that are not plotted: {sorted(unknown)}")
    out = {}
    for i, label in enumerate(labels):
        base = dict(DEFAULT_STYLES[i % len(DEFAULT_STYLES)])
        base.update(styles.get(label, {}))
        out[label] = base
    return out


def _check_runs(runs: Mapping[str, ClosedLoopResult]) -> None:
    if len(runs) == 0:
        raise ValueError("runs is empty: nothing to plot")
    for label, run in runs.items():
        if not isinstance(run, ClosedLoopResult):
            raise ValueError(f"run {label!r} is a {type(run).__name__}, not a ClosedLoopResult")
        if run.system is None:
            raise ValueError(f"run {label!r} has no system; absolute states need its reference")


def ellipse_projection(
    P: np.ndarray,
    level: float,
    dims: tuple[int, int] = (0, 1),
    center: Sequence[float] | None = None,
    n_points: int = 200,
) -> np.ndarray:
    """Closed polygon (n_points + 1, 2) of the projection of {dx : dx'P dx <= level} on the coordinates ``dims``.

    The projection is {z : z'Mz <= level} with M = ((P^-1)[dims, dims])^-1, e.g. the terminal region (24) in Fig. 7.
    Raises :class:`ValueError` unless ``P`` is square and positive definite and ``level`` > 0.

    Parameters
    ----------
    P : ndarray (n, n)
    level : float
    dims : pair of int
    center : 2 floats, optional, offset of the polygon, e.g. x_ref[:2] for absolute states
    n_points : int
    """
    P = np.asarray(P, dtype=float)
    if P.ndim != 2 or P.shape[0] != P.shape[1]:
        raise ValueError(f"P must be a square matrix, got shape {P.shape}")
    if not level > 0:
        raise ValueError(f"ellipsoid level must be > 0, got {level!r}")
    eig = np.linalg.eigvalsh(0.5 * (P + P.T))
    if eig[0] <= 0:
        raise ValueError(f"P must be positive definite, smallest eigenvalue {eig[0]:.6g}")
    idx = list(dims)
    S = np.linalg.inv(P)[np.ix_(idx, idx)]  # shape matrix of the projected ellipse, z' S^-1 z <= level
    L = np.linalg.cholesky(S)
    th = np.linspace(0.0, 2.0 * np.pi, n_points + 1)
    pts = np.sqrt(level) * (L @ np.vstack([np.cos(th), np.sin(th)])).T
    if center is not None:
        pts = pts + np.asarray(center, dtype=float).reshape(2)
    return pts


def plot_state(
    runs: Mapping[str, ClosedLoopResult],
    x_ref: Sequence[float],
    index: int,
    *,
    ax: plt.Axes | None = None,
    styles: Mapping[str, dict] | None = None,
    legend: bool = True,
    shade: tuple[float, float] | None = None,
) -> plt.Axes:
    """One state over time per run, with the reference (Figs. 4-6); a run that stopped early ends in an ``x``.

    Parameters
    ----------
    runs, x_ref, styles, ax
        Module docstring.
    index : {0, 1, 2}, for v_y, gamma or v_x
    legend : bool
    shade : (float, float), optional
        Time interval (s) shaded grey, e.g. where the disturbance (47) acts.
    """
    _check_runs(runs)
    if index not in (0, 1, 2):
        raise ValueError(f"state index must be 0, 1 or 2, got {index!r}")
    x_ref = np.asarray(x_ref, dtype=float).reshape(3)
    if ax is None:
        _, ax = plt.subplots(figsize=(5.0, 2.8))
    st = run_styles(list(runs), styles)
    t_end = 0.0
    for label, run in runs.items():
        ax.plot(run.t, run.x[:, index], label=label, **st[label])
        if run.terminated:
            ax.plot(run.t[-1], run.x[-1, index], marker="x", color=st[label].get("color", "k"), linestyle="none")
        t_end = max(t_end, float(run.t[-1]))
    ax.plot([0.0, t_end], [x_ref[index]] * 2, label="reference", **REFERENCE_LINE)
    if shade is not None:
        ax.axvspan(shade[0], shade[1], color="0.85", zorder=0)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(STATE_LABELS[index])
    ax.set_xlim(0.0, t_end)
    if legend:
        ax.legend(loc="best")
    return ax


def plot_state_evolution(
    runs: Mapping[str, ClosedLoopResult],
    x_ref: Sequence[float],
    *,
    styles: Mapping[str, dict] | None = None,
    axes: Sequence[plt.Axes] | None = None,
    shade: tuple[float, float] | None = None,
) -> Sequence[plt.Axes]:
    """The three states over time, one per axis, with the reference (Figs. 4-6, 9, 10, 12-14).

    Parameters
    ----------
    runs, x_ref, styles
        Module docstring.
    axes : sequence of 3 Axes, optional
        E.g. of three figures (Figs. 4, 5, 6). Default: one figure of three stacked axes.
    shade : (float, float), optional, as in :func:`plot_state`
    """
    if axes is None:
        _, axes = plt.subplots(3, 1, figsize=(5.5, 6.5), sharex=True)
    if len(axes) != 3:
        raise ValueError(f"axes must hold 3 Axes, got {len(axes)}")
    for i, ax in enumerate(axes):
        plot_state(runs, x_ref, i, ax=ax, styles=styles, legend=(i == 0), shade=shade)
        if i < 2 and ax.get_shared_x_axes().joined(ax, axes[-1]):
            ax.set_xlabel("")
    return axes


def _finish_plane(ax: plt.Axes, x_ref: Sequence[float], **marker) -> plt.Axes:
    """Mark the reference equilibrium (blue square), label the v_y-gamma axes and draw the legend."""
    ax.plot(x_ref[0], x_ref[1], marker="s", color=COLORS["comparison"], linestyle="none", label="equilibrium", **marker)
    ax.set_xlabel(STATE_LABELS[0])
    ax.set_ylabel(STATE_LABELS[1])
    ax.legend(loc="best")
    return ax


def plot_phase_plane(
    runs: Mapping[str, ClosedLoopResult],
    x_ref: Sequence[float],
    *,
    region: np.ndarray | Sequence[np.ndarray] | None = None,
    region_label: str = "terminal region",
    region_filled: bool = True,
    styles: Mapping[str, dict] | None = None,
    ax: plt.Axes | None = None,
) -> plt.Axes:
    """Trajectories in the v_y-gamma plane (Figs. 7, 15, 17): start black cross, ends pentagrams, reference blue square.

    Parameters
    ----------
    runs, x_ref, styles, ax
        Module docstring.
    region : ndarray (M, 2) or list of them, optional
        Polygons in absolute (v_y, gamma), e.g. :func:`ellipse_projection` with ``center=x_ref[:2]``.
    region_label : str
    region_filled : bool
        Grey area (Fig. 7) or grey outline (Fig. 15). Default: True.
    """
    _check_runs(runs)
    x_ref = np.asarray(x_ref, dtype=float).reshape(3)
    if ax is None:
        _, ax = plt.subplots(figsize=(5.0, 4.0))
    if region is not None:
        polys = [region] if isinstance(region, np.ndarray) and region.ndim == 2 else list(region)
        for j, poly in enumerate(polys):
            poly = np.asarray(poly, dtype=float)
            if poly.ndim != 2 or poly.shape[1] != 2:
                raise ValueError(f"region polygon must have shape (M, 2), got {poly.shape}")
            lab = region_label if j == 0 else None
            if region_filled:
                ax.fill(poly[:, 0], poly[:, 1], color=COLORS["region"], alpha=0.6, label=lab, zorder=0)
            else:
                ax.plot(poly[:, 0], poly[:, 1], color="0.55", linestyle="-", label=lab, zorder=0)
    st = run_styles(list(runs), styles)
    starts = []
    for label, run in runs.items():
        x = run.x
        ax.plot(x[:, 0], x[:, 1], label=label, **st[label])
        ax.plot(x[-1, 0], x[-1, 1], marker="*", markersize=11, color=st[label].get("color", "k"), linestyle="none")
        starts.append(x[0, :2])
    starts = np.unique(np.round(np.array(starts), 12), axis=0)
    ax.plot(
        starts[:, 0], starts[:, 1], marker="x", markersize=9, color="black", linestyle="none", label="start", zorder=5
    )
    return _finish_plane(ax, x_ref, markersize=7, zorder=5)


def plot_inputs(
    runs: Mapping[str, ClosedLoopResult],
    u_ref: Sequence[float],
    *,
    input_limits: Box | None = None,
    styles: Mapping[str, dict] | None = None,
    axes: Sequence[plt.Axes] | None = None,
    limit_label: str | None = None,
) -> Sequence[plt.Axes]:
    """The inputs F_yf and F_xr over time, with the reference input and the limits of U (12a).

    Parameters
    ----------
    runs, styles, axes
        Module docstring (``axes``: 2 Axes).
    u_ref : 2 floats (N)
    input_limits : Box, optional
        Absolute input set U (N), e.g. :func:`drift.vehicle.constraints.input_box`.
    limit_label : str, optional
        Legend entry of the limit lines. Default: None, no entry.
    """
    _check_runs(runs)
    u_ref = np.asarray(u_ref, dtype=float).reshape(2)
    if axes is None:
        _, axes = plt.subplots(2, 1, figsize=(5.5, 4.5), sharex=True)
    if len(axes) != 2:
        raise ValueError(f"axes must hold 2 Axes, got {len(axes)}")
    st = run_styles(list(runs), styles)
    t_end = max(float(run.t[-1]) for run in runs.values())
    for j, ax in enumerate(axes):
        for label, run in runs.items():
            if len(run.du):
                ax.step(run.t[:-1], run.u[:, j], where="post", label=label, **st[label])
        ax.plot([0.0, t_end], [u_ref[j]] * 2, label="reference", **REFERENCE_LINE)
        if input_limits is not None:
            for i, b in enumerate((input_limits.lower[j], input_limits.upper[j])):
                ax.axhline(b, color="0.5", linewidth=0.8, linestyle="-", label=limit_label if i == 0 else None)
        ax.set_ylabel(INPUT_LABELS[j])
        ax.set_xlim(0.0, t_end)
    axes[-1].set_xlabel("time (s)")
    axes[0].legend(loc="best")
    return axes


def plot_terminal_regions(
    P: np.ndarray,
    levels: Mapping[str, float],
    x_ref: Sequence[float],
    *,
    x0: Sequence[float] | None = None,
    ax: plt.Axes | None = None,
) -> plt.Axes:
    """Projections on the v_y-gamma plane of terminal regions {dx'P dx <= alpha} (24) of several levels.

    Parameters
    ----------
    P : ndarray (3, 3), the terminal penalty (41)
    levels : mapping label -> alpha
        Largest first, e.g. ``{"paper": 13433.0, "certified": ...}``.
    x_ref, ax
        Module docstring; ``x_ref`` is the centre.
    x0 : 3 floats, optional, the initial state, marked with a cross
    """
    if ax is None:
        _, ax = plt.subplots(figsize=(5.0, 4.0))
    x_ref = np.asarray(x_ref, dtype=float).reshape(3)
    for j, (name, level) in enumerate(levels.items()):
        poly = ellipse_projection(P, level, center=x_ref[:2])
        ax.fill(poly[:, 0], poly[:, 1], color=COLORS["region"], alpha=0.5 if j == 0 else 0.9)
        ax.plot(
            poly[:, 0], poly[:, 1], "k", linestyle=("-", "--", ":", "-.")[j % 4], label=f"$\\Omega$, {name} $\\alpha$"
        )
    if x0 is not None:
        ax.plot(x0[0], x0[1], "kx", markersize=9, label="initial state")
    return _finish_plane(ax, x_ref)


def figure_states_and_inputs(
    runs: Mapping[str, ClosedLoopResult],
    x_ref: Sequence[float],
    u_ref: Sequence[float],
    input_limits: Box | None = None,
    titles: tuple[str, str] = ("A: states", "B: inputs"),
    limit_label: str | None = None,
) -> plt.Figure:
    """States (left column) and inputs (right column) of several runs, e.g. Fig. 18.

    Parameters
    ----------
    runs, x_ref
        Module docstring.
    u_ref : 2 floats (N)
    input_limits : Box, optional, the absolute input set U (12a) (N)
    titles : (str, str), of the two columns
    limit_label : str, optional, as for :func:`plot_inputs`
    """
    fig = plt.figure(figsize=(10.0, 6.5))
    gs = fig.add_gridspec(3, 2)
    ax_x = [fig.add_subplot(gs[i, 0]) for i in range(3)]
    ax_u = [fig.add_subplot(gs[0:1, 1]), fig.add_subplot(gs[1:2, 1])]
    plot_state_evolution(runs, x_ref, axes=ax_x)
    plot_inputs(runs, u_ref, input_limits=input_limits, axes=ax_u, limit_label=limit_label)
    for ax in ax_x[:2] + ax_u[:1]:
        ax.set_xlabel("")
    ax_x[0].set_title(titles[0])
    ax_u[0].set_title(titles[1])
    return fig


def figure_disturbance_rejection(
    panels: Mapping[str, tuple[Mapping[str, ClosedLoopResult], Sequence[float]]],
    window: tuple[float, float],
    styles: Mapping[str, dict] | None = None,
) -> plt.Figure:
    """The three states over time, one column per controller, the disturbance (47) window shaded.

    Parameters
    ----------
    panels : mapping column title -> (runs, x_ref)
    window : (float, float), the disturbance's time interval (s)
    styles : mapping, optional
    """
    n = len(panels)
    fig, axes = plt.subplots(3, n, figsize=(4.5 * n, 6.5), sharex=True, squeeze=False)
    for j, (title, (runs, x_ref)) in enumerate(panels.items()):
        plot_state_evolution(runs, x_ref, styles=styles, axes=axes[:, j], shade=window)
        axes[0, j].set_title(title)
    return fig
