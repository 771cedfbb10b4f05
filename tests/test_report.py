"""The reproduction report: verdicts, rendering, and the claims file of the paper."""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from drift.report import MISSING, Claim, load_claims, lookup, main, render, verdict
from drift.vehicle.params import PAPER_PARAMS

CLAIMS_FILE = Path(__file__).resolve().parents[1] / "paper" / "claims.json"


def claim(**kw) -> Claim:
    base = dict(
        id="c",
        section="S",
        source="eq. (1)",
        description="d",
        kind="number",
        paper=-5.1,
        decimals=1,
        unit="m/s",
        result="a.b",
        if_differs="known reason",
    )
    base.update(kw)
    return Claim(**base)


@pytest.mark.parametrize("value", [-5.1, -5.149, -5.051, -5.05, -5.15])
def test_number_matches_within_half_a_unit(value):
    v = verdict(claim(), value)
    assert v.status == "matches" and v.text == "matches"


@pytest.mark.parametrize("value", [-5.1501, -5.0499, -5.2, 5.1])
def test_number_differs_beyond_half_a_unit(value):
    v = verdict(claim(), value)
    assert v.status == "differs"
    assert v.text == "differs — known reason"
    assert v.relative_error == pytest.approx(abs(value + 5.1) / 5.1, rel=1e-12)  # the definition, rounding only


def test_decimals_zero_and_integer_values():
    assert verdict(claim(paper=13433, decimals=0), 13433.4).status == "matches"
    assert verdict(claim(paper=13433, decimals=0), 13433.6).status == "differs"


def test_matrix_is_compared_element_wise_with_per_element_decimals():
    c = claim(kind="matrix", paper=[1416, 4220.0], decimals=[0, 1])
    assert verdict(c, [1416.4, 4220.04]).status == "matches"
    v = verdict(c, [1416.6, 4220.0])
    assert v.status == "differs"
    assert v.relative_error == pytest.approx(0.6 / 1416, rel=1e-9)  # the largest element error
    assert verdict(c, [1416.0, 4220.06]).status == "differs"  # 0.06 > half of the printed 0.1


def test_nested_matrix_and_shape_mismatch():
    c = claim(kind="matrix", paper=[[1.0, 2.0], [3.0, 4.0]], decimals=1)
    assert verdict(c, [[1.04, 2.0], [3.0, 3.96]]).status == "matches"
    v = verdict(c, [1.0, 2.0, 3.0, 4.0])
    assert v.status == "differs" and "shape" in v.text


def test_bool_claims():
    c = claim(kind="bool", paper=True, decimals=None)
    assert verdict(c, True).status == "matches"
    v = verdict(c, False)
    assert (v.status, v.text, v.reproduced) == ("differs", "differs — known reason", "false")
    with pytest.raises(ValueError, match="true/false"):
        verdict(c, 1)


def test_input_claims_show_the_value_used():
    c = claim(kind="input", paper=[[250, 0], [0, 30]], decimals=0)
    v = verdict(c, [[250.0, 0.0], [0.0, 30.0]])
    assert (v.status, v.text) == ("input", "input (from the paper)")
    assert v.reproduced == "[[250, 0], [0, 30]]"
    other = verdict(
        claim(
            kind="input",
            paper=[[250, 0], [0, 30]],
            decimals=0,
            if_differs="the paper's rank gives no model",
            evidence="notebook 06",
        ),
        [[251.0, 0.0], [0.0, 30.0]],
    )
    assert other.status == "input_differs" and other.text.startswith("input differs from the paper")
    assert "the paper's rank gives no model" in other.text and "[computed in: notebook 06]" in other.text
    assert verdict(claim(kind="input", paper=1e-5, decimals=5), 1e-5).reproduced == "0.00001"


def test_missing_result_key():
    v = verdict(claim(result="nmpc.terminal.converged"), MISSING)
    assert v.status == "missing"
    assert v.text == "not reproduced yet (no result nmpc.terminal.converged)"
    assert lookup({"nmpc": {}}, "nmpc.terminal.converged") is MISSING
    assert lookup({"a": [1, 2]}, "a.5") is MISSING
    assert lookup({"a": None}, "a") is MISSING
    assert lookup({"a": [1, 2]}, "a.1") == 2


