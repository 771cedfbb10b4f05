"""The checked infeasibility certificate of DAQP's verdicts (drift.realtime.dense_qp.InfeasibilityCheck).

The proofs are checked against an independent computation: the smallest largest row violation over
the box, t*, from a linear program solved by HiGHS (scipy).  A proof is sound if its margin never
exceeds t*; feasible constraints (t* = 0) are never called infeasible.
"""

import numpy as np
import pytest
from scipy.optimize import linprog

from drift.realtime.dense_qp import DAQP_INF, InfeasibilityCheck

SEED = 20261220


def _least_violation(A, lb, ub, blower, bupper):
    """t* = min over lb <= x <= ub of the largest violation of blower <= A x <= bupper (HiGHS)."""
    m, n = A.shape
    c = np.r_[np.zeros(n), 1.0]
    up, lo = bupper < DAQP_INF, blower > -DAQP_INF
    A_ub = np.vstack([np.hstack([A[up], -np.ones((up.sum(), 1))]), np.hstack([-A[lo], -np.ones((lo.sum(), 1))])])
    b_ub = np.r_[bupper[up], -blower[lo]]
    res = linprog(c, A_ub=A_ub, b_ub=b_ub, bounds=[*zip(lb, ub), (0, None)], method="highs")
    assert res.status == 0
    return res.fun


def _problem(rng, m, n):
    A = rng.normal(size=(m, n))
    A /= np.linalg.norm(A, axis=1, keepdims=True)
    lb, ub = -rng.uniform(0.5, 2.0, n), rng.uniform(0.5, 2.0, n)
    return A, lb, ub


def test_feasible_constraints_are_never_certified():
    rng = np.random.default_rng(SEED)
    for _ in range(40):
        A, lb, ub = _problem(rng, 40, 12)
        check = InfeasibilityCheck(A, lb, ub)
        x0 = rng.uniform(lb, ub)
        ax = A @ x0
        blower, bupper = ax - rng.uniform(0, 0.1, 40), ax + rng.uniform(0, 0.1, 40)
        bupper[rng.random(40) < 0.3] = DAQP_INF  # one-sided rows
        cert = check.certify(blower, bupper)
        assert not cert.infeasible
        assert cert.margin <= 1e-12  # x0 violates nothing, and the margin bounds its violation from below


def test_infeasible_constraints_are_proved_and_the_margin_is_sound():
    rng = np.random.default_rng(SEED + 1)
    proved = 0
    for _ in range(40):
        A, lb, ub = _problem(rng, 40, 12)
        check = InfeasibilityCheck(A, lb, ub)
        centre = rng.normal(size=40) * 3.0  # row targets no x of the box meets at once
        blower, bupper = centre - 0.05, centre + 0.05
        t_star = _least_violation(A, lb, ub, blower, bupper)
        cert = check.certify(blower, bupper)
        assert cert.margin <= t_star + 1e-9  # sound: every x of the box violates some row by >= margin
        if t_star > 1e-3:
            assert cert.infeasible and cert.margin >= t_star / np.sqrt(40) - 1e-9
            proved += 1
    assert proved >= 30


def test_certificate_holds_when_only_one_side_of_a_row_is_bounded():
    # x1 >= 1 and x1 <= 0.5 in the box [-1, 2]: the second row bounds from above only
    A = np.array([[1.0, 0.0], [1.0, 0.0]])
    check = InfeasibilityCheck(A, [-1.0, -1.0], [2.0, 2.0])
    cert = check.certify(np.array([1.0, -DAQP_INF]), np.array([DAQP_INF, 0.5]))
    assert cert.infeasible and cert.margin == pytest.approx(0.25, rel=1e-4)  # split the gap 0.5 evenly
    # the same rows, but x1 <= 1.5: feasible
    assert not check.certify(np.array([1.0, -DAQP_INF]), np.array([DAQP_INF, 1.5])).infeasible


def test_bad_input_is_refused():
    A = np.eye(2)
    with pytest.raises(ValueError, match="2 entries"):
        InfeasibilityCheck(A, [0.0], [1.0, 1.0])
    with pytest.raises(ValueError, match="finite"):
        InfeasibilityCheck(A, [0.0, -np.inf], [1.0, 1.0])
    with pytest.raises(ValueError, match="empty"):
        InfeasibilityCheck(A, [0.0, 2.0], [1.0, 1.0])
    with pytest.raises(ValueError, match="delta"):
        InfeasibilityCheck(A, [0.0, 0.0], [1.0, 1.0], delta=0.0)
    check = InfeasibilityCheck(A, [0.0, 0.0], [1.0, 1.0])
    with pytest.raises(ValueError, match="2 entries"):
        check.certify(np.zeros(3), np.ones(3))
    with pytest.raises(ValueError, match="NaN"):
        check.certify(np.array([0.0, np.nan]), np.ones(2))


def test_reset_makes_a_check_repeat_a_fresh_checks_work():
    """Certifications are warm-started from the last active set; after reset() a sequence of certifications
    takes the iterations and gives the multipliers of the same sequence on a new check."""
    rng = np.random.default_rng(SEED + 2)
    A, lb, ub = _problem(rng, 40, 12)
    rows = [rng.normal(size=40) * 3.0 for _ in range(4)]
    bounds = [(c - 0.05, c + 0.05) for c in rows]

    def run(check):
        return [check.certify(*b) for b in bounds]

    used = InfeasibilityCheck(A, lb, ub)
    warm = [run(used) for _ in range(2)][1]  # the second sequence starts where the first one ended
    used.reset()
    again, fresh = run(used), run(InfeasibilityCheck(A, lb, ub))
    assert [c.iterations for c in again] == [c.iterations for c in fresh]
    for a, b in zip(again, fresh):
        np.testing.assert_array_equal(a.multipliers, b.multipliers)
    assert [c.iterations for c in warm] != [c.iterations for c in fresh]  # the warm start did change the work
