"""The reproduction record: paper claims against reproduced results.

``paper/claims.json`` lists every number and qualitative statement of the
paper that a run of the notebooks can regenerate, with the printed value and
its printed precision, and the dotted key (see :mod:`drift.results`) under
which a notebook records the reproduced value in ``figures/results.json``.
``python -m drift.report`` compares the two and writes
``paper/REPRODUCTION.md``; the verdicts are computed, never typed.

Verdicts (the statuses counted in the summary line)
---------------------------------------------------
``matches``
    A reproduced result: |reproduced - paper| <= half a unit of the last
    printed decimal (for a matrix: every element), or the truth value of a
    qualitative claim equals the paper's.
``differs``
    Otherwise; the claim's ``if_differs`` text gives the known reason and its
    ``evidence`` names where that reason is computed (test or notebook).
``derived``
    A number that is arithmetic on inputs or on other rows (the claim's
    ``derived_from`` says on which), e.g. D_sf = -mu F_zf or x_0 = x_ref +
    Delta x_0: shown, compared, but not counted as a reproduced result.
``inconclusive``
    A qualitative claim that the computation can neither confirm nor refute
    (e.g. a timing whose spread over repeated runs contains the threshold, or
    a feasibility question no method here decides); the result is recorded as
    ``{"holds": null, "shown": ...}``.
``input``
    A value the paper gives as an input (Table 1, weights, horizons, initial
    states); the report shows the value the code used.
``input_differs``
    An input for which the code uses another value than the paper's printed
    one (the reason is given); counted apart.
``missing``
    No result is recorded under the claim's key yet.

A claim whose verdict depends on a reading of the paper that was chosen with
that same claim (``reading``) says so in its row.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .results import get, load_results, project_root

__all__ = [
    "STATUSES",
    "KINDS",
    "MISSING",
    "Claim",
    "Verdict",
    "load_claims",
    "lookup",
    "verdict",
    "render",
    "render_readings",
    "main",
]

STATUSES: tuple[str, ...] = ("matches", "differs", "inconclusive", "derived", "input", "input_differs", "missing")
"""The verdict statuses, in the order of the summary line."""

KINDS: tuple[str, ...] = ("number", "matrix", "bool", "input")
"""Kinds of claim: a printed scalar, a printed array (nested list), a
qualitative statement (its truth value), or an input taken from the paper."""

_REL_SLACK = 1e-9
"""Relative slack on the half-unit tolerance so that a value printed exactly
on the rounding boundary (e.g. 0.05 read back as 0.05000000000000001) is not
turned into a mismatch by binary floating point."""


class _Missing:
    """Sentinel for a result key absent from results.json."""

    _instance: _Missing | None = None

    def __new__(cls) -> _Missing:
        if cls._instance is None:
            cls._instance = super().__new__(cls)
        return cls._instance

    def __repr__(self) -> str:
        return "MISSING"


MISSING: Any = _Missing()
"""Passed to :func:`verdict` when results.json has no entry for the claim."""


@dataclass(frozen=True)
class Claim:
    """One claim of the paper (an entry of ``paper/claims.json``).

    Attributes
    ----------
    id : str
        Unique identifier, e.g. ``"eq36.x_ref.vy"``.
    section : str
        Heading of the report table the claim belongs to (a paper section).
    source : str
        Where the paper prints it (equation, figure, table, section).
    description : str
        What is claimed, in words.
    kind : {"number", "matrix", "bool", "input"}
        See :data:`KINDS`.
    paper : float, bool or nested list of float
        The value as printed in the paper (a truth value for ``bool``).
    decimals : int or nested list of int
        Printed precision as a number of decimals, per element for arrays if
        it differs between elements; ``None`` for ``bool`` claims.
    unit : str
        Unit of ``paper`` and of the reproduced value.
    result : str
        Dotted key into ``figures/results.json``.
    if_differs : str
        Known reason shown when the reproduced value differs.
    hardware_dependent : bool
        The reproduced value depends on the machine it runs on (timings).
    derived_from : str
        If the value is arithmetic on inputs or on other rows: on which (e.g.
        ``"Table 1: -mu F_zf"``); the verdict is then ``derived``.
    reading : str
        The reading of the paper chosen with this same claim that the verdict
        depends on (shown in the row), if any.
    evidence : str
        Where the reason of a ``differs`` (or an inconclusive or differing
        input) verdict is computed: notebook and cell, or test.
    if_inconclusive : str
        Why the computation decides neither way, shown for an ``inconclusive`` verdict.

    Raises
    ------
    ValueError
        ``id`` is empty; ``kind`` is not in :data:`KINDS`; ``result`` is not a
        non-empty string; ``paper`` does not fit ``kind`` (a bool for ``bool``;
        otherwise a finite number or rectangular nested list of finite numbers,
        a scalar for ``number`` and a nested list for ``matrix``); or, except
        for ``bool``, ``decimals`` are not non-negative integers or, as an
        array, their shape differs from the shape of ``paper``.
    """

    id: str
    section: str
    source: str
    description: str
    kind: str
    paper: Any
    decimals: Any
    unit: str
    result: str
    if_differs: str = ""
    hardware_dependent: bool = False
    derived_from: str = ""
    reading: str = ""
    evidence: str = ""
    if_inconclusive: str = ""

    def __post_init__(self) -> None:
        if not self.id:
            raise ValueError("claim without an id")
        if self.derived_from and self.kind == "input":
            raise ValueError(f"claim {self.id!r}: an input is not derived; drop derived_from or change the kind")
        if self.kind not in KINDS:
            raise ValueError(f"claim {self.id!r}: kind must be one of {KINDS}, got {self.kind!r}")
        if not isinstance(self.result, str) or not self.result:
            raise ValueError(f"claim {self.id!r}: result must be a dotted key, got {self.result!r}")
        if self.kind == "bool":
            if not isinstance(self.paper, bool):
                raise ValueError(f"claim {self.id!r}: a bool claim needs paper true/false, got {self.paper!r}")
            return
        paper = _as_array(self.paper, f"claim {self.id!r}: paper")
        if self.kind == "number" and paper.ndim != 0:
            raise ValueError(f"claim {self.id!r}: a number claim needs a scalar paper value, got {self.paper!r}")
        if self.kind == "matrix" and paper.ndim == 0:
            raise ValueError(f"claim {self.id!r}: a matrix claim needs a (nested) list, got {self.paper!r}")
        decimals = np.asarray(self.decimals)
        if decimals.dtype.kind not in "iu" or np.any(decimals < 0):
            raise ValueError(f"claim {self.id!r}: decimals must be non-negative integers, got {self.decimals!r}")
        if decimals.ndim != 0 and decimals.shape != paper.shape:
            raise ValueError(
                f"claim {self.id!r}: decimals shape {decimals.shape} does not match paper shape {paper.shape}"
            )

    @classmethod
    def from_dict(cls, data: dict) -> Claim:
        """Build a claim from its JSON object, rejecting unknown fields.

        Parameters
        ----------
        data : dict
            One entry of ``"claims"`` in ``paper/claims.json``: the fields of
            :class:`Claim` by name (``if_differs`` and ``hardware_dependent`` may be omitted).

        Returns
        -------
        Claim

        Raises
        ------
        ValueError
            ``data`` has an unknown field, lacks a required field, or fails the
            checks of :class:`Claim`.
        """
        known = {f for f in cls.__dataclass_fields__}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"claim {data.get('id')!r}: unknown field(s) {sorted(unknown)}")
        try:
            return cls(**data)
        except TypeError as exc:  # a required field is absent
            raise ValueError(f"claim {data.get('id')!r}: {exc}") from None


@dataclass(frozen=True)
class Verdict:
    """Outcome of comparing one claim with its reproduced value.

    Attributes
    ----------
    status : {"matches", "differs", "input", "missing"}
        The category counted in the report's summary.
    text : str
        The verdict as shown in the report.
    reproduced : str
        The reproduced value, formatted ("—" if missing).
    relative_error : float or None
        |reproduced - paper| / |paper| (largest over elements for a matrix;
        absolute error where the paper value is 0); None for bool claims and
        missing results.
    """

    status: str
    text: str
    reproduced: str
    relative_error: float | None


def _as_array(value: Any, what: str) -> np.ndarray:
    if not _numeric_leaves(value):
        raise ValueError(f"{what} must be a number or a nested list of numbers (not bool or text), got {value!r}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):  # ragged nesting
        raise ValueError(f"{what} must be a number or a rectangular nested list of numbers, got {value!r}") from None
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} is not finite: {value!r}")
    return arr


def _numeric_leaves(value: Any) -> bool:
    if isinstance(value, (list, tuple)):
        return all(_numeric_leaves(v) for v in value)
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def load_claims(path: Path | str | None = None) -> list[Claim]:
    """Read ``paper/claims.json`` (or ``path``) into a list of :class:`Claim`.

    Raises :class:`ValueError` for a malformed claim or a duplicated id.

    Parameters
    ----------
    path : Path or str, optional
        The claims file; ``<root>/paper/claims.json`` (:func:`drift.results.project_root`) by default.

    Returns
    -------
    list of Claim
        In the order of the file.

    Raises
    ------
    ValueError
        The file is not a JSON object with a ``"claims"`` list, a claim is
        malformed (:meth:`Claim.from_dict`), or two claims share an id.
    """
    path = project_root() / "paper" / "claims.json" if path is None else Path(path)
    data = json.loads(Path(path).read_text())
    if not isinstance(data, dict) or not isinstance(data.get("claims"), list):
        raise ValueError(f"{path}: expected a JSON object {{'claims': [...]}}")
    claims = [Claim.from_dict(c) for c in data["claims"]]
    seen: set[str] = set()
    for c in claims:
        if c.id in seen:
            raise ValueError(f"{path}: duplicated claim id {c.id!r}")
        seen.add(c.id)
    return claims


def lookup(results: dict, key: str) -> Any:
    """Value at dotted ``key`` of ``results``, or :data:`MISSING` (also for JSON null).

    Parameters
    ----------
    results : dict
        The results file, as :func:`drift.results.load_results` returns it.
    key : str
        Dotted key (see :func:`drift.results.get`).

    Returns
    -------
    object
        The value, or :data:`MISSING` if :func:`drift.results.get` finds no
        entry (KeyError, IndexError or ValueError) or the entry is None.
    """
    try:
        value = get(results, key)
    except (KeyError, IndexError, ValueError):
        return MISSING
    return MISSING if value is None else value


def _fmt_scalar(v: float, decimals: int) -> str:
    text = f"{v:.{decimals}f}"
    return "0" + text[2:] if text.startswith("-0") and float(text) == 0 else text


def _fmt(arr: np.ndarray, decimals: np.ndarray) -> str:
    """Format a scalar or nested array with per-element decimals."""
    dec = np.broadcast_to(decimals, arr.shape)
    if arr.ndim == 0:
        return _fmt_scalar(float(arr), int(dec))
    return "[" + ", ".join(_fmt(a, d) for a, d in zip(arr, dec)) + "]"


def _relative_error(repro: np.ndarray, paper: np.ndarray) -> float:
    err = np.abs(repro - paper)
    scale = np.abs(paper)
    rel = np.where(scale > 0, err / np.where(scale > 0, scale, 1.0), err)
    return float(np.max(rel))


def _bool_value(claim: Claim, value: Any) -> tuple[bool | None, str]:
    """(truth value or None, text shown) of a bool claim's recorded value."""
    if isinstance(value, dict) and "holds" in value:
        holds = value["holds"]
        if holds is not None and not isinstance(holds, (bool, np.bool_)):
            raise ValueError(f"claim {claim.id!r}: result {claim.result}.holds must be true/false/null, got {holds!r}")
        default = "inconclusive" if holds is None else ("true" if holds else "false")
        return (None if holds is None else bool(holds)), str(value.get("shown", default))
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"claim {claim.id!r}: result {claim.result} must be true/false, got {value!r}")
    return bool(value), "true" if bool(value) else "false"


