"""Scoring a family of readings: the printed value of each affected number against the reproduced one."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .families import ReadingFamily

# ================================================================ the scores
__all__ = ["printed_value", "relative_error", "NumberScore", "FamilyScore", "score_family"]


def printed_value(claims: Sequence, key: str) -> Any:
    """The printed value of result ``key`` in ``claims``, or the list of ``key.0``, ``key.1``, ... if printed by parts.

    Parameters
    ----------
    claims : sequence of :class:`drift.report.Claim`
        As loaded by :func:`drift.report.load_claims`.
    key : str
        Result key of a claim (``Claim.result``), e.g. ``"terminal.K"`` or ``"equilibrium.vx20.x_ref"``.

    Returns
    -------
    float, bool or nested list
        The claim's ``paper`` value.

    Raises
    ------
    KeyError
        Neither ``key`` nor ``key.0`` is a result key of ``claims``.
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
    """|reproduced - paper| / |paper|, the largest element for a matrix (the report's definition).

    Elements printed as 0 contribute their absolute error.  With ``norm``, the
    ratio of norms ||reproduced - paper|| / ||paper|| (Frobenius) instead, which
    weighs the elements by their size.

    Parameters
    ----------
    reproduced : float, array_like or None
        Reproduced value (same shape as ``paper``).
    paper : float, bool or array_like
        Printed value.
    norm : bool
        Ratio of Frobenius norms instead of the largest elementwise ratio.  Default: False.

    Returns
    -------
    float or None
        None for a truth value or a missing reproduced value.

    Raises
    ------
    ValueError
        The shapes differ.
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


def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    return value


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
    number : str
        Its name in the reading's record (e.g. ``"K"``).
    claim : str
        Result key of the claim in ``paper/claims.json``.
    paper : float, bool or nested list
        The printed value.
    reproduced : float, bool, nested list or None
        The value under the reading (None: not computed).
    relative_error : float or None
        :func:`relative_error`, the largest element (None for a truth value).
    relative_error_norm : float or None
        :func:`relative_error` with ``norm=True``, ||reproduced - paper|| / ||paper|| (Frobenius).
    """

    number: str
    claim: str
    paper: Any
    reproduced: Any
    relative_error: float | None
    relative_error_norm: float | None


@dataclass(frozen=True)
class FamilyScore:
    """The scores of every reading of a family.

    Attributes
    ----------
    family : ReadingFamily
        The family, with its default and rule.
    values : dict str -> dict
        JSON-ready values per scored reading (every affected number, and more).
    numbers : dict str -> tuple of NumberScore
        Per scored reading, each affected number against the paper.
    seconds : dict str -> float
        Wall time per reading (s); not part of :meth:`record`.
    """

    family: ReadingFamily
    values: dict
    numbers: dict
    seconds: dict = field(default_factory=dict)

    def relative_errors(self, reading: str, norm: bool = False) -> dict[str, float | None]:
        """``{number: relative error}`` of one scored reading.

        Parameters
        ----------
        reading : str
            One of the scored readings (the keys of :attr:`values`).
        norm : bool
            The ratio of norms (:attr:`NumberScore.relative_error_norm`) instead of the largest element.

        Returns
        -------
        dict str -> float or None

        Raises
        ------
        ValueError
            ``reading`` was not scored.
        """
        if reading not in self.numbers:
            raise ValueError(f"reading must be one of the scored {tuple(self.numbers)}, got {reading!r}")
        return {n.number: n.relative_error_norm if norm else n.relative_error for n in self.numbers[reading]}

    def record(self) -> dict:
        """JSON-ready record ``{"default", "rule", "library", "paper", <reading>: {..., "relative_error"}}``.

        Returns
        -------
        dict
            The values of each scored reading with their ``"relative_error"`` (largest element) and
            ``"relative_error_norm"`` (ratio of norms) per affected number, the printed values
            (``"paper"``), the rule's default and the library's reading.
        """
        out: dict[str, Any] = {
            "default": self.family.default,
            "rule": self.family.rule,
            "library": self.family.library,
            "paper": {num: _jsonable(paper) for num, paper in self.paper.items()},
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
        """One row per reading and affected number, for a report table.

        Returns
        -------
        list of dict
            ``{"family", "reading", "default", "number", "claim", "paper", "reproduced", "relative_error",
            "relative_error_norm"}``.
        """
        return [
            {
                "family": self.family.name,
                "reading": name,
                "default": name == self.family.default,
                "number": n.number,
                "claim": n.claim,
                "paper": _jsonable(n.paper),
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
    """Score readings of ``family``: ``compute(name)`` gives the values, compared with the printed numbers.

    Parameters
    ----------
    family : ReadingFamily
        The family scored.
    compute : callable
        ``compute(reading_name) -> mapping`` of the reading's values; each affected number is looked up in it
        by its (dotted) name.
    claims : sequence of :class:`drift.report.Claim`
        As loaded by :func:`drift.report.load_claims`.
    readings : sequence of str, optional
        The readings to score; all of the family's by default.

    Returns
    -------
    FamilyScore

    Raises
    ------
    ValueError
        An unknown reading, or a reproduced value whose shape differs from the printed one.
    KeyError
        A printed value is missing from ``claims``.
    """
    names = family.names if readings is None else tuple(family.reading(r).name for r in readings)
    printed = {key: printed_value(claims, key) for _, key in family.readings[0].affects}
    values, numbers, seconds = {}, {}, {}
    for name in names:
        t0 = time.perf_counter()
        v = _jsonable(dict(compute(name)))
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
