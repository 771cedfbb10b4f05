"""Scoring a family of readings: the printed value of each affected number against the reproduced one.

The relative error of a number is |reproduced - paper| / |paper|, the largest element for a matrix (elements
printed as 0 contribute their absolute error), or the ratio of Frobenius norms; ``claims`` are the
:class:`drift.report.Claim` objects of :func:`drift.report.load_claims`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...results import jsonable
from .families import ReadingFamily

__all__ = ["printed_value", "relative_error", "NumberScore", "FamilyScore", "score_family"]


def printed_value(claims: Sequence, key: str) -> Any:
    """The printed value of result ``key`` (e.g. ``"terminal.K"``) in ``claims``, or the list of ``key.0``,
    ``key.1``, ... if printed by parts; KeyError if neither is there.

    Parameters
    ----------
    claims : sequence of Claim
    key : str
    """
    by_result = {c.result: c.paper for c in claims}
    if key in by_result:
        return by_result[key]
    parts = []
    while f"{key}.{len(parts)}" in by_result:
        parts.append(by_result[f"{key}.{len(parts)}"])
    if not parts:
        raise KeyError(f"claims.json has no printed value for {key}")
    return parts


def relative_error(reproduced: Any, paper: Any, norm: bool = False) -> float | None:
    """The relative error of ``reproduced`` (module docstring); None for a truth value or a missing reproduced value;
    ValueError if the shapes differ.

    Parameters
    ----------
    reproduced, paper : float, bool, array_like or None
    norm : bool
        Ratio of Frobenius norms instead of the largest elementwise ratio.
    """
    if reproduced is None or isinstance(paper, bool) or isinstance(reproduced, bool):
        return None
    r, p = np.asarray(reproduced, dtype=float), np.asarray(paper, dtype=float)
    if r.shape != p.shape:
        raise ValueError(f"reproduced value of shape {r.shape} does not match the printed shape {p.shape}")
    err, scale = np.abs(r - p), np.abs(p)
    if norm:
        return float(np.linalg.norm(err) / np.linalg.norm(scale)) if np.any(scale > 0) else float(np.linalg.norm(err))
    return float(np.max(np.where(scale > 0, err / np.where(scale > 0, scale, 1.0), err)))


def _lookup(values: Mapping, dotted: str) -> Any:
    out: Any = values
    for part in dotted.split("."):
        if not isinstance(out, Mapping) or part not in out:
            return None
        out = out[part]
    return out


@dataclass(frozen=True)
class NumberScore:
    """One printed number under one reading.

    Attributes
    ----------
    number, claim : str
        Its name in the reading's record (e.g. ``"K"``) and the result key of its claim.
    paper, reproduced : float, bool or nested list
        The printed value and the value under the reading (None: not computed).
    relative_error, relative_error_norm : float or None
        :func:`relative_error`, elementwise and of norms.
    """

    number: str
    claim: str
    paper: Any
    reproduced: Any
    relative_error: float | None
    relative_error_norm: float | None


@dataclass(frozen=True)
class FamilyScore:
    """The scores of every reading of a family, by scored reading.

    Attributes
    ----------
    family : ReadingFamily
    values : dict str -> dict
        JSON-ready values (every affected number, and more).
    numbers : dict str -> tuple of NumberScore
    seconds : dict str -> float
        Wall time (s); not part of :meth:`record`.
    """

    family: ReadingFamily
    values: dict
    numbers: dict
    seconds: dict = field(default_factory=dict)

    def relative_errors(self, reading: str, norm: bool = False) -> dict[str, float | None]:
        """``{number: relative error}`` of one scored reading (ValueError for another).

        Parameters
        ----------
        reading : str
        norm : bool
            The ratio of norms instead of the largest element.
        """
        if reading not in self.numbers:
            raise ValueError(f"reading must be one of the scored {tuple(self.numbers)}, got {reading!r}")
        return {n.number: n.relative_error_norm if norm else n.relative_error for n in self.numbers[reading]}

    def record(self) -> dict:
        """JSON-ready record ``{"default", "rule", "library", "paper", <reading>: {..., "relative_error",
        "relative_error_norm"}}``."""
        out: dict[str, Any] = {
            "default": self.family.default,
            "rule": self.family.rule,
            "library": self.family.library,
            "paper": {num: jsonable(paper, digits=None) for num, paper in self.paper.items()},
        }
        for name in self.numbers:
            out[name] = {
                **self.values[name],
                "relative_error": self.relative_errors(name),
                "relative_error_norm": self.relative_errors(name, norm=True),
            }
        return out

    @property
    def paper(self) -> dict[str, Any]:
        """``{number: printed value}`` of the affected numbers."""
        first = next(iter(self.numbers.values()), ())
        return {n.number: n.paper for n in first}

    def table(self) -> list[dict]:
        """One row ``{"family", "reading", "default", "number", "claim", "paper", "reproduced", "relative_error",
        "relative_error_norm"}`` per reading and affected number, for a report table."""
        return [
            {
                "family": self.family.name,
                "reading": name,
                "default": name == self.family.default,
                "number": n.number,
                "claim": n.claim,
                "paper": jsonable(n.paper, digits=None),
                "reproduced": n.reproduced,
                "relative_error": n.relative_error,
                "relative_error_norm": n.relative_error_norm,
            }
            for name in self.numbers
            for n in self.numbers[name]
        ]


def score_family(
    family: ReadingFamily, compute: Callable[[str], Mapping], claims: Sequence, readings: Sequence[str] | None = None
) -> FamilyScore:
    """Score readings of ``family`` against the printed numbers.

    Parameters
    ----------
    family : ReadingFamily
    compute : callable
        ``compute(reading_name) -> mapping`` in which each affected number is looked up by its dotted name.
    claims : sequence of Claim
    readings : sequence of str, optional
        Default: all of the family's.

    Raises
    ------
    ValueError
        An unknown reading, a shape unlike the printed one, or a non-finite value.
    TypeError
        A value with no JSON form (:func:`drift.results.jsonable`).
    KeyError
        A printed value missing from ``claims``.
    """
    names = family.names if readings is None else tuple(family.reading(r).name for r in readings)
    printed = {key: printed_value(claims, key) for _, key in family.readings[0].affects}
    values, numbers, seconds = {}, {}, {}
    for name in names:
        t0 = time.perf_counter()
        v = jsonable(dict(compute(name)), digits=None)
        seconds[name] = time.perf_counter() - t0
        values[name] = v
        numbers[name] = tuple(
            NumberScore(
                num,
                key,
                printed[key],
                _lookup(v, num),
                relative_error(_lookup(v, num), printed[key]),
                relative_error(_lookup(v, num), printed[key], norm=True),
            )
            for num, key in family.reading(name).affects
        )
    return FamilyScore(family, values, numbers, seconds)