def _with_evidence(text: str, claim: Claim) -> str:
    return f"{text} [computed in: {claim.evidence}]" if claim.evidence else text


def verdict(claim: Claim, value: Any = MISSING) -> Verdict:
    """Compare ``claim`` with its reproduced ``value`` (:data:`MISSING` if not recorded).

    Parameters
    ----------
    claim : Claim
        The paper's claim.
    value : bool, dict, float, nested list of float or MISSING
        The reproduced value, in the claim's ``unit`` (:func:`lookup`); for a
        ``bool`` claim a truth value or ``{"holds": true|false|null, "shown": text}``
        (``null``: the computation decides nothing; further keys are kept in the results, not shown);
        :data:`MISSING` by default.

    Returns
    -------
    Verdict
        Its ``status`` is one of :data:`STATUSES` (see the module docstring):
        ``missing`` for :data:`MISSING`; ``input`` or ``input_differs`` for an
        input claim; ``inconclusive`` for an undecided bool claim; otherwise
        ``matches`` or ``differs`` by the half-unit rule (or the truth value),
        reported as ``derived`` when the claim has ``derived_from``.

    Raises
    ------
    ValueError
        ``value`` does not fit the claim's kind: not a truth value (or such a
        dict) for a ``bool`` claim, or not a finite number or rectangular
        nested list of finite numbers (bools excluded) for the other kinds.
    """
    if value is MISSING:
        return Verdict("missing", f"not reproduced yet (no result {claim.result})", "—", None)
    reason = _with_evidence(f"differs — {claim.if_differs}" if claim.if_differs else "differs", claim)
    note = f" (verdict under the reading {claim.reading})" if claim.reading else ""
    if claim.kind == "bool":
        holds, shown = _bool_value(claim, value)
        if holds is None:
            why = f"inconclusive — {claim.if_inconclusive}" if claim.if_inconclusive else "inconclusive"
            return Verdict("inconclusive", _with_evidence(why, claim) + note, shown, None)
        ok = holds == claim.paper
        return _finish(claim, ok, reason, note, shown, None)
    paper = np.asarray(claim.paper, dtype=float)
    repro = _as_array(value, f"claim {claim.id!r}: result {claim.result}")
    decimals = np.asarray(claim.decimals)
    shown_decimals = decimals + 2 if claim.kind != "input" else decimals
    if repro.shape != paper.shape:
        shown = np.array2string(repro, precision=4, separator=", ")
        if claim.kind == "input":
            text = (
                f"input differs from the paper — the code uses a value of shape {repro.shape}, the paper {paper.shape}"
            )
            return Verdict("input_differs", _with_evidence(text, claim), shown, None)
        return Verdict("differs", f"differs — reproduced shape {repro.shape}, paper shape {paper.shape}", shown, None)
    rel = _relative_error(repro, paper)
    tol = 0.5 * 10.0 ** (-decimals.astype(float))
    within = bool(np.all(np.abs(repro - paper) <= tol * (1 + _REL_SLACK) + _REL_SLACK * np.abs(paper)))
    if claim.kind == "input":
        shown = _fmt(repro, np.maximum(decimals, _needed_decimals(repro)))
        if within:
            return Verdict("input", "input (from the paper)", shown, None)
        why = f" — {claim.if_differs}" if claim.if_differs else ""
        return Verdict("input_differs", _with_evidence(f"input differs from the paper{why}", claim), shown, rel)
    return _finish(claim, within, reason, note, _fmt(repro, shown_decimals), rel)


