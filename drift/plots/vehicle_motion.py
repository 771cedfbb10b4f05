"""The car's posture along its path (Fig. 8) and an animation of the drift, from :mod:`drift.vehicle.pose`."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Polygon

from ..vehicle.params import PAPER_PARAMS, VehicleParams
from ..vehicle.pose import Pose, car_outline
from .style import COLORS

__all__ = ["plot_vehicle_posture", "figure_vehicle_postures", "animate_drift"]


def plot_vehicle_posture(
    pose: Pose,
    *,
    ax: plt.Axes | None = None,
    every: float = 0.5,
    color: str = COLORS["proposed"],
    label: str | None = None,
    params: VehicleParams = PAPER_PARAMS,
    path: bool = True,
) -> plt.Axes:
    """Car outlines every ``every`` seconds along the path, the initial one shaded grey (Fig. 8); X and Y in m.

    Parameters
    ----------
    pose : Pose, e.g. from :meth:`drift.simulation.ClosedLoopResult.pose`
    ax : Axes, optional
    every : float (s), > 0 (else ValueError)
    color : str
    label : str, optional
    params : VehicleParams
    path : bool, draw the path of the centre of mass too, default True
    """
    if not every > 0:
        raise ValueError(f"every must be > 0 s, got {every!r}")
    if ax is None:
        _, ax = plt.subplots(figsize=(6.0, 5.0))
    dt = pose.t[1] - pose.t[0] if len(pose.t) > 1 else 1.0
    step = max(int(round(every / dt)), 1)
    idx = list(range(0, len(pose.t), step))
    if idx[-1] != len(pose.t) - 1:
        idx.append(len(pose.t) - 1)
    ax.add_patch(
        Polygon(
            car_outline(pose.X[0], pose.Y[0], pose.psi[0], params),
            closed=True,
            facecolor=COLORS["region"],
            edgecolor=color,
            linewidth=1.0,
            zorder=1,
        )
    )
    for j, i in enumerate(idx):
        ax.add_patch(
            Polygon(
                car_outline(pose.X[i], pose.Y[i], pose.psi[i], params),
                closed=True,
                fill=False,
                edgecolor=color,
                linewidth=0.9,
                label=label if j == 0 else None,
                zorder=2,
            )
        )
    if path:
        ax.plot(pose.X, pose.Y, color=color, linewidth=0.6, alpha=0.6, zorder=1)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Y (m)")
    ax.autoscale_view()
    return ax


def figure_vehicle_postures(
    poses: Mapping[str, Pose], every: float = 0.5, colors: Mapping[str, str] | None = None
) -> plt.Figure:
    """Fig. 8: the posture along the path, one panel per run titled by its label, lettered A, B, ...

    Parameters
    ----------
    poses : mapping label -> Pose
    every : float (s), as in :func:`plot_vehicle_posture`
    colors : mapping label -> colour, optional, default black, then blue
    """
    default = [COLORS["proposed"], COLORS["comparison"], "tab:green", "tab:orange"]
    fig, axes = plt.subplots(1, len(poses), figsize=(4.5 * len(poses), 4.2), squeeze=False)
    for i, (ax, (label, pose)) in enumerate(zip(axes[0], poses.items())):
        color = (colors or {}).get(label, default[i % len(default)])
        plot_vehicle_posture(pose, ax=ax, every=every, color=color, label=label)
        ax.set_title(f"({'ABCDEFGH'[i]}) {label}", fontsize=9)
    return fig


def animate_drift(
    poses: Mapping[str, Pose],
    path: str | Path,
    colors: Mapping[str, str] | None = None,
    fps: int = 10,
    speedup: float = 1.0,
    params: VehicleParams = PAPER_PARAMS,
    dpi: int = 100,
    figsize: tuple[float, float] = (8.0, 4.0),
) -> Path:
    """Write a GIF of the cars driving side by side (one panel per pose) with Pillow; return its path.

    All frames share one palette, so the file is the same on every run with the same data. Raises :class:`ValueError`
    if ``poses`` is empty, ``fps`` < 1 or ``speedup`` is not > 0.

    Parameters
    ----------
    poses : mapping label -> Pose
    path : str or Path
        Output ``.gif``; its directory is created.
    colors : mapping label -> colour, optional, default black, then blue
    fps : int
    speedup : float, simulated seconds per GIF second, default 1
    params : VehicleParams
    dpi : int
    figsize : (float, float), frame size (in), default (8, 4)
    """
    from PIL import Image

    if not poses:
        raise ValueError("poses is empty: nothing to animate")
    if fps < 1 or not speedup > 0:
        raise ValueError(f"fps must be >= 1 and speedup > 0, got fps={fps!r}, speedup={speedup!r}")
    labels = list(poses)
    default = [COLORS["proposed"], COLORS["comparison"], "tab:green", "tab:orange"]
    colors = {lab: (colors or {}).get(lab, default[i % len(default)]) for i, lab in enumerate(labels)}
    dt = poses[labels[0]].t[1] - poses[labels[0]].t[0]
    stride = max(int(round(speedup / (fps * dt))), 1)
    n_frames = max(len(p.t) for p in poses.values())
    frames = list(range(0, n_frames, stride))
    fig, axes = plt.subplots(1, len(labels), figsize=figsize, squeeze=False, dpi=dpi)
    patches, trails, texts = [], [], []
    for ax, lab in zip(axes[0], labels):
        p = poses[lab]
        pad = 4.0
        ax.set_xlim(p.X.min() - pad, p.X.max() + pad)
        ax.set_ylim(p.Y.min() - pad, p.Y.max() + pad)
        ax.set_aspect("equal")
        ax.set_title(lab, fontsize=9)
        ax.set_xlabel("X (m)")
        ax.add_patch(
            Polygon(
                car_outline(p.X[0], p.Y[0], p.psi[0], params),
                closed=True,
                facecolor=COLORS["region"],
                edgecolor="none",
                zorder=0,
            )
        )
        poly = Polygon(
            car_outline(p.X[0], p.Y[0], p.psi[0], params),
            closed=True,
            facecolor="none",
            edgecolor=colors[lab],
            linewidth=1.5,
            zorder=3,
            animated=True,
        )
        ax.add_patch(poly)
        (trail,) = ax.plot([], [], color=colors[lab], linewidth=0.8, alpha=0.7, animated=True)
        texts.append(ax.text(0.02, 0.96, "", transform=ax.transAxes, va="top", fontsize=8, animated=True))
        patches.append(poly)
        trails.append(trail)
    axes[0][0].set_ylabel("Y (m)")
    fig.tight_layout()
    canvas = fig.canvas
    canvas.draw()  # the static part; animated artists are skipped
    background = canvas.copy_from_bbox(fig.bbox)

    def render(i: int) -> Image.Image:
        canvas.restore_region(background)
        for lab, poly, trail, txt in zip(labels, patches, trails, texts):
            p = poses[lab]
            j = min(i, len(p.t) - 1)
            poly.set_xy(car_outline(p.X[j], p.Y[j], p.psi[j], params))
            trail.set_data(p.X[: j + 1], p.Y[: j + 1])
            txt.set_text(f"t = {p.t[j]:.1f} s, side-slip {np.degrees(p.beta[j]):.0f} deg")
            for artist in (trail, poly, txt):
                artist.axes.draw_artist(artist)
        return Image.fromarray(np.asarray(canvas.buffer_rgba())[..., :3].copy())

    palette = render(frames[-1]).quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    images = [render(i).quantize(palette=palette, dither=Image.Dither.NONE) for i in frames]
    plt.close(fig)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(round(1000 / fps)), loop=0)
    return path
