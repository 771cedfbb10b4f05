"""Figures: the style, and one module per part of the paper.  The only part of :mod:`drift` that imports matplotlib.

Every ``plot_*`` function takes its data first and keyword-only ``ax`` (or
``axes``) and returns the Axes it drew on; every ``figure_*`` function
assembles a whole figure of the paper and returns it.  Nothing here chooses a
matplotlib backend (``make figures`` sets ``MPLBACKEND=Agg``).

Modules
-------
:mod:`~drift.plots.style`
    Style, colours, saving without timestamps, notebook previews.
:mod:`~drift.plots.section2`
    Tire curves, Fig. 2 (equilibria), Fig. 3 (phase portraits).
:mod:`~drift.plots.closed_loop`
    States, inputs and phase plane of closed loops (Figs. 4-7, 9, 10, 12-18), terminal regions.
:mod:`~drift.plots.koopman`
    Fig. 11 (DMDc validation).
:mod:`~drift.plots.robustness`
    Figs. 9, 10, 16, 17, sweep rates, regions of attraction.
:mod:`~drift.plots.vehicle_motion`
    Fig. 8 (posture) and the animation.
:mod:`~drift.plots.bench`
    Distributions of the benchmark's solve times.
"""

from .bench import plot_solve_times
from .closed_loop import (
    DEFAULT_STYLES,
    INPUT_LABELS,
    STATE_LABELS,
    ellipse_projection,
    figure_disturbance_rejection,
    figure_states_and_inputs,
    plot_inputs,
    plot_phase_plane,
    plot_state,
    plot_state_evolution,
    plot_terminal_regions,
    run_styles,
)
from .independent_plant import figure_rear_force, figure_std_inputs, figure_std_states, plot_std_path, plot_tire_fit
from .koopman import DEVIATION_LABELS, plot_dmdc_validation
from .robustness import (
    CASE_TEXT,
    figure_regions_of_attraction,
    figure_sweep_rates,
    figure_uncertainty_cases,
    figure_variant_cases,
    plot_roa,
    plot_success_rates,
    terminal_outline,
)
from .section2 import (
    BRANCH_MARKERS,
    MARKERS,
    figure_equilibria,
    figure_phase_portraits,
    figure_tire_curves,
    label_panel,
    marker_group,
    plot_equilibrium_markers,
    plot_phase_portrait,
)
from .style import COLORS, STYLE, figure_preview, save_figure, save_figure_to, use_style
from .vehicle_motion import animate_drift, figure_vehicle_postures, plot_vehicle_posture

__all__ = [
    "figure_rear_force",
    "figure_std_inputs",
    "figure_std_states",
    "plot_std_path",
    "plot_tire_fit",
    "plot_solve_times",
    "DEFAULT_STYLES",
    "INPUT_LABELS",
    "STATE_LABELS",
    "ellipse_projection",
    "figure_disturbance_rejection",
    "figure_states_and_inputs",
    "plot_inputs",
    "plot_phase_plane",
    "plot_state",
    "plot_state_evolution",
    "plot_terminal_regions",
    "run_styles",
    "DEVIATION_LABELS",
    "plot_dmdc_validation",
    "CASE_TEXT",
    "figure_regions_of_attraction",
    "terminal_outline",
    "figure_sweep_rates",
    "figure_uncertainty_cases",
    "figure_variant_cases",
    "plot_roa",
    "plot_success_rates",
    "BRANCH_MARKERS",
    "MARKERS",
    "figure_equilibria",
    "figure_phase_portraits",
    "figure_tire_curves",
    "label_panel",
    "marker_group",
    "plot_equilibrium_markers",
    "plot_phase_portrait",
    "COLORS",
    "STYLE",
    "figure_preview",
    "save_figure",
    "save_figure_to",
    "use_style",
    "animate_drift",
    "figure_vehicle_postures",
    "plot_vehicle_posture",
]
