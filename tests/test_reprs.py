"""Results print what they are, not their arrays (drift.reprs)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pytest

from drift.control.base import ControlResult
from drift.control.terminal import lqr_terminal
from drift.koopman.dmdc import validate
from drift.reprs import short_repr, short_value
from drift.scenarios import KOOPMAN_REFERENCE, PAPER_Q, PAPER_R, paper_koopman_design, reference_system
from drift.simulation import simulate
from drift.vehicle.pose import integrate_pose


@dataclass(frozen=True)
class _Example:
    x: np.ndarray
    n: int = 3
    tol: float = 1.0 / 3.0
    name: str = "a" * 100
    items: tuple = (1, 2, 3, 4, 5)
    hidden: np.ndarray = field(default_factory=lambda: np.zeros(4), repr=False)

    __repr__ = short_repr


def test_short_repr_shows_shapes_scalars_and_lengths():
    assert repr(_Example(np.zeros((2, 3)))) == (
        "_Example(x=array(2, 3), n=3, tol=0.333333, name=str(102 characters), items=[5 items])"
    )
    assert short_value(np.float64(2.5)) == "2.5" and short_value(np.bool_(True)) == "True"
    assert short_value(None) == "None"


@pytest.fixture(scope="module")
def design():
    return paper_koopman_design()


def _printed(obj) -> str:
    text = repr(obj)
    assert "array([" not in text and "\n" not in text and len(text) < 400, text
    return text


def test_the_results_a_user_prints_are_short(design):
    system = reference_system(KOOPMAN_REFERENCE)
    assert _printed(ControlResult(np.zeros(2), True, "optimal", 1e-3, dx_pred=np.zeros((16, 3)))).startswith(
        "ControlResult(du=array(2,), success=True, status='optimal'"
    )
    assert "K=array(2, 3)" in _printed(lqr_terminal(*system.linearize(), PAPER_Q, PAPER_R))
    assert "horizon=15" in _printed(design)
    assert "A_D=array(3, 3)" in _printed(design.dmdc) and "rank=5" in _printed(design.dmdc)
    _printed(design.data)
    _printed(validate(system, design.dmdc, (1.0, 0.1, -1.0), 15))
    run = simulate(system, design.controller(solver="daqp"), [-0.3, 0.03, -0.5], 20)
    assert "steps=20" in _printed(run)
    _printed(integrate_pose(run.x, run.Ts))
