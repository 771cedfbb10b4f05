"""Figure of the solve-time benchmark (:mod:`drift.bench`): per-step time distributions of every case.

One horizontal box per case on a logarithmic time axis: the box spans the
25th-75th percentiles of the wall time per closed-loop step, the line in it
is the median, the whiskers reach the 5th and 95th percentiles and the dots
beyond them are single steps; a cross marks the median of the solver's own
time.  Vertical lines mark the sampling time T_s = 10 ms, the paper's
averages (512 ms NMPC, 4.5 ms Koopman-MPC) and the median targets of the
fast paths (1 ms, 50 us, :data:`drift.bench.timing.TARGETS_MS`).
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from ..bench.cases import CASE_NAMES, NMPC_CASES, PAPER_KMPC_MS, PAPER_NMPC_MS
from ..bench.timing import TARGETS_MS, BenchmarkResult
from ..vehicle.model import SAMPLE_TIME
from .style import COLORS

__all__ = ["plot_solve_times"]


def plot_solve_times(
    result: BenchmarkResult, *, ax: plt.Axes | None = None, labels: dict[str, str] | None = None
) -> plt.Axes:
    """Box plots of the per-step wall times (ms) of every case of ``result``, with the reference lines.

    Parameters
    ----------
    result : BenchmarkResult
        From :func:`drift.bench.timing.run_benchmark` (it holds the per-step times).
    ax : matplotlib Axes, optional
        Axes to draw on; a new figure is made if None.
    labels : dict case name -> str, optional
        Tick labels; default the case names.

    Returns
    -------
    Axes

    Raises
    ------
    ValueError
        ``result`` holds no per-step times of a case.
    """
    names = [n for n in CASE_NAMES if n in result.wall_ms]
    if not names or any(np.size(result.wall_ms[n]) == 0 for n in names):
        raise ValueError("the benchmark result holds no per-step times to plot")
    if ax is None:
        _, ax = plt.subplots(figsize=(7.0, 3.4))
    labels = labels or {}
    y = np.arange(len(names))[::-1]
    colors = [COLORS["proposed"] if n in ("nmpc", "kmpc") else COLORS["comparison"] for n in names]
    box = ax.boxplot(
        [result.wall_ms[n] for n in names],
        positions=y,
        orientation="horizontal",
        whis=(5, 95),
        widths=0.55,
        patch_artist=True,
        flierprops={"marker": ".", "markersize": 2, "alpha": 0.4},
        medianprops={"color": "k"},
    )
    for patch, c in zip(box["boxes"], colors):
        patch.set(facecolor="white", edgecolor=c)
    ax.plot(
        [np.median(result.solver_ms[n]) for n in names],
        y,
        "x",
        color=COLORS["reference"],
        markersize=5,
        label="solver's own time (median)",
    )
    ts = 1e3 * SAMPLE_TIME
    ax.axvline(ts, color=COLORS["constraint"], lw=1.4, label=f"$T_s$ = {ts:.0f} ms")
    lines = (
        (PAPER_NMPC_MS, "512 ms", "0.35", ":"),
        (PAPER_KMPC_MS, "4.5 ms", "0.35", ":"),
        (TARGETS_MS["nmpc"], "1 ms", "tab:green", "--"),
        (TARGETS_MS["kmpc"], "50 µs", "tab:green", "--"),
    )
    for value, text, color, style in lines:
        ax.axvline(value, color=color, lw=1.0, linestyle=style)
        ax.text(
            value, 1.01, text, transform=ax.get_xaxis_transform(), va="bottom", ha="center", fontsize=6.5, color=color
        )
    ax.plot([], [], color="0.35", linestyle=":", label="paper: NMPC 512 ms, Koopman-MPC 4.5 ms")
    ax.plot([], [], color="tab:green", linestyle="--", label="median targets: nmpc 1 ms, kmpc 50 µs")
    ax.axhline(len(names) - len(NMPC_CASES) - 0.5, color="0.8", lw=0.8)
    ax.set_yticks(y, [labels.get(n, n) for n in names], fontsize=7)
    ax.set_xscale("log")
    ax.set_xlim(right=max(ax.get_xlim()[1], 2 * PAPER_NMPC_MS))
    ax.set_xlabel("wall time per closed-loop step (ms)")
    ax.legend(fontsize=6.5, loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=2)
    return ax
