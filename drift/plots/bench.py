"""Figure of the solve-time benchmark (:mod:`drift.bench`): the per-step wall time of every case.

One horizontal box per case on a log axis (box 25th-75th percentile, line the median, whiskers 5th and 95th, dots single
steps), labelled with the problem it solves, a cross at the median of the solver's own time, and vertical lines at T_s,
at the paper's averages and at the median targets (:data:`drift.bench.timing.TARGETS_MS`).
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
    result : BenchmarkResult, from :func:`drift.bench.timing.run_benchmark`
        With per-step times of every case (else ValueError).
    ax : Axes, optional
    labels : dict case name -> str, optional
        The tick labels, default the case names; each followed by the case's problem
        (:meth:`~drift.bench.cases.Problem.label`) where the result records it.
    """
    names = [n for n in CASE_NAMES if n in result.wall_ms]
    if not names or any(np.size(result.wall_ms[n]) == 0 for n in names):
        raise ValueError("the benchmark result holds no per-step times to plot")
    if ax is None:
        _, ax = plt.subplots(figsize=(7.0, 4.2))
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
        (PAPER_NMPC_MS, "0.35", ":"),
        (PAPER_KMPC_MS, "0.35", ":"),
        (TARGETS_MS["nmpc"], "tab:green", "--"),
        (TARGETS_MS["kmpc"], "tab:green", "--"),
    )
    for value, color, style in lines:
        ax.axvline(value, color=color, lw=1.0, linestyle=style)
        ax.text(
            value,
            1.01,
            _duration(value),
            transform=ax.get_xaxis_transform(),
            va="bottom",
            ha="center",
            fontsize=6.5,
            color=color,
        )
    paper = f"paper: NMPC {_duration(PAPER_NMPC_MS)}, Koopman-MPC {_duration(PAPER_KMPC_MS)}"
    ax.plot([], [], color="0.35", linestyle=":", label=paper)
    targets = f"median targets: nmpc {_duration(TARGETS_MS['nmpc'])}, kmpc {_duration(TARGETS_MS['kmpc'])}"
    ax.plot([], [], color="tab:green", linestyle="--", label=targets)
    ax.axhline(len(names) - len(NMPC_CASES) - 0.5, color="0.8", lw=0.8)
    problems = {n: f"\n{result.problems[n].label()}" if n in result.problems else "" for n in names}
    ax.set_yticks(y, [labels.get(n, n) + problems[n] for n in names], fontsize=6.5)
    ax.set_xscale("log")
    ax.set_xlim(right=max(ax.get_xlim()[1], 2 * PAPER_NMPC_MS))
    ax.set_xlabel("wall time per closed-loop step (ms)")
    ax.legend(fontsize=6.5, loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=2)
    return ax


def _duration(ms: float) -> str:
    """A time in ms as people read it: ``"512 ms"``, ``"0.5 ms"``, ``"20 µs"``."""
    return f"{ms:g} ms" if ms >= 0.1 else f"{1e3 * ms:g} µs"
