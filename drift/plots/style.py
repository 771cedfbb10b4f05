"""Figure style, colours, byte-reproducible saving (PDF and PNG) and notebook previews; angles are drawn in deg."""

from __future__ import annotations

import io
import shutil
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
from matplotlib.backend_bases import FigureCanvasBase

from ..results import figures_dir

__all__ = [
    "use_style",
    "save_figure",
    "save_figure_to",
    "figure_formats",
    "figure_preview",
    "STYLE",
    "COLORS",
    "REFERENCE_LINE",
]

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

REFERENCE_LINE = {"color": COLORS["reference"], "linestyle": "--", "linewidth": 1.2}
"""``Axes.plot`` keywords of a reference line: red dashed."""


def use_style() -> None:
    """Apply :data:`STYLE` to matplotlib's rcParams."""
    plt.rcParams.update(STYLE)


_METADATA = {
    "pdf": {"CreationDate": None, "ModDate": None, "Producer": None, "Creator": None},
    "png": {"Software": None},
}
"""Metadata of saved figures: no dates, no software versions, so that reruns are byte-identical."""


def save_figure_to(fig: plt.Figure, path: str | Path) -> Path:
    """Save ``fig`` to ``path`` (format from its suffix, directory created), without dates or versions; return the path.

    Parameters
    ----------
    fig : Figure
    path : str or Path
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, metadata=_METADATA.get(path.suffix.lstrip(".").lower()), bbox_inches="tight")
    return path


def figure_formats() -> tuple[str, ...]:
    """The suffixes (lower case, no dot) that :func:`save_figure_to` writes: matplotlib's file formats, ``"pgf"`` only
    with its TeX system (``rcParams["pgf.texsystem"]``) on the PATH."""
    formats = set(FigureCanvasBase.get_supported_filetypes())
    if shutil.which(matplotlib.rcParams["pgf.texsystem"]) is None:
        formats.discard("pgf")
    return tuple(sorted(formats))


def save_figure(fig: plt.Figure, name: str, directory: Path | None = None) -> list[Path]:
    """Save ``fig`` as ``<name>.pdf`` and ``<name>.png``, byte-identical across reruns; return both paths.

    Parameters
    ----------
    fig : Figure
    name : str
        File name after the paper's numbering, e.g. ``"fig04_lateral_velocity"``.
    directory : Path, optional, default ``figures/`` (:func:`drift.results.figures_dir`)
    """
    directory = figures_dir() if directory is None else Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    return [save_figure_to(fig, directory / f"{name}.{ext}") for ext in ("pdf", "png")]


def figure_preview(fig: plt.Figure, dpi: int = 60):
    """A small PNG of ``fig`` without metadata, as an IPython ``Image``, keeping notebooks small; closes ``fig``.

    Parameters
    ----------
    fig : Figure
    dpi : int, the preview's resolution, default 60
    """
    from IPython.display import Image

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None}, bbox_inches="tight")
    plt.close(fig)
    return Image(data=buf.getvalue())
