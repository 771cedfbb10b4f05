"""Figures of the controllers on CommonRoad's STD plant: the tire fit, the states, the inputs, the path, the rear force.

``runs`` maps labels to ClosedLoopResult on the STD plant (``trace`` an :class:`~drift.plants.STDTrace`) in legend
order, drawn as :func:`drift.plots.closed_loop.run_styles` draws runs (a run beyond its styles in a colour of its own),
``drift`` is the :class:`~drift.plants.fit.STDDrift` they hold, drawn as a reference line, ``ax`` the target axes (new
if omitted).
"""

from __future__ import annotations

from collections.abc import Mapping

import matplotlib.pyplot as plt
import numpy as np

from ..plants.fit import FittedCar, STDDrift
from ..simulation import ClosedLoopResult
from .closed_loop import DEFAULT_STYLES, run_styles
from .style import COLORS, REFERENCE_LINE

__all__ = ["plot_tire_fit", "figure_std_states", "figure_std_inputs", "plot_std_path", "figure_rear_force"]

_MORE_COLORS = ("tab:brown", "tab:pink", "tab:gray", "tab:olive", "tab:cyan")


def _styles(runs: Mapping[str, ClosedLoopResult]) -> dict[str, dict]:
    """:func:`run_styles` of the runs, each beyond :data:`DEFAULT_STYLES` solid in a colour of :data:`_MORE_COLORS`."""
    n = len(DEFAULT_STYLES)
    more = {
        label: {"color": _MORE_COLORS[(i - n) % len(_MORE_COLORS)], "linestyle": "-"}
        for i, label in enumerate(runs)
        if i >= n
    }
    return run_styles(list(runs), more)


def plot_tire_fit(car: FittedCar, pacejka: Mapping[str, np.ndarray], *, ax: plt.Axes | None = None) -> plt.Axes:
    """The fitted Magic Formula (2) of both axles of ``car`` over the STD's pure-slip Pacejka curves ``pacejka``
    (``"alpha"`` (rad), ``"front"`` and ``"rear"`` (N), at the static loads).

    Parameters
    ----------
    car : FittedCar
    pacejka : mapping
    ax : Axes, optional
    """
    if ax is None:
        _, ax = plt.subplots(figsize=(5.0, 3.4))
    alpha = np.asarray(pacejka["alpha"])
    for fit, color in ((car.front, COLORS["proposed"]), (car.rear, COLORS["comparison"])):
        ax.plot(np.rad2deg(alpha), pacejka[fit.axle], color=color, lw=3, alpha=0.35, label=f"Pacejka, {fit.axle}")
        model = fit.D * np.sin(fit.C * np.arctan(fit.B * alpha))
        ax.plot(np.rad2deg(alpha), model, color=color, ls="--", label=f"fit (2), {fit.axle}")
    ax.set_xlabel(r"slip angle $\alpha$ (deg)")
    ax.set_ylabel(r"lateral force $F_y$ (N)")
    ax.legend(fontsize="small")
    return ax


def figure_std_states(runs: Mapping[str, ClosedLoopResult], drift: STDDrift) -> plt.Figure:
    """Sideslip, yaw rate and speed of each run, the drift's dashed.

    Parameters
    ----------
    runs, drift
        Module docstring.
    """
    fig, axes = plt.subplots(3, 1, figsize=(6.4, 6.4), sharex=True)
    refs = (np.rad2deg(drift.beta), drift.x[5], drift.speed)
    labels = (r"$\beta$ (deg)", r"$\gamma$ (rad/s)", r"$v$ (m/s)")
    st = _styles(runs)
    for label, run in runs.items():
        values = (np.rad2deg(run.trace.beta), run.trace.x_std[:, 5], run.trace.x_std[:, 3])
        for ax, y in zip(axes, values):
            ax.plot(run.t, y, label=label, **st[label])
    for ax, ref, lab in zip(axes, refs, labels):
        ax.axhline(ref, **REFERENCE_LINE)
        ax.set_ylabel(lab)
    axes[0].legend(fontsize="small", ncol=2)
    axes[-1].set_xlabel("time (s)")
    return fig


def figure_std_inputs(runs: Mapping[str, ClosedLoopResult], drift: STDDrift) -> plt.Figure:
    """The steering angle and the STD's acceleration input of each run, the drift's dashed.

    Parameters
    ----------
    runs, drift
        Module docstring.
    """
    fig, axes = plt.subplots(2, 1, figsize=(6.4, 4.6), sharex=True)
    st = _styles(runs)
    for label, run in runs.items():
        axes[0].plot(run.t, np.rad2deg(run.trace.x_std[:, 2]), label=label, **st[label])
        axes[1].plot(run.t[:-1], run.trace.u_std[:, 1], label=label, **st[label])
    axes[0].axhline(np.rad2deg(drift.delta), **REFERENCE_LINE)
    axes[1].axhline(drift.acceleration, **REFERENCE_LINE)
    axes[0].set_ylabel(r"$\delta_f$ (deg)")
    axes[1].set_ylabel(r"acceleration input (m/s$^2$)")
    axes[1].set_xlabel("time (s)")
    axes[0].legend(fontsize="small", ncol=2)
    return fig


def plot_std_path(runs: Mapping[str, ClosedLoopResult], *, ax: plt.Axes | None = None, every: int = 100) -> plt.Axes:
    """The path of the centre of gravity of each run, with the heading every ``every`` (>= 1) samples.

    Parameters
    ----------
    runs, ax
        Module docstring.
    every : int
    """
    if ax is None:
        _, ax = plt.subplots(figsize=(5.0, 5.0))
    st = _styles(runs)
    for label, run in runs.items():
        X, Y, psi = run.trace.x_std[:, 0], run.trace.x_std[:, 1], run.trace.x_std[:, 4]
        ax.plot(X, Y, label=label, **st[label])
        k = np.arange(0, len(X), max(1, int(every)))
        ax.quiver(X[k], Y[k], np.cos(psi[k]), np.sin(psi[k]), color=st[label]["color"], scale=25, width=0.004)
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize="small")
    return ax


def figure_rear_force(runs: Mapping[str, ClosedLoopResult]) -> plt.Figure:
    """The rear force commanded and the one the STD's rear tire gave, and the rear wheel speed, of each run.

    Parameters
    ----------
    runs
        Module docstring (e.g. the two drive rules of the actuator layer).
    """
    fig, axes = plt.subplots(2, 1, figsize=(6.4, 4.6), sharex=True)
    st = _styles(runs)
    for label, run in runs.items():
        color = st[label]["color"]
        axes[0].plot(run.t[:-1], run.u[:, 1], color=color, lw=1, ls="--", label=f"{label}: commanded")
        axes[0].plot(run.t[:-1], run.trace.rear_force, color=color, label=f"{label}: STD rear tire")
        axes[1].plot(run.t, run.trace.x_std[:, 8], color=color, label=label)
    axes[0].set_ylabel(r"$F_{xr}$ (N)")
    axes[1].set_ylabel(r"$\omega_r$ (rad/s)")
    axes[1].set_xlabel("time (s)")
    axes[0].legend(fontsize="small", ncol=2)
    return fig
