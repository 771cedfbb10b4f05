"""The reproduction report: the paper's claims against the reproduced results.

``paper/claims.json`` lists every number and statement of the paper that the notebooks regenerate, with its printed
value and precision and the dotted key (:mod:`drift.results`) of the reproduced value in ``figures/results.json``;
``python -m drift.report`` compares them and writes ``paper/REPRODUCTION.md``. The verdicts (:data:`STATUSES`) are
computed, never typed: ``matches`` within half a unit of the last printed decimal (every element of a matrix) or with
the paper's truth value; ``by_construction`` for a claim that matches under a reading chosen with it (``chosen_with``);
``differs`` otherwise, with the claim's known reason and where it is computed; ``derived`` for arithmetic on inputs or
other rows, or the conjunction of other rows (compared, not counted as reproduced); ``inconclusive`` where the
computation decides neither way (recorded as ``{"holds": null, "shown": ...}``); ``input`` and ``input_differs`` for
values the paper gives as inputs; ``missing`` without a recorded result. Only ``matches`` counts as reproduced.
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

STATUSES: tuple[str, ...] = (
    "matches",
    "by_construction",
    "differs",
    "inconclusive",
    "derived",
    "input",
    "input_differs",
    "missing",
)
"""The verdict statuses, in the order of the summary line."""

KINDS: tuple[str, ...] = ("number", "matrix", "bool", "input")
"""Kinds of claim: a printed scalar, a printed array, a qualitative statement, an input taken from the paper."""

_REL_SLACK = 1e-9
"""Relative slack on the half-unit tolerance: a value printed on the rounding boundary still matches in binary."""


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
"""The value of a claim whose result is not recorded."""


@dataclass(frozen=True)
class Claim:
    """One claim of the paper, an entry of ``paper/claims.json``.

    Raises :class:`ValueError` for an empty ``id``, a ``kind`` not in :data:`KINDS`, an empty ``result``, a ``paper``
    value that does not fit ``kind`` (a bool for "bool", else finite numbers: a scalar for "number", a rectangular
    nested list for "matrix"), or, except for "bool", ``decimals`` that are not non-negative integers of the shape of
    ``paper``; for a ``derived_from`` list that is not of other claims' ids or not on a "bool" claim, and for a
    ``chosen_with`` without its ``reading`` or beside ``derived_from``.
    """

    id: str
    """Unique identifier, e.g. ``"eq36.x_ref.vy"``."""
    section: str
    """Heading of the report table (a paper section)."""
    source: str
    """Where the paper prints it (equation, figure, table, section)."""
    description: str
    """What is claimed, in words."""
    kind: str
    """One of :data:`KINDS`."""
    paper: Any
    """The value as printed (a truth value for "bool")."""
    decimals: Any
    """Printed decimals, per element of an array if they differ; None for "bool"."""
    unit: str
    """Unit of ``paper`` and of the reproduced value."""
    result: str
    """Dotted key into ``figures/results.json``."""
    if_differs: str = ""
    """Known reason, shown when the verdict is ``differs``."""
    hardware_dependent: bool = False
    """The value depends on the machine (timings)."""
    derived_from: str | tuple[str, ...] = ""
    """What the value is arithmetic on (e.g. ``"Table 1: -mu F_zf"``), or the ids of the "bool" claims whose
    conjunction a "bool" claim is (a JSON list, checked by :func:`render`); the verdict is then ``derived``."""
    reading: str = ""
    """The reading of the paper that the verdict depends on, and what chose it."""
    chosen_with: str = ""
    """How this claim took part in choosing ``reading``; the claim then matches by construction, and an agreeing
    verdict is ``by_construction`` (not counted as reproduced)."""
    evidence: str = ""
    """Where the reason of a differing or inconclusive verdict or input is computed (notebook and cell, or test)."""
    if_inconclusive: str = ""
    """Why the computation decides neither way, shown for ``inconclusive``."""

    def __post_init__(self) -> None:
        if not self.id:
            raise ValueError("claim without an id")
        if self.derived_from and self.kind == "input":
            raise ValueError(f"claim {self.id!r}: an input is not derived; drop derived_from or change the kind")
        if isinstance(self.derived_from, (list, tuple)):
            rows = tuple(self.derived_from)
            if not rows or not all(isinstance(r, str) and r for r in rows) or self.id in rows:
                raise ValueError(f"claim {self.id!r}: derived_from must list other claims' ids, got {rows!r}")
            if self.kind != "bool":
                raise ValueError(f"claim {self.id!r}: a list derived_from is a conjunction of bool claims; kind bool")
            object.__setattr__(self, "derived_from", rows)
        elif not isinstance(self.derived_from, str):
            raise ValueError(f"claim {self.id!r}: derived_from must be a text or a list of ids")
        if self.chosen_with and (not self.reading or self.derived_from or self.kind == "input"):
            raise ValueError(f"claim {self.id!r}: chosen_with needs its reading, and no derived_from or input kind")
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
        """A claim from its JSON object; raises :class:`ValueError` for an unknown or missing field or a bad value.

        Parameters
        ----------
        data : dict, one entry of ``"claims"`` in ``paper/claims.json``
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
    """Outcome of comparing one claim with its reproduced value."""

    status: str
    """One of :data:`STATUSES`."""
    text: str
    """The verdict as shown in the report."""
    reproduced: str
    """The reproduced value, formatted ("—" if missing)."""
    relative_error: float | None
    """|reproduced - paper| / |paper| (largest element; absolute where paper is 0), or None."""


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
    """The claims of ``paper/claims.json`` (or ``path``), in the order of the file.

    Raises :class:`ValueError` if the file is not ``{"claims": [...]}``, a claim is malformed, or two share an id.

    Parameters
    ----------
    path : Path or str, optional, default ``<root>/paper/claims.json`` (:func:`drift.results.project_root`)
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
    _conjunctions(claims)
    return claims


def _conjunctions(claims: Sequence[Claim]) -> dict[str, list[Claim]]:
    """Claim id -> the claims of its ``derived_from`` list; ValueError for an id that is no "bool" claim."""
    by_id = {c.id: c for c in claims}
    out = {}
    for c in claims:
        if isinstance(c.derived_from, tuple):
            rows = [by_id.get(r) for r in c.derived_from]
            bad = [r for r, row in zip(c.derived_from, rows) if row is None or row.kind != "bool"]
            if bad:
                raise ValueError(f"claim {c.id!r}: derived_from names no bool claim {bad}")
            out[c.id] = rows
    return out


def lookup(results: dict, key: str) -> Any:
    """Value at dotted ``key`` of ``results`` (:func:`drift.results.get`), or :data:`MISSING` if absent or null.

    Parameters
    ----------
    results : dict
    key : str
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
    """Compare ``claim`` with its reproduced ``value`` by the module docstring's rules; ValueError if it does not fit.

    Parameters
    ----------
    claim : Claim
    value : bool, dict, float, nested list of float or MISSING
        In the claim's ``unit``; for a "bool" claim a truth value or ``{"holds": true|false|null, "shown": text}``.
        Default: :data:`MISSING`.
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
    """``matches``/``differs``, ``by_construction``, or ``derived`` with the comparison in its text."""
    if claim.derived_from:
        agrees = "comes out as the paper says" if claim.kind == "bool" else "rounds to the printed value"
        outcome = agrees if ok else reason
        if isinstance(claim.derived_from, tuple):
            rows = ", ".join(claim.derived_from[:-1])
            rows = f"{rows} and {claim.derived_from[-1]}" if rows else claim.derived_from[-1]
            source = f"{rows}: their conjunction" if len(claim.derived_from) > 1 else f"{rows}: a restatement"
        else:
            source = claim.derived_from
        return Verdict("derived", f"derived (from {source}) — {outcome}{note}", shown, rel)
    if ok and claim.chosen_with:
        text = _with_evidence(f"consistent by construction — {claim.chosen_with}", claim)
        return Verdict("by_construction", text + note, shown, rel)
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
- **consistent by construction**: it matches, but under a reading of the paper that was chosen with this
  same claim, so it is no independent evidence; the reason follows, and it is not counted as reproduced;
- **differs**: it does not; the known reason follows, with where it is computed;
- **derived (from …)**: arithmetic on inputs or on other rows (e.g. D_sf = −μF_zf, x₀ = x_ref + Δx₀), or
  the conjunction of other rows (a figure's claim over the cases that have their own rows); compared like
  the others but not counted as a reproduced result, so that each piece of evidence counts once;
- **inconclusive**: the computation decides neither way (e.g. a timing whose spread over repeated runs
  contains the threshold);
- **input (from the paper)**: a value the paper gives and the code uses, shown so that it can be checked;
  **input differs from the paper**: the code uses another value, for the reason given;
- **not reproduced yet**: no notebook has recorded the result key.

Rows marked *(hardware-dependent)* are timings. A verdict that depends on a reading of the paper names
the reading.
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
    """The Markdown section of the readings the paper leaves open, per family: rule, readings, affected numbers.

    Parameters
    ----------
    results : dict
        ``readings.<family>`` holds :func:`drift.studies.readings.readings_record` with its ``table``.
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
        ]
        methods = {r["alpha_method"] for r in fam.values() if isinstance(r, dict) and r.get("alpha_method")}
        if methods:  # the readings' sampled decrease level, and alpha = min(alpha_state_set, alpha_input_set, it)
            out += [f"alpha_decrease (alpha is the smallest of the three levels): {m}." for m in sorted(methods)]
            out.append("")
        out += [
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


def _check_conjunction(claim: Claim, value: Any, rows: Sequence[Claim], results: dict) -> None:
    """ValueError if ``value`` and every row's value are decided and ``value`` is not the rows' conjunction."""
    values = [lookup(results, r.result) for r in rows]
    if value is MISSING or any(v is MISSING for v in values):
        return
    holds = _bool_value(claim, value)[0]
    decided = [_bool_value(r, v)[0] for r, v in zip(rows, values)]
    if holds is not None and None not in decided and holds != all(decided):
        raise ValueError(
            f"claim {claim.id!r}: result {claim.result} is {holds}, but the conjunction of "
            f"{', '.join(claim.derived_from)} is {all(decided)}"
        )


def render(claims: Sequence[Claim], results: dict) -> str:
    """The Markdown of ``paper/REPRODUCTION.md`` (no dates), a table per section; raises as :func:`verdict`, and
    ValueError for a conjunction (a ``derived_from`` list) whose recorded truth value is not that of its rows.

    Parameters
    ----------
    claims : sequence of Claim
    results : dict
    """
    rows: dict[str, list[str]] = {}
    counts = dict.fromkeys(STATUSES, 0)
    conjunctions = _conjunctions(claims)
    for claim in claims:
        value = lookup(results, claim.result)
        if claim.id in conjunctions:
            _check_conjunction(claim, value, conjunctions[claim.id], results)
        v = verdict(claim, value)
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
        f"{counts['by_construction']} consistent by construction (a reading was chosen with them; not counted as "
        f"reproduced), {counts['differs']} differ, {counts['inconclusive']} inconclusive, {counts['derived']} derived "
        f"from inputs or other rows (not counted as reproduced), {counts['input'] + counts['input_differs']} inputs "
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
    """Command line: write ``paper/REPRODUCTION.md`` from the claims and the results; return 0.

    Parameters
    ----------
    argv : sequence of str, optional
        Options ``--claims``, ``--results``, ``--output``. Default: ``sys.argv[1:]``.
    prog : str, the program name in the usage text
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