def _finish(claim: Claim, ok: bool, reason: str, note: str, shown: str, rel: float | None) -> Verdict:
    """``matches``/``differs``, or ``derived`` with the comparison in its text."""
    if claim.derived_from:
        outcome = "rounds to the printed value" if ok else reason
        return Verdict("derived", f"derived (from {claim.derived_from}) — {outcome}{note}", shown, rel)
    return Verdict("matches", "matches" + note, shown, rel) if ok else Verdict("differs", reason + note, shown, rel)


def _needed_decimals(arr: np.ndarray) -> np.ndarray:
    """Decimals (0..8) needed to show each element of ``arr`` without rounding it away."""
    out = np.zeros(arr.shape, dtype=int)
    for idx, v in np.ndenumerate(arr):
        for d in range(9):
            if abs(round(float(v), d) - float(v)) <= 1e-12 * max(1.0, abs(float(v))):
                out[idx] = d
                break
        else:
            out[idx] = 8
    return out


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _paper_text(claim: Claim) -> str:
    if claim.kind == "bool":
        return "true" if claim.paper else "false"
    return _fmt(np.asarray(claim.paper, dtype=float), np.asarray(claim.decimals))


def _rel_text(rel: float | None) -> str:
    if rel is None:
        return "—"
    return f"{100 * rel:.3g} %"


