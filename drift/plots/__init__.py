"""Every figure, and the only part of :mod:`drift` that imports matplotlib.

A ``plot_*`` function takes its data first and keyword-only ``ax`` (or ``axes``) and returns what it drew
on; a ``figure_*`` function assembles a figure of the paper and returns it. Nothing here chooses a
matplotlib backend (``make figures`` sets ``MPLBACKEND=Agg``).
"""

from .closed_loop import plot_inputs, plot_phase_plane, plot_state_evolution
from .section2 import figure_equilibria, figure_phase_portraits, figure_tire_curves
from .style import figure_preview, save_figure, use_style

__all__ = [
    "use_style",
    "save_figure",
    "figure_preview",
    "plot_state_evolution",
    "plot_phase_plane",
    "plot_inputs",
    "figure_tire_curves",
    "figure_equilibria",
    "figure_phase_portraits",
]
