"""Steady-state target and model disturbance of the Koopman-MPC (offset-free MPC), and X_f for moving targets.

The target is built as a true steady state of the linear model with disturbance: choose (dx_s, du_s), then
d = dx_s - A_D dx_s - B_D du_s, so that dx_s = A_D dx_s + B_D du_s + d holds exactly.  In the shifted
coordinates e = dx - dx_s, v = du - du_s the problem is the paper's, so on the nominal linear model the optimal
cost is a Lyapunov function (it decreases by at least the stage cost) and the state converges to dx_s.
"""

import itertools

import numpy as np
import pytest

from conftest import SEED
from drift.control.base import Target
from drift.koopman.design import shrunk_box, tightened_terminal_set
from drift.koopman.qp import condensed_qp, daqp_form
from drift.koopman.terminal_set import check_terminal_set
from drift.scenarios import KOOPMAN_DX0, paper_koopman_design
from drift.studies.formulations import TIGHT_TOLERANCES

SOLVERS = ("cvxpy", "clarabel", "daqp")
MARGIN = (np.array([0.5, 0.05, 0.5]), np.array([300.0, 300.0]))
"""Target margins (m/s, rad/s, m/s), (N) of the tests."""

# The paper's numbers before the target and the soft constraints existed (DAQP, the code of commit dc67ad2):
# first input du*(k) (N) and cost (34a) at four states, with X_f and P_bar and without; None = infeasible.
# cvxpy and Clarabel at TIGHT_TOLERANCES agree with DAQP to ~1e-7 N here, so 1e-3 N is far below any change of
# the problem and far above round-off.
PAPER_STATES = ([-1.0, 0.2, -2.0], [0.5, -0.05, 1.0], [-2.0, 0.3, 3.0], [1.0, 0.1, -3.0])
PAPER_NUMBERS = {
    True: [
        ([-12504.541145084346, 2333.9091219629922], 27295.57986747434),
        None,
        None,
        None,
    ],
    False: [
        ([-3084.6645183894816, 183.86766958161334], 9856.268253551807),
        ([1168.5289643622875, -113.50747070856102], 1850.8415519712232),
        ([-4992.150361988059, -1188.183218174638], 31531.262374016722),
        ([588.2796421632492, 828.8287499054466], 6798.322197217934),
    ],
}


@pytest.fixture(scope="module")
def design():
    return paper_koopman_design(seed=0)


@pytest.fixture(scope="module")
def target(design):
    """A steady state of dx+ = A_D dx + B_D du + d inside MARGIN."""
    A, B = design.dmdc.A_D, design.dmdc.B_D
    dx_s, du_s = np.array([0.3, -0.03, 0.4]), np.array([150.0, -100.0])
    t = Target(dx_s, du_s, dx_s - A @ dx_s - B @ du_s)
    np.testing.assert_allclose(A @ t.dx + B @ t.du + t.d, t.dx, atol=1e-14)
    return t


def _controller(design, solver, **kw):
    return design.controller(solver=solver, **({} if solver == "daqp" else {"clarabel": TIGHT_TOLERANCES}), **kw)


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("terminal", [True, False])
def test_no_target_reproduces_the_paper_numbers(design, solver, terminal):
    for dx, expected in zip(PAPER_STATES, PAPER_NUMBERS[terminal]):
        for target in (None, Target()):
            ctl = _controller(design, solver, terminal=terminal)
            res = ctl.solve(np.array(dx), target)
            if expected is None:
                assert not res.success and res.fallback == "saturated_feedback"
                K_dx = design.terminal.K @ np.array(dx)
                np.testing.assert_array_equal(res.du, np.clip(K_dx, design.input_set.lb, design.input_set.ub))
                continue
            assert res.success and res.slack == 0.0
            np.testing.assert_allclose(res.du, expected[0], atol=1e-3)
            assert res.cost == pytest.approx(expected[1], rel=1e-9)


