"""Scoring of the readings of the rear friction circle (4c) against Section 2 of the paper."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from drift.report import load_claims as _load_claims
from drift.studies.readings import (
    best_reading,
    count_claim_holds,
    paper_references,
    reference_record,
    relative_errors,
    score_reading,
)
from drift.vehicle.model import VehicleModel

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


def test_clip_is_the_best_reading_and_the_library_default():
    targets = paper_references(load_claims())
    deltas = np.arange(-8, 9)
    scores = {r: score_reading(VehicleModel(rear_limit=r), targets, deltas) for r in ("none", "scale", "clip")}
    # "none" finds two equilibria at +-4 deg, which breaks the count claim (notebook 02)
    assert not scores["none"].count_claim_holds
    assert scores["clip"].count_claim_holds and scores["scale"].count_claim_holds
    assert best_reading(scores) == "clip" == VehicleModel().rear_limit
