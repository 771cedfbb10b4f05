"""Figures of the Koopman path (Section 3.2): the open-loop validation of the DMDc model (Fig. 11)."""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib.pyplot as plt
import numpy as np

from ..koopman.dmdc import ValidationResult
from .style import COLORS

__all__ = ["DEVIATION_LABELS", "plot_dmdc_validation"]

DEVIATION_LABELS = (r"$\Delta v_y$ (m/s)", r"$\Delta\gamma$ (rad/s)", r"$\Delta v_x$ (m/s)")
"""Axis labels of the state deviations [dv_y, dgamma, dv_x]."""


def plot_dmdc_validation(validation: ValidationResult, *, axes: Sequence[plt.Axes] | None = None) -> Sequence[plt.Axes]:
    """Fig. 11: the states of (15) and of the DMDc model (26) from one initial deviation, with the RMSE (42).

    Parameters
    ----------
    validation : ValidationResult, from :func:`drift.koopman.dmdc.validate`
    axes : sequence of 3 Axes, optional (another length raises ValueError)
    """
    if axes is None:
        _, axes = plt.subplots(3, 1, figsize=(5.5, 6.0), sharex=True)
    if len(axes) != 3:
        raise ValueError(f"axes must hold 3 Axes, got {len(axes)}")
    k = np.arange(len(validation.x_true))
    for i, ax in enumerate(axes):
        ax.plot(k, validation.x_true[:, i], color=COLORS["proposed"], linestyle="-", label="system (15)")
        ax.plot(
            k,
            validation.x_dmdc[:, i],
            color=COLORS["comparison"],
            linestyle="--",
            marker="o",
            markersize=3,
            label="DMDc model (26)",
        )
        ax.set_ylabel(DEVIATION_LABELS[i])
    axes[0].legend(loc="best")
    axes[0].set_title(f"RMSE (42) = {validation.rmse_percent:.2f} %")
    axes[-1].set_xlabel("k")
    return axes