def test_non_finite_or_non_numeric_results_raise():
    with pytest.raises(ValueError, match="not finite"):
        verdict(claim(), float("nan"))
    with pytest.raises(ValueError, match="not bool or text"):
        verdict(claim(), True)
    with pytest.raises(ValueError, match="not bool or text"):
        verdict(claim(), "5.1")
    with pytest.raises(ValueError, match="rectangular"):
        verdict(claim(kind="matrix", paper=[[1.0, 2.0], [3.0, 4.0]]), [[1.0, 2.0], [3.0]])


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(kind="vector"), "kind"),
        (dict(kind="bool", paper=1), "true/false"),
        (dict(kind="number", paper=[1.0, 2.0]), "scalar"),
        (dict(kind="matrix", paper=1.0), "needs a \\(nested\\) list"),
        (dict(kind="matrix", paper=[1.0, 2.0], decimals=[1, 1, 1]), "shape"),
        (dict(decimals=-1), "decimals"),
        (dict(decimals=1.5), "decimals"),
        (dict(result=""), "dotted key"),
    ],
)
def test_malformed_claims_raise(change, message):
    with pytest.raises(ValueError, match=message):
        claim(**change)


def _synthetic(tmp_path: Path) -> tuple[list[Claim], dict]:
    claims = [
        claim(id="a", section="First", result="x.a"),
        claim(id="b", section="Second", kind="bool", paper=True, decimals=None, result="x.b", description="a | b"),
        claim(id="c", section="First", kind="input", paper=0.01, decimals=2, result="x.c"),
        claim(id="d", section="Second", result="x.missing", hardware_dependent=True),
        claim(id="e", section="First", result="x.e"),
    ]
    return claims, {"x": {"a": -5.12, "b": True, "c": 0.01, "e": -4.0}}


def test_render_counts_groups_and_is_deterministic(tmp_path):
    claims, results = _synthetic(tmp_path)
    text = render(claims, results)
    assert text == render(claims, json.loads(json.dumps(results)))
    assert (
        "**Summary:** 5 claims — 2 reproduced (match the paper), 0 consistent by construction (a reading was chosen "
        "with them; not counted as reproduced), 1 differ, 0 inconclusive, 0 derived from inputs or other rows (not "
        "counted as reproduced), 1 inputs (0 of them differ from the paper), 1 not reproduced yet."
    ) in text
    assert text.index("## First") < text.index("## Second")
    first = text[text.index("## First") : text.index("## Second")]
    assert first.count("\n| eq. (1)") == 3  # a, c and e, in file order
    assert "a \\| b" in text  # table cells are escaped
    assert "*(hardware-dependent)*" in text
    assert "Do not edit it by hand" in text
    assert not re.search(r"\d{4}-\d{2}-\d{2}|\d{2}:\d{2}:\d{2}", text)  # no dates or times


def test_main_writes_the_report(tmp_path, capsys):
    claims_path, results_path, out = tmp_path / "claims.json", tmp_path / "results.json", tmp_path / "R.md"
    claims_path.write_text(
        json.dumps(
            {
                "claims": [
                    dict(
                        id="a",
                        section="S",
                        source="Table 1",
                        description="D_sf",
                        kind="number",
                        paper=-7295.9,
                        decimals=1,
                        unit="N",
                        result="params.D_sf",
                        if_differs="",
                    )
                ]
            }
        )
    )
    results_path.write_text(json.dumps({"params": {"D_sf": PAPER_PARAMS.D_sf}}))
    assert main(["--claims", str(claims_path), "--results", str(results_path), "--output", str(out)]) == 0
    assert "1 reproduced (match the paper)" in out.read_text()
    assert "1 reproduced (match the paper)" in capsys.readouterr().out


def test_load_claims_rejects_duplicates_and_unknown_fields(tmp_path):
    c = dict(
        id="a", section="S", source="s", description="d", kind="bool", paper=True, decimals=None, unit="", result="r"
    )
    path = tmp_path / "claims.json"
    path.write_text(json.dumps({"claims": [c, c]}))
    with pytest.raises(ValueError, match="duplicated claim id 'a'"):
        load_claims(path)
    path.write_text(json.dumps({"claims": [dict(c, colour="red")]}))
    with pytest.raises(ValueError, match="unknown field"):
        load_claims(path)
    path.write_text(json.dumps([c]))
    with pytest.raises(ValueError, match="claims"):
        load_claims(path)