_HEADER = """# Reproduction report

<!-- Generated file: do not edit by hand. -->
This file is generated by `python -m drift.report` (`make report`; `make figures`
reruns every notebook first) from `paper/claims.json` (what the paper prints)
and `figures/results.json` (what the notebooks reproduce). Do not edit it by hand.

**How to read it.** Each row is one claim of the paper. *paper* is the value as
printed; *reproduced* is the value recorded by the notebooks (two more decimals
than printed); *relative error* is |reproduced − paper| / |paper| (the largest
element for a matrix). The verdict is computed:

- **matches**: a reproduced result — the value rounds to the printed one (within half a unit of the
  last printed decimal, for every element), or a qualitative claim comes out as the paper says;
- **differs**: it does not; the known reason follows, with where it is computed;
- **derived (from …)**: arithmetic on inputs or on other rows (e.g. D_sf = −μF_zf, x₀ = x_ref + Δx₀);
  compared like the others but not counted as a reproduced result;
- **inconclusive**: the computation decides neither way (e.g. a timing whose spread over repeated runs
  contains the threshold);
- **input (from the paper)**: a value the paper gives and the code uses, shown so that it can be checked;
  **input differs from the paper**: the code uses another value, for the reason given;
- **not reproduced yet**: no notebook has recorded the result key.

Rows marked *(hardware-dependent)* are timings. A verdict that depends on a reading of the paper chosen
with that same claim says so.
"""


