"""The readings of the rear friction circle (4c), scored against the references (36), (43) and Fig. 2's count."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ...scenarios import (
    NMPC_REFERENCE,
)
from ...vehicle.equilibria import find_equilibria, find_equilibrium
from ...vehicle.model import VehicleModel

__all__ = [
    "REFERENCE_STEERING",
    "Target",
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
"""Steering angle delta_f^ref of (36) and (43) (rad), :data:`drift.scenarios.NMPC_REFERENCE`."""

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
        v_x (m/s), the printed x_ref = [v_y, gamma, v_x] (3,) (m/s, rad/s, m/s) and
        u_ref = [F_yf, F_xr] (2,) (N); v_x is the third component of x_ref.

    Raises
    ------
    KeyError
        A printed component ``equilibrium.<key>.x_ref.<i>`` or ``.u_ref.<i>`` is missing from ``claims``.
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
    :func:`drift.vehicle.equilibria.find_equilibrium` (SI units, delta in degrees).

    Parameters
    ----------
    model : VehicleModel
        The vehicle, with its reading of (4c).
    vx : float
        Longitudinal velocity v_x^eq (m/s), > 0.
    delta : float
        Steering angle delta_f^eq (rad); :data:`REFERENCE_STEERING` by default.

    Returns
    -------
    dict
        ``"delta_deg"`` (deg), ``"x_ref"`` (m/s, rad/s, m/s) and ``"u_ref"`` (N), as lists of float.

    Raises
    ------
    ValueError
        ``delta`` or ``vx`` is invalid, or there is not exactly one equilibrium at (delta_f, v_x)
        (:func:`~drift.vehicle.equilibria.find_equilibrium`).
    """
    e = find_equilibrium(model, delta, vx)
    return {"delta_deg": float(np.rad2deg(delta)), "x_ref": [float(v) for v in e.x], "u_ref": [float(v) for v in e.u]}


def equilibrium_counts(model: VehicleModel, deltas_deg: Sequence[float], vx: float, **kwargs) -> dict[str, int]:
    """Number of equilibria for each steering angle in ``deltas_deg`` (deg) at v_x (m/s), keyed by the angle's text.

    Extra keyword arguments go to :func:`drift.vehicle.equilibria.find_equilibria` (e.g. ``front_branch``).

    Parameters
    ----------
    model : VehicleModel
        The vehicle, with its reading of (4c).
    deltas_deg : sequence of float
        Steering angles delta_f (deg), e.g. the sweep of Fig. 2.
    vx : float
        Longitudinal velocity v_x (m/s), > 0.
    **kwargs
        Keyword arguments of :func:`~drift.vehicle.equilibria.find_equilibria`.

    Returns
    -------
    dict str -> int
        Number of equilibria, keyed by ``f"{delta:g}"`` of each angle in degrees.

    Raises
    ------
    ValueError
        :func:`~drift.vehicle.equilibria.find_equilibria` rejects an angle or ``vx``.
    """
    return {f"{float(d):g}": len(find_equilibria(model, float(np.deg2rad(d)), vx, **kwargs)) for d in deltas_deg}


def count_claim_holds(counts: Mapping[str, int], band_deg: float = 3.0) -> bool:
    """Fig. 2's claim: exactly three equilibria for |delta_f| <= band_deg, exactly one otherwise.

    Parameters
    ----------
    counts : mapping str -> int
        Number of equilibria keyed by the steering angle in degrees as text, as returned by
        :func:`equilibrium_counts`.
    band_deg : float
        Half width of the band of three equilibria (deg).

    Returns
    -------
    bool
        True if every entry of ``counts`` agrees with the claim (also when ``counts`` is empty).

    Raises
    ------
    ValueError
        A key of ``counts`` is not a number.
    """
    return all(n == (3 if abs(float(d)) <= band_deg else 1) for d, n in counts.items())


def relative_errors(record: Mapping, target: Target) -> np.ndarray:
    """|reproduced - printed| / |printed| for [v_y, gamma, v_x, F_yf, F_xr] (-).

    Parameters
    ----------
    record : mapping
        With ``"x_ref"`` (3 floats, m/s, rad/s, m/s) and ``"u_ref"`` (2 floats, N), as returned by
        :func:`reference_record`.
    target : (float, ndarray (3,), ndarray (2,))
        (v_x (m/s), printed x_ref, printed u_ref), as returned by :func:`paper_references`.

    Returns
    -------
    ndarray (5,)
        Relative error of each component (-).
    """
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
        The ``rear_limit`` of :class:`drift.vehicle.model.VehicleModel`.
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
        """JSON-ready form (the keys of ``rear_limit.readings.<reading>``).

        Returns
        -------
        dict
            ``references`` (one record per target key), ``"count_claim_holds"`` and ``"mean_rel_error"``.
        """
        return {**self.references, "count_claim_holds": self.count_claim_holds, "mean_rel_error": self.mean_rel_error}


def score_reading(
    model: VehicleModel, targets: Mapping[str, Target], deltas_deg: Sequence[float], vx_count: float = 20.0
) -> ReadingScore:
    """Score ``model``'s reading of (4c) against ``targets`` and the count claim of Fig. 2.

    Parameters
    ----------
    model : VehicleModel
        The vehicle with the reading of (4c) to score (its ``rear_limit``).
    targets : mapping key -> (v_x, x_ref, u_ref)
        Printed references, as returned by :func:`paper_references`; each is reproduced at its
        v_x (m/s) and :data:`REFERENCE_STEERING`.
    deltas_deg : sequence of float
        Steering angles delta_f of the count claim of Fig. 2 (deg).
    vx_count : float
        Longitudinal velocity of the count claim (m/s).

    Returns
    -------
    ReadingScore

    Raises
    ------
    ValueError
        :func:`reference_record` or :func:`equilibrium_counts` fails (e.g. no unique reference equilibrium).
    """
    refs = {key: reference_record(model, t[0]) for key, t in targets.items()}
    counts = equilibrium_counts(model, deltas_deg, vx_count)
    err = float(np.mean(np.concatenate([relative_errors(refs[k], t) for k, t in targets.items()])))
    return ReadingScore(model.rear_limit, refs, counts, count_claim_holds(counts), err)


def best_reading(scores: Mapping[str, ReadingScore]) -> str | None:
    """The reading with the lowest mean relative error among those that satisfy the count claim (None if none does).

    A score, not the rule: the default reading of (4c) is fixed by :data:`REAR_LIMIT_RULE`.

    Parameters
    ----------
    scores : mapping str -> ReadingScore
        Score of each reading, keyed by the reading's name.

    Returns
    -------
    str or None
        The key of the best reading in ``scores``.
    """
    ok = [(s.mean_rel_error, r) for r, s in scores.items() if s.count_claim_holds]
    return min(ok)[1] if ok else None
