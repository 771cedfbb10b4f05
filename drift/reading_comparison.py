"""Which reading of the rear friction circle (4c) reproduces Section 2 best.

The paper says that (4c) "is used to calculate the maximum lateral force of
the rear tire" without saying how (see :mod:`drift.tire` for the readings).
This module scores a reading against what the paper prints for it: the
reference equilibria (36) and (43), and Fig. 2's count of equilibria, "three
for delta_f in [-3, 3] deg, otherwise only one" (v_x = 20 m/s).  The printed
numbers are read from ``paper/claims.json`` (:func:`paper_references`), so
they are typed in one place only.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from .equilibria import find_equilibria, find_equilibrium
from .model import VehicleModel

__all__ = [
    "REFERENCE_STEERING",
    "paper_references",
    "reference_record",
    "equilibrium_counts",
    "count_claim_holds",
    "relative_errors",
    "ReadingScore",
    "score_reading",
    "best_reading",
]

REFERENCE_STEERING = float(np.deg2rad(-10.0))
"""Steering angle delta_f^ref of (36) and (43) (rad)."""

Target = tuple[float, np.ndarray, np.ndarray]
"""(v_x (m/s), printed x_ref (3,), printed u_ref (2,))."""


def paper_references(claims: Sequence, keys: Sequence[str] = ("vx20", "vx30")) -> dict[str, Target]:
    """The printed references (36) and (43), from the claims of ``paper/claims.json``.

    Parameters
    ----------
    claims : sequence of :class:`drift.report.Claim`
        As loaded by :func:`drift.report.load_claims`.
    keys : sequence of str
        Result keys ``equilibrium.<key>`` whose printed values to collect.

    Returns
    -------
    dict key -> (v_x, x_ref, u_ref)
        Raises :class:`KeyError` if a printed component is missing.
    """
    by_result = {c.result: c.paper for c in claims}
    out: dict[str, Target] = {}
    for key in keys:
        try:
            x = np.array([by_result[f"equilibrium.{key}.x_ref.{i}"] for i in range(3)], dtype=float)
            u = np.array([by_result[f"equilibrium.{key}.u_ref.{i}"] for i in range(2)], dtype=float)
        except KeyError as exc:
            raise KeyError(f"claims.json has no printed value for {exc.args[0]}") from None
        out[key] = (float(x[2]), x, u)
    return out


def reference_record(model: VehicleModel, vx: float, delta: float = REFERENCE_STEERING) -> dict:
    """The reference equilibrium at (delta_f (rad), v_x (m/s)) as stored in ``results.json``.

    ``{"delta_deg", "x_ref": [v_y, gamma, v_x], "u_ref": [F_yf, F_xr]}``, the exact root of
    :func:`drift.equilibria.find_equilibrium` (SI units, delta in degrees).
    """
    e = find_equilibrium(model, delta, vx)
    return {"delta_deg": float(np.rad2deg(delta)), "x_ref": [float(v) for v in e.x], "u_ref": [float(v) for v in e.u]}


def equilibrium_counts(model: VehicleModel, deltas_deg: Sequence[float], vx: float, **kwargs) -> dict[str, int]:
    """Number of equilibria for each steering angle in ``deltas_deg`` (deg) at v_x (m/s), keyed by the angle's text.

    Extra keyword arguments go to :func:`drift.equilibria.find_equilibria` (e.g. ``front_branch``).
    """
    return {f"{float(d):g}": len(find_equilibria(model, float(np.deg2rad(d)), vx, **kwargs)) for d in deltas_deg}


def count_claim_holds(counts: Mapping[str, int], band_deg: float = 3.0) -> bool:
    """Fig. 2's claim: exactly three equilibria for |delta_f| <= band_deg, exactly one otherwise."""
    return all(n == (3 if abs(float(d)) <= band_deg else 1) for d, n in counts.items())


def relative_errors(record: Mapping, target: Target) -> np.ndarray:
    """|reproduced - printed| / |printed| for [v_y, gamma, v_x, F_yf, F_xr] (-)."""
    _, x_p, u_p = target
    ours = np.r_[record["x_ref"], record["u_ref"]]
    paper = np.r_[x_p, u_p]
    return np.abs(ours - paper) / np.abs(paper)


@dataclass(frozen=True)
class ReadingScore:
    """How one reading of (4c) compares with the paper.

    Attributes
    ----------
    reading : str
        The ``rear_limit`` of :class:`drift.model.VehicleModel`.
    references : dict key -> record
        :func:`reference_record` for each target.
    counts : dict
        :func:`equilibrium_counts` over the sweep of Fig. 2.
    count_claim_holds : bool
        :func:`count_claim_holds` of ``counts``.
    mean_rel_error : float
        Mean of :func:`relative_errors` over every printed component of every target (-).
    """

    reading: str
    references: dict
    counts: dict
    count_claim_holds: bool
    mean_rel_error: float

    def as_dict(self) -> dict:
        """JSON-ready form (the keys of ``rear_limit.readings.<reading>``)."""
        return {**self.references, "count_claim_holds": self.count_claim_holds, "mean_rel_error": self.mean_rel_error}


def score_reading(model: VehicleModel, targets: Mapping[str, Target], deltas_deg: Sequence[float],
                  vx_count: float = 20.0) -> ReadingScore:
    """Score ``model``'s reading of (4c) against ``targets`` and the count claim of Fig. 2."""
    refs = {key: reference_record(model, t[0]) for key, t in targets.items()}
    counts = equilibrium_counts(model, deltas_deg, vx_count)
    err = float(np.mean(np.concatenate([relative_errors(refs[k], t) for k, t in targets.items()])))
    return ReadingScore(model.rear_limit, refs, counts, count_claim_holds(counts), err)


def best_reading(scores: Mapping[str, ReadingScore]) -> str | None:
    """The reading with the lowest mean relative error among those that satisfy the count claim (None if none does)."""
    ok = [(s.mean_rel_error, r) for r, s in scores.items() if s.count_claim_holds]
    return min(ok)[1] if ok else None