def _short(value: Any) -> str:
    """A value of a readings table: 4 significant digits, matrices entry by entry."""
    if value is None:
        return "—"
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_short(v) for v in value) + "]"
    if isinstance(value, (int, float, np.integer, np.floating)):
        return f"{float(value):.4g}"
    return str(value)


def render_readings(results: dict) -> str:
    """The section of the report on the readings the paper leaves open (``results["readings"]``).

    Parameters
    ----------
    results : dict
        The results file; ``readings.<family>`` holds the record of
        :func:`drift.studies.readings.readings_record` for that family with its ``table``.

    Returns
    -------
    str
        Markdown: per family its rule, the reading the rule picks, the one the library uses, and a table
        of every affected number (paper, reproduced, relative error by largest element and by norm).
    """
    families = results.get("readings", {})
    if not families:
        return ""
    out = [
        "## Readings the paper leaves open",
        "",
        "Where the paper can be read in more than one way, each reading is scored against every printed number it",
        "affects. The default reading of each family is fixed by a rule read from the paper's text, stated before",
        "the scores; the scores do not pick it. *largest* is the report's relative error (largest element),",
        "*norm* the ratio of Frobenius norms.",
        "",
    ]
    for name, fam in families.items():
        if not isinstance(fam, dict) or "table" not in fam:
            continue
        out += [
            f"### {name}",
            "",
            f"Rule: {fam.get('rule', '—')}",
            "",
            f"The rule's reading: `{fam.get('default')}`; the library uses: `{fam.get('library')}`.",
            "",
            "| reading | number | paper | reproduced | relative error (largest) | (norm) |",
            "|---|---|---|---|---|---|",
        ]
        for row in fam["table"]:
            tags = [
                t
                for t, on in (
                    ("rule", row.get("reading") == fam.get("default")),
                    ("library", row.get("reading") == fam.get("library")),
                )
                if on
            ]
            label = f"{row.get('reading')}" + (f" ({', '.join(tags)})" if tags else "")
            out.append(
                "| "
                + " | ".join(
                    _cell(c)
                    for c in (
                        label,
                        row.get("number"),
                        _short(row.get("paper")),
                        _short(row.get("reproduced")),
                        _rel_text(row.get("relative_error")),
                        _rel_text(row.get("relative_error_norm")),
                    )
                )
                + " |"
            )
        out.append("")
    return "\n".join(out)


