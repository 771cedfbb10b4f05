"""Koopman-MPC: Problem 2 (cvxpy, DPP) against Problem 3 (condensed QP), failures and fallbacks."""

import numpy as np
import pytest

from drift.koopman.mpc import KoopmanMPC
from drift.koopman.qp import condensed_qp
from drift.scenarios import paper_koopman_design
from drift.simulation import simulate
from drift.studies.formulations import TIGHT_TOLERANCES, compare_formulations


@pytest.fixture(scope="module")
def design():
    return paper_koopman_design(seed=0)


def test_problem2_is_dpp_and_solves(design):
    ctl = design.controller(solver="cvxpy")
    assert ctl.problem.is_dpp()
    res = ctl.solve(np.array([-1.0, 0.2, -2.0]))
    assert res.success and res.status == "optimal" and not res.fallback
    assert res.du_pred.shape == (15, 2) and res.dx_pred.shape == (16, 3)
    assert np.all(design.input_set.contains(res.du_pred, tol=1e-6))
    assert design.terminal_set.contains(res.dx_pred[-1], tol=1e-6)


@pytest.mark.parametrize("terminal", [True, False])
def test_problem3_matches_problem2(design, terminal):
    p2 = design.controller(terminal=terminal, solver="cvxpy", clarabel=TIGHT_TOLERANCES)
    p3 = design.controller(terminal=terminal, solver="clarabel", clarabel=TIGHT_TOLERANCES)
    rng = np.random.default_rng(5)
    states = rng.uniform([-1.5, -0.2, -2.5], [1.5, 0.2, 2.5], (40, 3))
    compared = 0
    for dx in states:
        a, b = p2.solve(dx), p3.solve(dx)
        assert a.success == b.success
        if a.success:
            compared += 1
            # the same strictly convex QP solved to relative gap 1e-11 by two routes: inputs are O(1e4) N
            # and agree to ~1e-5 N; 1e-2 N (relative 1e-6) leaves room for round-off
            np.testing.assert_allclose(a.du_pred, b.du_pred, atol=1e-2)
            assert a.cost == pytest.approx(b.cost, rel=1e-9)
    assert compared >= 15  # about half of this box is feasible with X_f


def test_compare_formulations_at_default_tolerance_is_close(design):
    states = np.random.default_rng(9).uniform([-1, -0.1, -2], [1, 0.1, 2], (8, 3))
    c = compare_formulations(design, states, clarabel={}, atol=1.0)  # default Clarabel gap ~1e-8: ~0.5 N
    assert c.same_feasibility and c.n_feasible >= 1 and c.matches


def test_condensed_cost_equals_rollout_cost(design):
    d = design
    qp = condensed_qp(
        d.dmdc.A_D, d.dmdc.B_D, d.Q, d.R, d.horizon, d.state_set, d.input_set, d.terminal_set, d.terminal.P
    )
    rng = np.random.default_rng(2)
    dx, U = rng.normal(size=3), rng.normal(scale=300, size=(d.horizon, 2))
    xs = [dx]
    for u in U:
        xs.append(d.dmdc.A_D @ xs[-1] + d.dmdc.B_D @ u)
    xs = np.array(xs)
    J = sum(x @ d.Q @ x for x in xs[:-1]) + sum(u @ d.R @ u for u in U) + xs[-1] @ d.terminal.P @ xs[-1]
    assert qp.cost(U.reshape(-1), dx) == pytest.approx(J, rel=1e-9)  # pure linear algebra
    np.testing.assert_allclose((qp.S_x @ dx + qp.S_u @ U.reshape(-1)).reshape(-1, 3), xs[1:], atol=1e-12)


@pytest.mark.parametrize("solver", ["cvxpy", "clarabel", "daqp"])
def test_infeasible_initial_state_uses_documented_fallback(design, solver):
    ctl = design.controller(solver=solver)
    bad = np.array([0.0, 0.0, 15.0])  # dv_x = 15 m/s > 10 m/s allowed by (44b)
    res = ctl.solve(bad)
    assert not res.success and res.fallback == "saturated_feedback"
    np.testing.assert_allclose(res.du, np.clip(design.terminal.K @ bad, design.input_set.lb, design.input_set.ub))
    # after a successful plan the fallback is its next input
    ok = ctl.solve(np.array([-0.5, 0.1, -1.0]))
    res = ctl.solve(bad)
    assert ok.success and res.fallback == "previous_plan"
    np.testing.assert_allclose(res.du, ok.du_pred[1])


def test_short_closed_loop_respects_constraints(design):
    run = simulate(design.system, design.controller(solver="cvxpy"), [-1.0, 0.2, -2.0], 120)
    assert run.solver_failures == 0 and not run.terminated
    assert run.max_constraint_violation() <= 1e-6  # solver feasibility tolerance on O(1e4) N inputs
    assert np.linalg.norm(run.dx[-1]) < 0.5 * np.linalg.norm(run.dx[0])


def test_bad_arguments_raise(design):
    d = design
    with pytest.raises(ValueError, match="A_D must have shape"):
        KoopmanMPC(np.eye(2), d.dmdc.B_D, d.Q, d.R, 15, d.state_set, d.input_set)
    with pytest.raises(ValueError, match="horizon"):
        KoopmanMPC(d.dmdc.A_D, d.dmdc.B_D, d.Q, d.R, 0, d.state_set, d.input_set)
    with pytest.raises(ValueError, match="solver must be one of .'cvxpy', 'clarabel'"):
        KoopmanMPC(d.dmdc.A_D, d.dmdc.B_D, d.Q, d.R, 15, d.state_set, d.input_set, solver="daqp")
    with pytest.raises(ValueError, match=r"solver must be one of \('cvxpy', 'clarabel', 'daqp'\), got 'fast'"):
        d.controller(solver="fast")
    with pytest.raises(ValueError, match="Q must be positive definite"):
        KoopmanMPC(d.dmdc.A_D, d.dmdc.B_D, -d.Q, d.R, 15, d.state_set, d.input_set)
    with pytest.raises(ValueError, match="horizon must be an integer"):
        KoopmanMPC(d.dmdc.A_D, d.dmdc.B_D, d.Q, d.R, 15.5, d.state_set, d.input_set)
    with pytest.raises(ValueError, match="unknown Clarabel settings"):
        d.controller(solver="cvxpy", clarabel={"tol_gap": 1e-9})