def test_condensed_target_terms_equal_the_rollout(design, target, rng):
    d = design
    qp = condensed_qp(
        d.dmdc.A_D, d.dmdc.B_D, d.Q, d.R, d.horizon, d.state_set, d.input_set, d.terminal_set, d.terminal.P
    )
    dx, U = rng.normal(size=3), rng.normal(scale=300, size=(d.horizon, 2))
    xs = [dx]
    for u in U:
        xs.append(d.dmdc.A_D @ xs[-1] + d.dmdc.B_D @ u + target.d)
    xs = np.array(xs)
    e, v = xs - target.dx, U - target.du
    J = sum(x @ d.Q @ x for x in e[:-1]) + sum(u @ d.R @ u for u in v) + e[-1] @ d.terminal.P @ e[-1]
    assert qp.cost(U.reshape(-1), dx, target) == pytest.approx(J, rel=1e-9)  # pure linear algebra
    # the rows C U >= b(theta): state box at k+1..k+N-1 and X_f centred on dx_s, from the rollout
    rows = qp.C @ U.reshape(-1) - qp.b(dx, target)
    first, last = qp.n_input_rows, qp.n_input_rows + qp.n_state_rows
    box = np.concatenate([np.concatenate([d.state_set.ub - x, x - d.state_set.lb]) for x in xs[1:-1]])
    np.testing.assert_allclose(rows[first:last], box, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(rows[last:], d.terminal_set.b - d.terminal_set.H @ e[-1], rtol=1e-9, atol=1e-9)
    # the DAQP form carries the same target terms
    form = daqp_form(qp)
    V, t = U.reshape(-1) / form.scale, target.vector
    f = form.f_0 + form.f_x @ dx + form.f_t @ t
    assert 0.5 * V @ form.H @ V + f @ V == pytest.approx(qp.cost(U, dx, target) - qp.constant(dx, target), rel=1e-9)
    lo = form.lower_0 + form.lower_x @ dx + form.lower_t @ t
    up = form.upper_0 + form.upper_x @ dx + form.upper_t @ t
    two = form.upper_0 < 1e29
    AV = form.A @ V
    got = np.sort(np.concatenate([AV - lo, (up - AV)[two]]))
    norms = np.linalg.norm(form.scale * qp.C, axis=1)
    want = np.sort((rows / norms)[first:])
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("solver", SOLVERS)
def test_at_the_target_the_plan_is_the_steady_state(design, target, solver):
    ctl = _controller(design, solver, target_margin=MARGIN)
    res = ctl.solve(target.dx, target)
    assert res.success
    # zero cost is attained by holding du_s: the unique optimum (strictly convex cost)
    assert abs(res.cost) <= 1e-4  # costs of this problem are ~1e4 at unit deviations; solver tolerance
    np.testing.assert_allclose(res.du_pred, np.tile(target.du, (design.horizon, 1)), atol=1e-2)
    np.testing.assert_allclose(res.dx_pred, np.tile(target.dx, (design.horizon + 1, 1)), atol=1e-6)


def test_closed_loop_of_the_linear_model_converges_to_the_target(design, target):
    A, B = design.dmdc.A_D, design.dmdc.B_D
    ctl = design.controller(solver="daqp", target_margin=MARGIN)
    x0 = np.array([-0.5, 0.1, -1.0])  # inside the (smaller) feasible set of the tightened X_f around dx_s
    x, costs, stage = x0.copy(), [], []
    for _ in range(1500):
        res = ctl.solve(x, target)
        assert res.success and not res.reference_fallback
        costs.append(res.cost)
        e, v = x - target.dx, res.du - target.du
        stage.append(e @ design.Q @ e + v @ design.R @ v)
        x = A @ x + B @ res.du + target.d  # the nominal model with its disturbance
    costs, stage = np.array(costs), np.array(stage)
    # the optimal cost is a Lyapunov function: V(x+) <= V(x) - l(x, u) (round-off of costs ~1e4: 1e-7)
    assert np.all(costs[1:] <= costs[:-1] - stage[:-1] + 1e-7 * costs[0])
    np.testing.assert_allclose(x, target.dx, atol=1e-6)  # no offset
    np.testing.assert_allclose(res.du, target.du, atol=1e-2)
    # the three formulations of the target agree on the first steps of that loop
    for solver in ("cvxpy", "clarabel"):
        other = _controller(design, solver, target_margin=MARGIN)
        fast = design.controller(solver="daqp", target_margin=MARGIN)
        x = x0.copy()
        for _ in range(5):
            a, b = other.solve(x, target), fast.solve(x, target)
            np.testing.assert_allclose(a.du_pred, b.du_pred, atol=1e-2)
            assert a.cost == pytest.approx(b.cost, rel=1e-7)
            np.testing.assert_allclose(a.dx_pred, b.dx_pred, atol=1e-6)
            x = A @ x + B @ b.du + target.d


@pytest.mark.parametrize("solver", ["clarabel", "daqp"])
def test_fallback_feedback_is_centred_on_the_target(design, target, solver):
    ctl = design.controller(solver=solver)
    bad = np.array([0.0, 0.0, 15.0])  # outside Delta X_D: the hard controller does not solve
    res = ctl.solve(bad, target)
    assert not res.success and res.fallback == "saturated_feedback"
    du = design.terminal.K @ (bad - target.dx) + target.du
    np.testing.assert_allclose(res.du, np.clip(du, design.input_set.lb, design.input_set.ub))


def _room(X_f, design, margin_x, margin_u):
    """Smallest room left in Delta X_D by dx_s + X_f and in Delta U_D by K X_f + du_s, over the margins (LPs)."""
    K, xs, us = design.terminal.K, design.state_set, design.input_set
    x_hi = np.array([X_f.support(e) for e in np.eye(3)])
    x_lo = -np.array([X_f.support(-e) for e in np.eye(3)])
    u_hi = np.array([X_f.support(k) for k in K])
    u_lo = -np.array([X_f.support(-k) for k in K])
    return min(
        np.min(xs.ub - x_hi - margin_x),
        np.min(x_lo - margin_x - xs.lb),
        np.min(us.ub - u_hi - margin_u),
        np.min(u_lo - margin_u - us.lb),
    )


def test_tightened_terminal_set_keeps_targets_inside(design):
    mx, mu = MARGIN
    ti = design.terminal
    X_f = tightened_terminal_set(ti.A_k, ti.K, design.state_set, design.input_set, mx, mu)
    assert _room(X_f, design, mx, mu) >= -1e-9  # LP tolerance
    assert _room(design.terminal_set, design, mx, mu) < -1.0  # the paper's X_f is not built for moving targets
    # every corner target moves every vertex of X_f only inside Delta X_D
    V = X_f.vertices()
    for signs in itertools.product((-1.0, 1.0), repeat=3):
        assert np.all(design.state_set.contains(V + np.array(signs) * mx, tol=1e-9))
    # (C3)-(C5) for the shrunk boxes, and the set is the origin-containing invariant set of A_K
    check = check_terminal_set(X_f, ti.A_k, ti.K, shrunk_box(design.state_set, mx), shrunk_box(design.input_set, mu))
    assert check.C3 and check.C4 and check.C5
    # zero margins give the paper's X_f back
    X_0 = tightened_terminal_set(ti.A_k, ti.K, design.state_set, design.input_set, np.zeros(3), np.zeros(2))
    assert len(X_0.b) == len(design.terminal_set.b)
    np.testing.assert_allclose(np.sort(X_0.b), np.sort(design.terminal_set.b), rtol=1e-9)
    # the controller uses it; a pair or an object with x, u are both accepted
    ctl = design.controller(solver="clarabel", target_margin=MARGIN)
    np.testing.assert_array_equal(ctl.terminal_set.H, X_f.H)

    class Margin:
        x, u = MARGIN

    np.testing.assert_array_equal(design.controller(solver="cvxpy", target_margin=Margin()).terminal_set.b, X_f.b)


def test_bad_margins_and_targets_raise(design):
    ti, xs, us = design.terminal, design.state_set, design.input_set
    mx, mu = MARGIN
    with pytest.raises(ValueError, match=r"margin_x must be 3 finite numbers >= 0"):
        tightened_terminal_set(ti.A_k, ti.K, xs, us, -mx, mu)
    with pytest.raises(ValueError, match=r"margin_u must be 2 finite numbers >= 0"):
        tightened_terminal_set(ti.A_k, ti.K, xs, us, mx, np.array([300.0, np.nan]))
    with pytest.raises(ValueError, match=r"margin_u must be 2 finite numbers >= 0"):
        tightened_terminal_set(ti.A_k, ti.K, xs, us, mx, mx)
    # dF_yf <= 1168.5 N in (44a): a margin of 1200 N leaves no room
    with pytest.raises(ValueError, match=r"margin_u\[0\] = 1200 leaves no room for dF_yf"):
        tightened_terminal_set(ti.A_k, ti.K, xs, us, mx, np.array([1200.0, 300.0]))
    with pytest.raises(ValueError, match="needs terminal=True"):
        design.controller(terminal=False, solver="cvxpy", target_margin=MARGIN)
    with pytest.raises(ValueError, match="target_margin must be a pair"):
        design.controller(solver="cvxpy", target_margin=np.zeros(5))
    for solver in SOLVERS:
        with pytest.raises(ValueError, match="target must be a drift.control.base.Target"):
            design.controller(solver=solver).solve(KOOPMAN_DX0, target=np.zeros(8))
    with pytest.raises(ValueError, match="Target.d must be a finite vector of 3 entries"):
        Target(np.zeros(3), np.zeros(2), np.zeros(2))


def test_seeded_targets_inside_the_margin_are_feasible_at_their_steady_state(design):
    """Targets drawn inside the margins: the hard MPC with the tightened X_f solves at each of them."""
    A, B = design.dmdc.A_D, design.dmdc.B_D
    ctl = design.controller(solver="daqp", target_margin=MARGIN)
    rng = np.random.default_rng(SEED)
    for _ in range(20):
        dx_s, du_s = rng.uniform(-1, 1, 3) * MARGIN[0], rng.uniform(-1, 1, 2) * MARGIN[1]
        t = Target(dx_s, du_s, dx_s - A @ dx_s - B @ du_s)
        ctl.reset()
        res = ctl.solve(dx_s + 0.01 * rng.normal(size=3) * MARGIN[0], t)
        assert res.success and not res.reference_fallback
