"""Figure style and reproducible saving (PDF and PNG without timestamps).

Degrees appear only here and in notebook text; the library works in rad.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .results import figures_dir  # noqa: E402

__all__ = ["use_style", "save_figure", "STYLE", "COLORS"]

STYLE = {
    "figure.dpi": 100,
    "savefig.dpi": 150,
    "font.size": 9,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "legend.frameon": False,
    "lines.linewidth": 1.4,
    "svg.hashsalt": "drift",
    "pdf.compression": 6,
}

COLORS = {
    "proposed": "black",
    "comparison": "tab:blue",
    "reference": "tab:red",
    "constraint": "tab:red",
    "stable": "tab:red",
    "saddle": "tab:blue",
    "unstable": "black",
    "region": "0.75",
}
"""Line colours in the paper's convention (black proposed, blue dash-dot comparison, red reference)."""


def use_style() -> None:
    """Apply the project's matplotlib style."""
    plt.rcParams.update(STYLE)


def save_figure(fig: "plt.Figure", name: str, directory: Path | None = None) -> list[Path]:
    """Save ``fig`` as ``<name>.pdf`` and ``<name>.png`` in ``figures/``.

    The metadata carries no creation date and no software version, so the
    files are byte-identical across reruns with the same data.
    """
    directory = figures_dir() if directory is None else Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for ext, meta in (("pdf", {"CreationDate": None, "ModDate": None, "Producer": None, "Creator": None}),
                      ("png", {"Software": None})):
        path = directory / f"{name}.{ext}"
        fig.savefig(path, metadata=meta, bbox_inches="tight")
        paths.append(path)
    return paths