# ------------------------------------------------------------------ the paper's claims
def test_the_paper_claims_file_is_valid():
    claims = load_claims(CLAIMS_FILE)
    assert len(claims) > 50
    assert {c.kind for c in claims} == {"number", "matrix", "bool", "input"}
    for c in claims:
        if c.kind in ("number", "matrix"):
            assert c.if_differs, f"claim {c.id} needs a known reason for a difference"
    render(claims, {})  # renders with no results at all


def test_table1_peak_factors_match_the_derived_values():
    claims = {c.id: c for c in load_claims(CLAIMS_FILE)}
    # derived from the inputs (-mu F_z): compared and shown, not counted as reproduced
    for key, value in (("table1.D_sf", PAPER_PARAMS.D_sf), ("table1.D_sr", PAPER_PARAMS.D_sr)):
        v = verdict(claims[key], value)
        assert v.status == "derived" and v.text.endswith("rounds to the printed value")
    assert verdict(claims["table1.mu"], PAPER_PARAMS.mu).text == "input (from the paper)"


def test_reason_for_eq40_holds(model):
    # claims.json explains the gap of K to (40) by the paper's model or linearization, not by the
    # reference: LQR on the linearization at the paper's printed (36) is no closer to (40).
    import casadi as ca

    from drift.control.terminal import lqr_terminal
    from drift.vehicle.equilibria import find_equilibrium

    f = model.casadi_step(0.01)
    x, u = ca.SX.sym("x", 3), ca.SX.sym("u", 2)
    jac = ca.Function("J", [x, u], [ca.jacobian(f(x, u), x), ca.jacobian(f(x, u), u)])
    Q, R = np.diag([250.0, 250.0, 30.0]), np.diag([1e-5, 1e-5])
    K40 = np.array([[5639.8, -30937.5, 16.4], [420.9, -325.7, -1736.0]])
    ref = find_equilibrium(model, np.deg2rad(-10.0), 20.0)

    def gap(xr, ur) -> float:
        A, B = (np.array(M.full()) for M in jac(xr, ur))
        return float(np.linalg.norm(lqr_terminal(A, B, Q, R, 1.02).K - K40) / np.linalg.norm(K40))

    at_reproduced, at_printed = gap(ref.x, ref.u), gap([-5.1, 0.3, 20.0], [5879.9, 1970.4])
    # measured: 0.023 and 0.021 (relative Frobenius); the gap stays above 1 %, i.e. well beyond the
    # 0.05 printed rounding of the entries of (40) (relative ~1e-6 of ||K||)
    assert at_reproduced > 0.01 and at_printed > 0.01
    assert abs(at_printed - at_reproduced) < 0.5 * at_reproduced  # moving the reference does not close the gap


def test_derived_rows_are_compared_but_not_counted_as_reproduced():
    c = claim(derived_from="Table 1: -mu F_zf", paper=-7295.9, decimals=1)
    ok, off = verdict(c, -7295.866), verdict(replace(c, if_differs="it inherits (36)", evidence="notebook 04"), -7200.0)
    assert ok.status == off.status == "derived"
    assert ok.text == "derived (from Table 1: -mu F_zf) — rounds to the printed value"
    assert "differs — it inherits (36) [computed in: notebook 04]" in off.text
    text = render(
        [replace(c, result="x.y"), replace(c, id="m", derived_from="", result="x.y")], {"x": {"y": -7295.866}}
    )
    assert "1 reproduced (match the paper)" in text and "1 derived from inputs" in text
    with pytest.raises(ValueError, match="an input is not derived"):
        claim(kind="input", derived_from="x")


def test_undecided_bool_claims_are_inconclusive():
    c = claim(kind="bool", paper=True, decimals=None, if_inconclusive="the spread contains T_s", evidence="notebook 09")
    v = verdict(c, {"holds": None, "shown": "median 9.8 ms, IQR [9.1, 10.4] ms"})
    assert v.status == "inconclusive" and v.reproduced == "median 9.8 ms, IQR [9.1, 10.4] ms"
    assert v.text == "inconclusive — the spread contains T_s [computed in: notebook 09]"
    assert verdict(c, {"holds": True, "shown": "median 20 ms"}).status == "matches"
    assert verdict(c, {"holds": False}).status == "differs"
    with pytest.raises(ValueError, match="holds must be"):
        verdict(c, {"holds": "maybe"})


