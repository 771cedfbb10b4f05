"""The readings of the open details ((4c), the discretization of (15), the DMDc truncation) against the paper."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from drift.control.terminal import lqr_terminal
from drift.koopman.dmdc import fit_dmdc
from drift.proof.sampled import decrease_margin, sample_ellipsoid
from drift.report import load_claims as _load_claims
from drift.report import render_readings
from drift.scenarios import (
    KOOPMAN_REFERENCE,
    NMPC_REFERENCE,
    PAPER_KAPPA,
    PAPER_Q,
    PAPER_R,
    paper_koopman_data,
    reference_system,
)
from drift.scenarios.paper import DMDC_RANK_PAPER
from drift.studies.readings import (
    DISCRETIZATION_RULE,
    DMDC_RULE,
    FAMILIES,
    REAR_LIMIT_RULE,
    ReadingSettings,
    readings_record,
    score_discretizations,
    score_dmdc,
    score_rear_limits,
)
from drift.studies.readings.families import (
    DISCRETIZATION_FAMILY,
    DMDC_FAMILY,
    FIG2_STEERING_DEG,
    REAR_LIMIT_FAMILY,
    Reading,
    ReadingFamily,
)
from drift.studies.readings.numbers import decrease_level_method, discretization_numbers
from drift.studies.readings.rear_limit import (
    best_reading,
    count_claim_holds,
    paper_references,
    reference_record,
    relative_errors,
    score_reading,
)
from drift.studies.readings.scoring import printed_value, relative_error, score_family
from drift.vehicle.model import VehicleModel
from drift.vehicle.transformed import TransformedSystem

CLAIMS = Path(__file__).resolve().parents[1] / "paper" / "claims.json"


def load_claims():
    """The repository's claims (the autouse fixture points DRIFT_ROOT elsewhere)."""
    return _load_claims(CLAIMS)


def test_count_claim_on_synthetic_counts():
    assert count_claim_holds({"-4": 1, "-3": 3, "0": 3, "3": 3, "4": 1})
    assert not count_claim_holds({"-4": 2, "-3": 3, "0": 3})  # two at -4 deg breaks "otherwise only one"
    assert not count_claim_holds({"0": 1})


def test_paper_references_come_from_the_claims():
    refs = paper_references(load_claims())
    vx, x, u = refs["vx20"]
    assert vx == 20.0 and x.shape == (3,) and u.shape == (2,)
    with pytest.raises(KeyError, match="no printed value"):
        paper_references(load_claims(), keys=("vx99",))


def test_relative_errors_are_zero_against_itself(model):
    rec = reference_record(model, 20.0)
    target = (20.0, np.array(rec["x_ref"]), np.array(rec["u_ref"]))
    assert np.all(relative_errors(rec, target) == 0.0)


def test_the_scores_of_4c_agree_with_the_rule():
    targets = paper_references(load_claims())
    deltas = np.arange(-8, 9)
    scores = {r: score_reading(VehicleModel(rear_limit=r), targets, deltas) for r in ("none", "scale", "clip")}
    # "none" finds two equilibria at +-4 deg, which breaks the count claim (notebook 02)
    assert not scores["none"].count_claim_holds
    assert scores["clip"].count_claim_holds and scores["scale"].count_claim_holds
    # the rule (REAR_LIMIT_RULE), not this score, fixes the default; the score happens to agree with it
    assert best_reading(scores) == "clip" == REAR_LIMIT_FAMILY.default == VehicleModel().rear_limit


# ------------------------------------------------------------ the machinery
def test_each_default_comes_from_its_rule_and_is_one_of_its_readings():
    for family in FAMILIES.values():
        assert family.default in family.names and family.library in family.names
        assert family.rule.startswith(f'"{family.default}"')  # the rule names the reading it picks
    assert REAR_LIMIT_FAMILY.rule == REAR_LIMIT_RULE and REAR_LIMIT_FAMILY.default == VehicleModel().rear_limit
    assert DISCRETIZATION_FAMILY.rule == DISCRETIZATION_RULE and DISCRETIZATION_FAMILY.default == "rk4"
    assert TransformedSystem.__dataclass_fields__["discretization"].default == DISCRETIZATION_FAMILY.default
    assert DMDC_FAMILY.rule == DMDC_RULE and DMDC_FAMILY.default == "input_space"
    assert DMDC_FAMILY.library == "output_space"  # the design fits without truncation (paper_koopman_design)
    with pytest.raises(ValueError, match="reading must be one of"):
        DMDC_FAMILY.reading("p3")


