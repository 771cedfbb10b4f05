"""Figure style, colours, reproducible saving (PDF and PNG without timestamps) and notebook previews.

Degrees appear only in the plots and in notebook text; the library works in
rad.  This package never chooses a matplotlib backend: ``make figures`` sets
``MPLBACKEND=Agg``.
"""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib.pyplot as plt

from ..results import figures_dir

__all__ = ["use_style", "save_figure", "save_figure_to", "figure_preview", "STYLE", "COLORS"]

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
"""matplotlib rcParams of every figure."""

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
    """Apply the project's matplotlib style (:data:`STYLE`)."""
    plt.rcParams.update(STYLE)


_METADATA = {
    "pdf": {"CreationDate": None, "ModDate": None, "Producer": None, "Creator": None},
    "png": {"Software": None},
}
"""Metadata written into saved figures: no dates, no software versions (byte-identical reruns)."""


def save_figure_to(fig: plt.Figure, path: str | Path) -> Path:
    """Save ``fig`` to ``path`` (format from its suffix), without dates or versions in PDF and PNG metadata.

    Parameters
    ----------
    fig : Figure
        The figure.
    path : str or Path
        The file; its directory is created if missing.

    Returns
    -------
    Path
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, metadata=_METADATA.get(path.suffix.lstrip(".").lower()), bbox_inches="tight")
    return path


def save_figure(fig: plt.Figure, name: str, directory: Path | None = None) -> list[Path]:
    """Save ``fig`` as ``<name>.pdf`` and ``<name>.png``.

    The metadata carries no creation date and no software version, so the
    files are byte-identical across reruns with the same data.

    Parameters
    ----------
    fig : Figure
        The figure.
    name : str
        File name without extension, after the paper's numbering (e.g. ``"fig04_lateral_velocity"``).
    directory : Path, optional
        Target directory; ``figures/`` of the project by default (:func:`drift.results.figures_dir`).

    Returns
    -------
    list of Path
        The PDF and the PNG.
    """
    directory = figures_dir() if directory is None else Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    return [save_figure_to(fig, directory / f"{name}.{ext}") for ext in ("pdf", "png")]


def figure_preview(fig: plt.Figure, dpi: int = 60):
    """A small PNG of ``fig`` for display in a notebook (IPython ``Image``), without metadata.

    The saved figures (:func:`save_figure`) keep full resolution; the preview
    keeps the notebooks small.  The figure is closed.

    Parameters
    ----------
    fig : Figure
        The figure.
    dpi : int
        Resolution of the preview.

    Returns
    -------
    IPython.display.Image
    """
    from IPython.display import Image

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None}, bbox_inches="tight")
    plt.close(fig)
    return Image(data=buf.getvalue())
