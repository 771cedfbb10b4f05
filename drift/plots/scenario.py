"""The figure of one scenario of ``python -m drift simulate``: the states and inputs of a
:class:`~drift.studies.dependable.ScenarioRun`, titled with the scenario and its verdict, every line labelled."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import matplotlib.pyplot as plt

from ..studies.dependable import SETTLE_TOLERANCE, ScenarioRun
from ..vehicle.constraints import Box
from .closed_loop import figure_states_and_inputs
from .style import COLORS, save_figure_to, use_style

__all__ = ["figure_scenario", "save_scenario_figure"]

_SYMBOLS = {"vy": "$v_y$", "gamma": r"$\gamma$", "vx": "$v_x$", "beta": r"$\beta$"}


def figure_scenario(scenario: ScenarioRun, tolerance: float = SETTLE_TOLERANCE) -> plt.Figure:
    """The states and inputs of ``scenario`` in the project's style (:func:`~drift.plots.style.use_style`), titled with
    the controller, variant, mu, Delta C, disturbance and verdict; the legends name the run, the reference, the
    controller's input limits U (12a) and, where the plant's friction differs, the plant's limits mu F_z (4a), (4b).

    Parameters
    ----------
    scenario : ScenarioRun
    tolerance : float
        Of the verdict in the title (:meth:`~drift.studies.dependable.ScenarioRun.verdict`), > 0.
    """
    use_style()
    run, plant = scenario.run, scenario.plant
    system = run.system
    u_abs = Box(system.input_set.lb + system.u_ref, system.input_set.ub + system.u_ref, system.input_set.names)
    fig = figure_states_and_inputs(
        {f"{scenario.controller} ({scenario.variant})": run},
        system.x_ref,
        system.u_ref,
        input_limits=u_abs,
        limit_label="input limits U (12a) of the controller",
    )
    ax_u = fig.axes[3:5]
    params = system.model.params
    if plant["mu"] != params.mu:
        on_plant = replace(params, mu=plant["mu"])
        for j, (ax, limit) in enumerate(zip(ax_u, (on_plant.Fyf_max, on_plant.Fxr_max))):
            label = rf"plant's friction limits $\pm\mu F_z$ (4a), (4b), $\mu$ = {plant['mu']:g}" if j == 0 else None
            ax.axhline(limit, color=COLORS["constraint"], linewidth=0.8, linestyle=":", label=label)
            ax.axhline(-limit, color=COLORS["constraint"], linewidth=0.8, linestyle=":")
        ax_u[0].legend(loc="best")
    for line in fig.axes[0].get_lines():  # the cross of plot_state where the plant stopped
        if line.get_marker() == "x" and line.get_label().startswith("_"):
            line.set_label("where the plant stopped")
            fig.axes[0].legend(loc="best")
    v = scenario.verdict(tolerance)
    disturbance = "with" if plant["disturbance"] else "without"
    scene = (
        f"{scenario.controller} ({scenario.variant} variant) on $\\mu$ = {plant['mu']:g}, "
        f"$\\Delta C$ = {plant['dC']:+g}, {disturbance} the disturbance (47)"
    )
    judged = ", ".join(_SYMBOLS[n] for n in v.judged)
    error = f"{100 * v.error:.3g} % from the reference" if math.isfinite(v.error) else "not judged"
    outcome = "settled" if v.settled else "not settled"
    fig.suptitle(
        f"{scene}\n{outcome}: {judged} {error} over the last {v.window} samples, tolerance {100 * tolerance:g} %"
    )
    return fig


def save_scenario_figure(scenario: ScenarioRun, path: str | Path, tolerance: float = SETTLE_TOLERANCE) -> Path:
    """Save :func:`figure_scenario` to ``path`` (:func:`~drift.plots.style.save_figure_to`), close it, return the path.

    Parameters
    ----------
    scenario, tolerance
        As for :func:`figure_scenario`.
    path : str or Path
    """
    fig = figure_scenario(scenario, tolerance)
    try:
        return save_figure_to(fig, path)
    finally:
        plt.close(fig)