def test_a_reading_chosen_with_the_claim_is_named():
    c = claim(kind="bool", paper=True, decimals=None, reading="'clip' of (4c), chosen by this count")
    assert verdict(c, True).text == "matches (verdict under the reading 'clip' of (4c), chosen by this count)"


def _bool_claim(**kw) -> Claim:
    return claim(kind="bool", paper=True, decimals=None, **kw)


def test_a_conjunction_of_rows_is_derived_and_not_counted():
    rows = [_bool_claim(id="r1", result="x.r1"), _bool_claim(id="r2", result="x.r2")]
    both = _bool_claim(id="both", result="x.both", derived_from=["r1", "r2"])
    assert both.derived_from == ("r1", "r2")
    v = verdict(both, True)
    assert v.status == "derived"
    assert v.text == "derived (from r1 and r2: their conjunction) — comes out as the paper says"
    assert verdict(both, False).text == "derived (from r1 and r2: their conjunction) — differs — known reason"
    text = render([*rows, both], {"x": {"r1": True, "r2": True, "both": True}})
    assert "— 2 reproduced (match the paper)," in text and ", 1 derived from inputs or other rows" in text
    # the recorded truth value must be the rows' conjunction; undecided or missing rows are not checked
    with pytest.raises(ValueError, match="'both'.*conjunction of r1, r2 is False"):
        render([*rows, both], {"x": {"r1": True, "r2": False, "both": True}})
    render([*rows, both], {"x": {"r1": {"holds": None}, "r2": False, "both": True}})
    render([*rows, both], {"x": {"r1": True, "both": False}})
    with pytest.raises(ValueError, match="no bool claim \\['r3'\\]"):
        render([*rows, replace(both, derived_from=("r1", "r3"))], {})
    with pytest.raises(ValueError, match="no bool claim \\['n'\\]"):
        render([claim(id="n"), replace(both, derived_from=("n",))], {})


@pytest.mark.parametrize(
    "change",
    [
        dict(kind="bool", paper=True, decimals=None, derived_from=[]),
        dict(kind="bool", paper=True, decimals=None, derived_from=["c"]),  # its own id
        dict(kind="bool", paper=True, decimals=None, derived_from=["a", ""]),
        dict(derived_from=["a", "b"]),  # a number is no conjunction
        dict(derived_from=3),
    ],
)
def test_malformed_conjunctions_raise(change):
    with pytest.raises(ValueError, match="derived_from"):
        claim(**change)


def test_a_claim_that_chose_its_reading_is_consistent_by_construction():
    c = _bool_claim(
        result="x.c",
        reading="'clip' of (4c)",
        chosen_with="the count is what tells 'none' from 'clip'",
        evidence="notebook 02",
    )
    v = verdict(c, True)
    assert v.status == "by_construction"
    assert v.text == (
        "consistent by construction — the count is what tells 'none' from 'clip' [computed in: notebook 02] "
        "(verdict under the reading 'clip' of (4c))"
    )
    assert verdict(c, False).status == "differs"  # the chosen reading does not rescue a difference
    assert verdict(c, {"holds": None}).status == "inconclusive"
    text = render([c, replace(c, id="m", chosen_with="", result="x.m")], {"x": {"c": True, "m": True}})
    assert "— 1 reproduced (match the paper), 1 consistent by construction" in text
    with pytest.raises(ValueError, match="chosen_with needs its reading"):
        _bool_claim(chosen_with="x")
    with pytest.raises(ValueError, match="chosen_with needs its reading"):
        _bool_claim(chosen_with="x", reading="r", derived_from="y")


_VERDICT_PREFIXES = (
    ("matches", "matches"),
    ("consistent by construction", "by_construction"),
    ("differs", "differs"),
    ("inconclusive", "inconclusive"),
    ("derived (from ", "derived"),
    ("input (from the paper)", "input"),
    ("input differs from the paper", "input_differs"),
    ("not reproduced yet", "missing"),
)


def _recount(text: str) -> dict[str, int]:
    """Count the verdicts of the claims' tables by their first words, reading only the rendered Markdown."""
    counts = dict.fromkeys((s for _, s in _VERDICT_PREFIXES), 0)
    in_claims = False
    for line in text.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]]
            if cells[0] in ("claim", "reading"):
                in_claims = cells[0] == "claim"
            elif in_claims and not cells[0].startswith("---"):
                status = [s for prefix, s in _VERDICT_PREFIXES if cells[4].startswith(prefix)]
                assert len(status) == 1, line
                counts[status[0]] += 1
    return counts


