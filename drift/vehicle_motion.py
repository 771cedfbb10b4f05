"""Position and posture of the car in the inertial frame (Fig. 8) and an animation of it.

The 3-DOF model (1) has no position states.  They follow from the velocities
by integrating the kinematics in the inertial frame,

    psi' = gamma,
    X'   = v_x cos(psi) - v_y sin(psi),
    Y'   = v_x sin(psi) + v_y cos(psi),

with the trapezoidal rule on the sampled closed-loop states (sampling time
T_s).  :func:`car_outline` draws the body as a polygon whose acute nose shows
the heading, as in the paper's Fig. 8.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Polygon

from .params import PAPER_PARAMS, VehicleParams
from .plotting import COLORS
from .simulation import ClosedLoopResult

__all__ = ["Pose", "integrate_pose", "car_outline", "plot_vehicle_posture", "animate_drift", "CAR_LENGTH", "CAR_WIDTH"]

CAR_LENGTH = 4.9
"""Overall body length of the E-class sedan drawn (m); a drawing size only."""
CAR_WIDTH = 1.85
"""Body width drawn (m)."""


@dataclass(frozen=True)
class Pose:
    """Trajectory of the car in the inertial frame.

    Attributes
    ----------
    t : ndarray (n,)
        Time (s).
    X, Y : ndarray (n,)
        Position of the centre of mass (m).
    psi : ndarray (n,)
        Heading angle (rad), 0 along +X.
    beta : ndarray (n,)
        Side-slip angle atan2(v_y, v_x) of the velocity in the body frame (rad).
    """

    t: np.ndarray
    X: np.ndarray
    Y: np.ndarray
    psi: np.ndarray
    beta: np.ndarray


def integrate_pose(states: ClosedLoopResult | np.ndarray, Ts: float | None = None, X0: float = 0.0, Y0: float = 0.0,
                   psi0: float = 0.0) -> Pose:
    """Heading and position from the velocity states (trapezoidal rule).

    Parameters
    ----------
    states : ClosedLoopResult or ndarray (n, 3)
        Absolute states [v_y, gamma, v_x] (m/s, rad/s, m/s) sampled every Ts.
    Ts : float, optional
        Sampling time (s); taken from the run if ``states`` is a result.
    X0, Y0 : float
        Initial position (m).
    psi0 : float
        Initial heading (rad).
    """
    if isinstance(states, ClosedLoopResult):
        x = states.x
        Ts = states.Ts if Ts is None else Ts
    else:
        x = np.asarray(states, dtype=float)
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"states must have shape (n, 3), got {x.shape}")
    if Ts is None or not Ts > 0:
        raise ValueError(f"sampling time Ts must be > 0, got {Ts!r}")
    if not np.all(np.isfinite(x)):
        raise ValueError("states contain non-finite values")
    vy, r, vx = x[:, 0], x[:, 1], x[:, 2]
    psi = psi0 + np.concatenate([[0.0], np.cumsum(0.5 * Ts * (r[1:] + r[:-1]))])
    dX = vx * np.cos(psi) - vy * np.sin(psi)
    dY = vx * np.sin(psi) + vy * np.cos(psi)
    X = X0 + np.concatenate([[0.0], np.cumsum(0.5 * Ts * (dX[1:] + dX[:-1]))])
    Y = Y0 + np.concatenate([[0.0], np.cumsum(0.5 * Ts * (dY[1:] + dY[:-1]))])
    return Pose(t=Ts * np.arange(len(x)), X=X, Y=Y, psi=psi, beta=np.arctan2(vy, vx))


def car_outline(X: float, Y: float, psi: float, params: VehicleParams = PAPER_PARAMS, length: float = CAR_LENGTH,
                width: float = CAR_WIDTH) -> np.ndarray:
    """Body polygon (5, 2) with an acute nose pointing along the heading psi (rad).

    The centre of mass sits l_f behind the front axle and l_r ahead of the
    rear axle; the overhangs share the remaining length equally.
    """
    over = max(0.5 * (length - params.wheelbase), 0.1)
    front, rear, half = params.lf + over, -(params.lr + over), 0.5 * width
    shoulder = front - 1.2 * half  # where the nose begins; the nose angle is about 80 degrees
    body = np.array([[rear, -half], [shoulder, -half], [front, 0.0], [shoulder, half], [rear, half]])
    c, s = np.cos(psi), np.sin(psi)
    return body @ np.array([[c, s], [-s, c]]) + np.array([X, Y])


def plot_vehicle_posture(pose: Pose, ax: plt.Axes | None = None, every: float = 0.5, color: str = COLORS["proposed"],
                         label: str | None = None, params: VehicleParams = PAPER_PARAMS, path: bool = True) -> plt.Axes:
    """Car outlines every ``every`` seconds along the path; the initial position shaded grey (Fig. 8).

    Parameters
    ----------
    pose : Pose
        From :func:`integrate_pose`.
    ax : Axes, optional
        Target; a new figure is made if omitted.
    every : float
        Time between outlines (s).
    color : str
        Outline colour (black for the proposed controller, blue for the comparison).
    label : str, optional
        Legend text.
    path : bool
        Also draw the path of the centre of mass (thin line).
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
    ax.add_patch(Polygon(car_outline(pose.X[0], pose.Y[0], pose.psi[0], params), closed=True,
                         facecolor=COLORS["region"], edgecolor=color, linewidth=1.0, zorder=1))
    for j, i in enumerate(idx):
        ax.add_patch(Polygon(car_outline(pose.X[i], pose.Y[i], pose.psi[i], params), closed=True, fill=False,
                             edgecolor=color, linewidth=0.9, label=label if j == 0 else None, zorder=2))
    if path:
        ax.plot(pose.X, pose.Y, color=color, linewidth=0.6, alpha=0.6, zorder=1)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Y (m)")
    ax.autoscale_view()
    return ax


def animate_drift(poses: Mapping[str, Pose], path: str | Path, colors: Mapping[str, str] | None = None, fps: int = 10,
                  speedup: float = 1.0, params: VehicleParams = PAPER_PARAMS, dpi: int = 100,
                  figsize: tuple[float, float] = (8.0, 4.0)) -> Path:
    """GIF of the cars driving side by side (one panel per pose), written with Pillow.

    Parameters
    ----------
    poses : mapping label -> Pose
        One panel each, in order.
    path : str or Path
        Output ``.gif``.
    colors : mapping label -> colour, optional
        Default: black, then blue (the paper's convention).
    fps : int
        Frames per second of the GIF.
    speedup : float
        Simulated seconds per GIF second; frames are decimated to match.
    dpi, figsize
        Size of the frames (keeps the file small).

    The axes, grid and labels are rendered by Agg once; each frame restores
    them and draws only the moving artists (car outline, trail, clock).  All
    frames share one palette, computed from the last frame (which holds the
    longest trails), so the file is the same on every run with the same data.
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
        ax.add_patch(Polygon(car_outline(p.X[0], p.Y[0], p.psi[0], params), closed=True, facecolor=COLORS["region"],
                             edgecolor="none", zorder=0))
        poly = Polygon(car_outline(p.X[0], p.Y[0], p.psi[0], params), closed=True, facecolor="none",
                       edgecolor=colors[lab], linewidth=1.5, zorder=3, animated=True)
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
            trail.set_data(p.X[:j + 1], p.Y[:j + 1])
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