def test_printed_values_are_read_from_the_claims():
    claims = load_claims()
    K = printed_value(claims, "terminal.K")
    assert np.shape(K) == (2, 3)
    x20 = printed_value(claims, "equilibrium.vx20.x_ref")  # printed component by component
    assert x20 == [c for c in paper_references(claims)["vx20"][1]]
    with pytest.raises(KeyError, match="no printed value"):
        printed_value(claims, "terminal.nothing")


def test_relative_error_is_the_reports_definition():
    assert relative_error([[1.1, 2.0], [3.0, 4.0]], [[1.0, 2.0], [3.0, 4.0]]) == pytest.approx(0.1)
    assert relative_error([0.5, 2.0], [0.0, 2.0]) == pytest.approx(0.5)  # printed 0: the absolute error
    assert relative_error([3.0, 4.0], [0.0, 5.0], norm=True) == pytest.approx(np.hypot(3.0, 1.0) / 5.0)
    assert relative_error(True, True) is None and relative_error(None, 1.0) is None
    with pytest.raises(ValueError, match="does not match the printed shape"):
        relative_error([1.0, 2.0], [1.0, 2.0, 3.0])


def test_score_family_compares_each_affected_number():
    claims = load_claims()
    K = np.array(printed_value(claims, "terminal.K"))
    family = ReadingFamily(
        "toy",
        "a made-up detail",
        (
            Reading("toy", "exact", "gives the printed K", (("K", "terminal.K"),)),
            Reading("toy", "off", "K 10 % too large", (("K", "terminal.K"),)),
        ),
        default="exact",
        rule='"exact": made up for the test',
        library="exact",
    )
    score = score_family(family, lambda r: {"K": K if r == "exact" else 1.1 * K, "extra": r}, claims)
    assert score.relative_errors("exact") == {"K": 0.0}
    assert score.relative_errors("off")["K"] == pytest.approx(0.1)
    rec = score.record()
    assert rec["default"] == "exact" and rec["paper"]["K"] == K.tolist() and rec["off"]["extra"] == "off"
    assert rec["off"]["relative_error_norm"]["K"] == pytest.approx(0.1)
    rows = score.table()
    assert [(r["reading"], r["number"], r["default"]) for r in rows] == [("exact", "K", True), ("off", "K", False)]
    only = score_family(family, lambda r: {"K": K}, claims, readings=["off"])  # a subset without the default
    assert tuple(only.numbers) == ("off",) and "exact" not in only.record()
    with pytest.raises(ValueError, match="reading must be one of"):
        score_family(family, lambda r: {"K": K}, claims, readings=["neither"])


