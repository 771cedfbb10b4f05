"""Outcome rates of Monte-Carlo studies with their 95 % Wilson score intervals.

A rate of k successes in n independent runs has the Wilson score interval (Wilson, 1927)

    centre = (k + z^2/2) / (n + z^2),  half-width = z / (n + z^2) * sqrt(k (n - k) / n + z^2 / 4),

recommended over the Wald interval by Brown, Cai & DasGupta (2001). ValueError for arguments out of range.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["Z_95", "Rate", "wilson_interval", "binned_rates"]

Z_95 = 1.959963984540054
"""The 97.5 % quantile of the standard normal distribution: z of a two-sided 95 % interval."""


@dataclass(frozen=True)
class Rate:
    """A rate k / n with its Wilson score interval."""

    successes: int
    """k, the runs with the outcome."""
    n: int
    """Runs, >= 0."""
    rate: float
    """k / n (NaN for n = 0)."""
    low: float
    """Lower bound of the interval (0 for n = 0: nothing is known)."""
    high: float
    """Upper bound of the interval (1 for n = 0)."""
    confidence: float = 0.95
    """Nominal coverage of the interval."""

    def as_dict(self) -> dict:
        """``successes``, ``n``, ``rate``, ``low`` and ``high``, JSON-ready (a NaN rate becomes None)."""
        rate = None if math.isnan(self.rate) else self.rate
        return {"successes": self.successes, "n": self.n, "rate": rate, "low": self.low, "high": self.high}


def wilson_interval(successes: int, n: int, z: float = Z_95) -> Rate:
    """The rate ``successes / n`` with its Wilson score interval.

    Parameters
    ----------
    successes, n : int
        0 <= k <= n.
    z : float
        Normal quantile, > 0.
    """
    for name, v in (("n", n), ("successes", successes)):
        if isinstance(v, bool) or int(v) != v or v < 0:
            raise ValueError(f"{name} must be a non-negative integer, got {v!r}")
    k, n = int(successes), int(n)
    if k > n:
        raise ValueError(f"successes must be <= n = {n}, got {k}")
    if not (math.isfinite(z) and z > 0):
        raise ValueError(f"z must be a finite number > 0, got {z!r}")
    confidence = math.erf(z / math.sqrt(2.0))
    if n == 0:
        return Rate(0, 0, math.nan, 0.0, 1.0, confidence)
    z2 = z * z
    centre = (k + z2 / 2.0) / (n + z2)
    half = z / (n + z2) * math.sqrt(k * (n - k) / n + z2 / 4.0)
    rate = k / n
    # exact arithmetic puts the rate inside [centre - half, centre + half], with equality at k = 0 and k = n;
    # rounding can push an end past it by an ulp
    return Rate(k, n, rate, min(max(0.0, centre - half), rate), max(min(1.0, centre + half), rate), confidence)


def binned_rates(values: Sequence[float], outcomes: Sequence[bool], edges: Sequence[float]) -> list[dict]:
    """The rate of ``outcomes`` in each bin edges[i] <= value < edges[i + 1] (the last one closed), with Wilson
    intervals: ``low_edge``, ``high_edge``, ``centre`` and the keys of :meth:`Rate.as_dict`.

    Parameters
    ----------
    values : sequence of float
        The swept quantity of each run (e.g. the plant's mu), inside the edges.
    outcomes : sequence of bool
    edges : sequence of float
        Increasing, at least 2.
    """
    v = np.asarray(values, dtype=float)
    o = np.asarray(outcomes, dtype=bool)
    e = np.asarray(edges, dtype=float)
    if v.shape != o.shape or v.ndim != 1:
        raise ValueError(f"values and outcomes must be 1-D of the same length, got {v.shape} and {o.shape}")
    if e.ndim != 1 or len(e) < 2 or not np.all(np.diff(e) > 0) or not np.all(np.isfinite(e)):
        raise ValueError(f"edges must be at least 2 increasing finite numbers, got {list(edges)!r}")
    if not np.all(np.isfinite(v)):
        raise ValueError("values must be finite")
    outside = (v < e[0]) | (v > e[-1])
    if np.any(outside):
        raise ValueError(f"values {v[outside][:5].tolist()} lie outside the edges [{e[0]}, {e[-1]}]")
    idx = np.clip(np.searchsorted(e, v, side="right") - 1, 0, len(e) - 2)
    out = []
    for i in range(len(e) - 1):
        sel = idx == i
        rate = wilson_interval(int(np.sum(o[sel])), int(np.sum(sel)))
        out.append(
            {
                "low_edge": float(e[i]),
                "high_edge": float(e[i + 1]),
                "centre": float(0.5 * (e[i] + e[i + 1])),
                **rate.as_dict(),
            }
        )
    return out