def render(claims: Sequence[Claim], results: dict) -> str:
    """The Markdown text of ``paper/REPRODUCTION.md`` (deterministic: no dates).

    Parameters
    ----------
    claims : sequence of Claim
        The claims, as :func:`load_claims` returns them; one table row each,
        grouped by ``section`` in order of first appearance.
    results : dict
        The results file, as :func:`drift.results.load_results` returns it.

    Returns
    -------
    str
        The header, the summary of the verdict counts and one Markdown table per section.

    Raises
    ------
    ValueError
        A recorded result does not fit its claim's kind (:func:`verdict`).
    """
    rows: dict[str, list[str]] = {}
    counts = dict.fromkeys(STATUSES, 0)
    for claim in claims:
        v = verdict(claim, lookup(results, claim.result))
        counts[v.status] += 1
        label = f"{claim.source}: {claim.description}"
        if claim.unit:
            label += f" ({claim.unit})"
        if claim.hardware_dependent:
            label += " *(hardware-dependent)*"
        cells = (
            _cell(label),
            _cell(_paper_text(claim)),
            _cell(v.reproduced),
            _rel_text(v.relative_error),
            _cell(v.text),
        )
        row = "| " + " | ".join(cells) + " |"
        rows.setdefault(claim.section, []).append(row)
    lines = [_HEADER]
    lines.append(
        f"**Summary:** {len(claims)} claims — {counts['matches']} reproduced (match the paper), "
        f"{counts['differs']} differ, {counts['inconclusive']} inconclusive, {counts['derived']} derived from "
        f"inputs or other rows (not counted as reproduced), {counts['input'] + counts['input_differs']} inputs "
        f"({counts['input_differs']} of them differ from the paper), {counts['missing']} not reproduced yet."
    )
    lines.append("")
    for section, body in rows.items():
        lines += [
            f"## {section}",
            "",
            "| claim | paper | reproduced | relative error | verdict |",
            "|---|---|---|---|---|",
        ]
        lines += body
        lines.append("")
    readings = render_readings(results)
    if readings:
        lines.append(readings)
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None, prog: str = "python -m drift.report") -> int:
    """Command line: write ``paper/REPRODUCTION.md`` from the claims and the results.

    Parameters
    ----------
    argv : sequence of str, optional
        Options ``--claims``, ``--results``, ``--output``; ``sys.argv[1:]`` by default.
    prog : str
        Program name shown in the usage text.

    Returns
    -------
    int
        Exit status 0.
    """
    root = project_root()
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    parser.add_argument("--claims", type=Path, default=root / "paper" / "claims.json")
    parser.add_argument("--results", type=Path, default=root / "figures" / "results.json")
    parser.add_argument("--output", type=Path, default=root / "paper" / "REPRODUCTION.md")
    args = parser.parse_args(argv)
    claims = load_claims(args.claims)
    text = render(claims, load_results(args.results))
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(text)
    summary = next(line for line in text.splitlines() if line.startswith("**Summary:**"))
    print(f"wrote {args.output}: {summary.replace('**', '')}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