def _summary_counts(text: str) -> dict[str, int]:
    line = next(ln for ln in text.splitlines() if ln.startswith("**Summary:**"))
    m = re.fullmatch(
        r"\*\*Summary:\*\* (\d+) claims — (\d+) reproduced \(match the paper\), (\d+) consistent by construction "
        r"\(a reading was chosen with them; not counted as reproduced\), (\d+) differ, (\d+) inconclusive, (\d+) "
        r"derived from inputs or other rows \(not counted as reproduced\), (\d+) inputs \((\d+) of them differ "
        r"from the paper\), (\d+) not reproduced yet\.",
        line,
    )
    assert m, line
    total, match, built, differ, undecided, derived, inputs, input_differs, missing = (int(g) for g in m.groups())
    return {
        "total": total,
        "matches": match,
        "by_construction": built,
        "differs": differ,
        "inconclusive": undecided,
        "derived": derived,
        "input": inputs - input_differs,
        "input_differs": input_differs,
        "missing": missing,
    }


def _assert_summary_equals_rows(text: str) -> dict[str, int]:
    rows, summary = _recount(text), _summary_counts(text)
    assert summary.pop("total") == sum(rows.values())
    assert summary == rows
    return rows


def test_the_summary_line_equals_the_rows_of_every_kind():
    a, b = _bool_claim(id="a", result="x.a"), _bool_claim(id="b", result="x.b")
    claims = [
        claim(id="m", result="x.m"),
        claim(id="d", result="x.d"),
        claim(id="e", derived_from="Table 1", result="x.m"),
        a,
        b,
        _bool_claim(id="ab", result="x.ab", derived_from=["a", "b"]),
        _bool_claim(id="k", result="x.k", reading="r", chosen_with="chose r"),
        _bool_claim(id="u", result="x.u", if_inconclusive="the spread contains T_s", evidence="nb"),
        claim(id="i", kind="input", paper=0.01, decimals=2, result="x.i"),
        claim(id="j", kind="input", paper=0.01, decimals=2, result="x.j"),
        claim(id="z", result="x.none"),
    ]
    values = {"m": -5.1, "d": 3.0, "a": True, "b": True, "ab": True, "k": True, "u": {"holds": None}, "i": 0.01}
    rows = _assert_summary_equals_rows(render(claims, {"x": {**values, "j": 0.02}}))
    assert rows == {
        "matches": 3,  # m, a, b
        "by_construction": 1,
        "differs": 1,
        "inconclusive": 1,
        "derived": 2,  # e (arithmetic) and ab (conjunction)
        "input": 1,
        "input_differs": 1,
        "missing": 1,
    }


def test_the_committed_report_summary_equals_its_rows():
    text = (Path(__file__).resolve().parents[1] / "paper" / "REPRODUCTION.md").read_text()
    rows = _assert_summary_equals_rows(text)
    claims = {c.id: c for c in load_claims(CLAIMS_FILE)}
    assert rows["by_construction"] >= 1 and claims["fig2.count"].chosen_with
    for conj in ("fig9.mu", "fig10.air", "fig16.mu", "fig17.air"):  # the figures' claims over their two cases
        assert isinstance(claims[conj].derived_from, tuple) and len(claims[conj].derived_from) == 2


def test_the_committed_report_is_what_the_code_renders():
    # paper/REPRODUCTION.md must be exactly the rendering of the committed claims and results
    from drift.results import load_results

    root = Path(__file__).resolve().parents[1]
    claims = load_claims(root / "paper" / "claims.json")
    text = render(claims, load_results(root / "figures" / "results.json"))
    assert (root / "paper" / "REPRODUCTION.md").read_text() == text


def test_every_differing_row_of_the_report_names_its_evidence():
    from drift.results import load_results

    root = Path(__file__).resolve().parents[1]
    results = load_results(root / "figures" / "results.json")
    lacking = [
        c.id
        for c in load_claims(root / "paper" / "claims.json")
        if verdict(c, lookup(results, c.result)).status in ("differs", "inconclusive", "input_differs")
        and not c.evidence
    ]
    assert not lacking, f"claims whose reason names no computation: {lacking}"