def test_settings_are_validated():
    for bad in ({"n_samples": 0}, {"alpha_rtol": 0.0}, {"alpha_rtol": 1.0}, {"vx_count": 0.0}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            ReadingSettings(**bad)
    with pytest.raises(ValueError, match="family must be one of"):
        readings_record(load_claims(), families=["friction"])


# --------------------------------------------------------------- the families
def test_rear_limit_family_folds_the_comparison_of_4c():
    claims = load_claims()
    score = score_rear_limits(claims)
    old = score_reading(VehicleModel(rear_limit="scale"), paper_references(claims), FIG2_STEERING_DEG)
    rec = score.record()
    assert rec["scale"]["mean_rel_error"] == old.mean_rel_error
    assert rec["none"]["count_claim_holds"] is False and rec["clip"]["count_claim_holds"] is True
    expected = relative_errors(old.references["vx20"], paper_references(claims)["vx20"])
    assert rec["scale"]["relative_error"]["vx20.x_ref"] == pytest.approx(np.max(expected[:3]), rel=1e-12)
    assert rec["scale"]["relative_error"]["vx20.u_ref"] == pytest.approx(np.max(expected[3:]), rel=1e-12)
    assert rec["scale"]["relative_error"]["count_claim_holds"] is None


def test_dmdc_readings_on_the_paper_data():
    claims = load_claims()
    rec = score_dmdc(claims).record()
    assert (rec["input_space"]["p"], rec["input_space"]["r"]) == (DMDC_RANK_PAPER, 3)
    assert (rec["output_space"]["p"], rec["output_space"]["r"]) == (5, DMDC_RANK_PAPER)
    # as in tests/test_dmdc.py: p = 3 does not predict (15), p = 5 does (Fig. 11 reports 0.95 %)
    assert rec["input_space"]["rmse_percent"] > 50.0 and rec["output_space"]["rmse_percent"] < 5.0
    # the output-space reading is the library's untruncated design
    design = fit_dmdc(*(getattr(paper_koopman_data(reference_system(KOOPMAN_REFERENCE)), a) for a in "X Xp U".split()))
    K_D = lqr_terminal(design.A_D, design.B_D, PAPER_Q, PAPER_R, PAPER_KAPPA).K
    np.testing.assert_allclose(rec["output_space"]["K_D"], K_D, rtol=1e-9)
    expected = relative_error(K_D, printed_value(claims, "kmpc.K_D"))
    assert rec["output_space"]["relative_error"]["K_D"] == pytest.approx(expected, rel=1e-9)
    json.dumps(rec)


@pytest.fixture(scope="module")
def discretization_values():
    fast = ReadingSettings(decrease=False)
    return {d: discretization_numbers(d, fast) for d in ("rk4", "euler", "zoh")}


def test_discretization_readings_of_k_and_p(discretization_values):
    rk4, euler, zoh = (discretization_values[d] for d in ("rk4", "euler", "zoh"))
    # "rk4" is the library's (40), (41)
    library = lqr_terminal(*reference_system(NMPC_REFERENCE).linearize(), PAPER_Q, PAPER_R, PAPER_KAPPA)
    assert np.array_equal(rk4["K"], library.K) and np.array_equal(rk4["P"], library.P)
    # "zoh" differs from "rk4" by O(Ts^5) in (22), "euler" by O(Ts^2)
    np.testing.assert_allclose(zoh["K"], rk4["K"], rtol=1e-6)
    assert relative_error(euler["K"], rk4["K"], norm=True) > 1e-3
    assert rk4["alpha_decrease"] is None and rk4["alpha"] is None  # decrease=False
    assert rk4["alpha_method"] is None and rk4["alpha_rtol"] is None  # no level, no method
    assert rk4["alpha_state_set"] > 0 and rk4["alpha_input_set"] > 0
    for v in discretization_values.values():
        assert v["rmse_percent"] < 5.0 and v["rmse_percent_rk4"] < 5.0
    assert rk4["rmse_percent"] == rk4["rmse_percent_rk4"]


def test_discretization_decrease_level_and_record_keys():
    claims = load_claims()
    settings = ReadingSettings(n_samples=100, alpha_rtol=0.1)
    score = score_discretizations(claims, settings, readings=["euler"])
    rec = score.record()["euler"]
    for key in ("K", "P", "alpha_state_set", "alpha_input_set", "alpha_decrease", "K_D", "P_bar", "rmse_percent"):
        assert key in rec and key in rec["relative_error"]
    assert np.shape(rec["K"]) == (2, 3) and np.shape(rec["P"]) == (3, 3)
    assert rec["alpha"] == min(rec["alpha_state_set"], rec["alpha_input_set"], rec["alpha_decrease"])
    # the record says how the level was found: sampled, the lower end of a bracket of the settings' tolerance
    assert rec["alpha_rtol"] == 0.1 and rec["alpha_method"] == decrease_level_method(settings)
    assert rec["alpha_method"].startswith("sampled, not proved") and "<= 0.1," in rec["alpha_method"]
    section = render_readings({"readings": {"discretization": {**score.record(), "table": score.table()}}})
    assert f"alpha_decrease (alpha is the smallest of the three levels): {rec['alpha_method']}." in section
    # the level certified on the samples holds on fresh samples of the same size
    system = replace(reference_system(NMPC_REFERENCE), discretization="euler")
    ti = lqr_terminal(*system.linearize(), PAPER_Q, PAPER_R, PAPER_KAPPA)
    pts = sample_ellipsoid(ti.P, rec["alpha_decrease"], 2000, np.random.default_rng(7))
    assert np.max(decrease_margin(system, ti, pts)) <= 0.0
    json.dumps(score.record())
