"""The readings of the rear friction circle (4c), scored against the references (36), (43) and Fig. 2's count.
``claims`` are those of :func:`drift.report.load_claims`, ``model`` a :class:`~drift.vehicle.model.VehicleModel` with
the reading in question; steering angles are in degrees, as Fig. 2 prints them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ...scenarios import NMPC_REFERENCE
from ...vehicle.equilibria import find_equilibria, find_equilibrium
from ...vehicle.model import VehicleModel

__all__ = [
    "REFERENCE_STEERING",
    "PrintedReference",
    "paper_references",
    "reference_record",
    "equilibrium_counts",
    "count_claim_holds",
    "relative_errors",
    "ReadingScore",
    "score_reading",
    "best_reading",
]


REFERENCE_STEERING = NMPC_REFERENCE[0]
"""Steering angle delta_f^ref of (36) and (43) (rad)."""

PrintedReference = tuple[float, np.ndarray, np.ndarray]
"""A printed reference: (v_x (m/s), x_ref (3,) (m/s, rad/s, m/s), u_ref (2,) (N))."""


def paper_references(claims: Sequence, keys: Sequence[str] = ("vx20", "vx30")) -> dict[str, PrintedReference]:
    """The printed references (36) and (43) by key; KeyError if a component ``equilibrium.<key>.x_ref.<i>`` or
    ``.u_ref.<i>`` is missing.

    Parameters
    ----------
    claims : sequence of Claim
    keys : sequence of str
        Result keys ``equilibrium.<key>`` to collect.
    """
    by_result = {c.result: c.paper for c in claims}
    out: dict[str, PrintedReference] = {}
    for key in keys:
        try:
            x = np.array([by_result[f"equilibrium.{key}.x_ref.{i}"] for i in range(3)], dtype=float)
            u = np.array([by_result[f"equilibrium.{key}.u_ref.{i}"] for i in range(2)], dtype=float)
        except KeyError as exc:
            raise KeyError(f"claims.json has no printed value for {exc.args[0]}") from None
        out[key] = (float(x[2]), x, u)
    return out


def reference_record(model: VehicleModel, vx: float, delta: float = REFERENCE_STEERING) -> dict:
    """``{"delta_deg", "x_ref", "u_ref"}`` of the reference equilibrium at (delta_f, v_x); ValueError unless there is
    exactly one.

    Parameters
    ----------
    model : VehicleModel
    vx, delta : float (m/s, rad)
    """
    e = find_equilibrium(model, delta, vx)
    return {"delta_deg": float(np.rad2deg(delta)), "x_ref": [float(v) for v in e.x], "u_ref": [float(v) for v in e.u]}


def equilibrium_counts(model: VehicleModel, deltas_deg: Sequence[float], vx: float, **kwargs) -> dict[str, int]:
    """Number of equilibria at each steering angle and v_x, keyed by ``f"{delta:g}"``.

    Parameters
    ----------
    model : VehicleModel
    deltas_deg : sequence of float
        Steering angles delta_f (deg), e.g. the sweep of Fig. 2.
    vx : float
        v_x (m/s), > 0.
    **kwargs
        Of :func:`~drift.vehicle.equilibria.find_equilibria` (e.g. ``front_branch``).
    """
    return {f"{float(d):g}": len(find_equilibria(model, float(np.deg2rad(d)), vx, **kwargs)) for d in deltas_deg}


def count_claim_holds(counts: Mapping[str, int], band_deg: float = 3.0) -> bool:
    """Fig. 2's claim: exactly three equilibria for |delta_f| <= band_deg, exactly one otherwise.

    Parameters
    ----------
    counts : mapping str -> int
        Of :func:`equilibrium_counts` (True if empty).
    band_deg : float (deg)
    """
    return all(n == (3 if abs(float(d)) <= band_deg else 1) for d, n in counts.items())


def relative_errors(record: Mapping, target: PrintedReference) -> np.ndarray:
    """|reproduced - printed| / |printed| of [v_y, gamma, v_x, F_yf, F_xr], ndarray (5,) (-).

    Parameters
    ----------
    record : mapping
        Of :func:`reference_record`.
    target : PrintedReference
    """
    _, x_p, u_p = target
    ours = np.r_[record["x_ref"], record["u_ref"]]
    paper = np.r_[x_p, u_p]
    return np.abs(ours - paper) / np.abs(paper)


@dataclass(frozen=True)
class ReadingScore:
    """How one reading of (4c) compares with the paper."""

    reading: str
    """The ``rear_limit`` of :class:`drift.vehicle.model.VehicleModel`."""
    references: dict
    """:func:`reference_record` of each target, by key."""
    counts: dict
    """:func:`equilibrium_counts` over the sweep of Fig. 2."""
    count_claim_holds: bool
    """:func:`count_claim_holds` of ``counts``."""
    mean_rel_error: float
    """Mean of :func:`relative_errors` over every printed component of every target (-)."""

    def as_dict(self) -> dict:
        """The record ``readings.rear_limit.<reading>``: the references, ``count_claim_holds``, ``mean_rel_error``."""
        return {**self.references, "count_claim_holds": self.count_claim_holds, "mean_rel_error": self.mean_rel_error}


def score_reading(
    model: VehicleModel, targets: Mapping[str, PrintedReference], deltas_deg: Sequence[float], vx_count: float = 20.0
) -> ReadingScore:
    """Score ``model``'s reading of (4c) against ``targets`` and Fig. 2's count claim.

    Parameters
    ----------
    model : VehicleModel
    targets : mapping key -> PrintedReference
        Each reproduced at its v_x and :data:`REFERENCE_STEERING`.
    deltas_deg, vx_count : sequence of float, float
        Steering angles (deg) and v_x (m/s) of the count claim.
    """
    refs = {key: reference_record(model, t[0]) for key, t in targets.items()}
    counts = equilibrium_counts(model, deltas_deg, vx_count)
    err = float(np.mean(np.concatenate([relative_errors(refs[k], t) for k, t in targets.items()])))
    return ReadingScore(model.rear_limit, refs, counts, count_claim_holds(counts), err)


def best_reading(scores: Mapping[str, ReadingScore]) -> str | None:
    """The reading with the lowest mean relative error among those that satisfy the count claim, or None (a score,
    not the rule: :data:`~drift.studies.readings.REAR_LIMIT_RULE` fixes the default).

    Parameters
    ----------
    scores : mapping str -> ReadingScore
    """
    ok = [(s.mean_rel_error, r) for r, s in scores.items() if s.count_claim_holds]
    return min(ok)[1] if ok else None
