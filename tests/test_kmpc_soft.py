"""Soft state and terminal constraints of the Koopman-MPC: exactness of the l1 penalty, infeasible states, errors.

Tolerances.  Where the hard Problem 3 is feasible and its multipliers lie below the weights, the soft QP has
the same solution (drift.koopman.soft): hard and soft differ only by their solvers' tolerances.  cvxpy and
Clarabel at TIGHT_TOLERANCES agree with each other to ~1e-5 N on inputs of order 1e4 N (test_koopman_mpc.py),
so 1e-2 N leaves room for round-off; DAQP solves both to the same active set (round-off only, 1e-3 N is DAQP's
primal tolerance of 1e-6 kN).  Slacks of the interior-point solvers are ~1e-9, below SLACK_TOL = 1e-6.
"""

import numpy as np
import pytest

from conftest import SEED
from drift.control.base import SLACK_TOL, SoftPenalty
from drift.koopman.mpc import KoopmanMPC
from drift.koopman.qp import condensed_qp, daqp_form
from drift.koopman.soft import largest_multipliers, soften
from drift.scenarios import KOOPMAN_DX0, PAPER_DISTURBANCE, paper_koopman_design
from drift.simulation import simulate
from drift.studies.formulations import TIGHT_TOLERANCES

SOLVERS = ("cvxpy", "clarabel", "daqp")


@pytest.fixture(scope="module")
def design():
    return paper_koopman_design(seed=0)


def _sample(rng, n):
    """2n states near the reference, where X_f binds and the hard problem is feasible about half the time."""
    return np.vstack(
        [
            rng.uniform([-1.5, -0.2, -2.5], [1.5, 0.2, 2.5], (n, 3)),
            rng.uniform([-4.0, -0.4, -6.0], [4.0, 0.4, 6.0], (n, 3)),
        ]
    )


@pytest.fixture(scope="module")
def penalty(design):
    """Exact-penalty weights calibrated on seeded states (Clarabel's duals of the hard Problem 3)."""
    return design.controller(solver="clarabel").exact_penalty(_sample(np.random.default_rng(SEED), 100))


@pytest.fixture(scope="module")
def disturbed_state(design):
    """The state right after the disturbance (47) at which the hard Problem 3 is infeasible (notebook 07)."""
    d = PAPER_DISTURBANCE.function(0, 66)
    run = simulate(design.system, design.controller(solver="daqp"), KOOPMAN_DX0, 66, disturbance=d)
    assert run.step_success[63] and not run.step_success[64]  # steps 64-69 fail in the 500-step run
    return run.dx[64]


def _controller(design, solver, **kw):
    return design.controller(solver=solver, **({} if solver == "daqp" else {"clarabel": TIGHT_TOLERANCES}), **kw)


def test_exact_penalty_is_twice_the_largest_multiplier(design, penalty):
    hard = design.controller(solver="clarabel")
    states = _sample(np.random.default_rng(SEED), 100)
    seen = np.zeros(2)
    for dx in states:
        res = hard.solve_condensed(dx)
        if res.success:
            seen = np.maximum(seen, largest_multipliers(hard.qp, res.multipliers))
    # X_f binds on this sample, (33e) does not (its multipliers are ~1e-6 < floor 1)
    assert seen[1] > 1e3 and seen[0] < 1.0
    assert penalty.terminal == pytest.approx(2.0 * seen[1], rel=1e-12) and penalty.state == 2.0
    # DAQP's multipliers give the same weights (an active-set solution against an interior-point one)
    daqp_penalty = design.controller(solver="daqp").exact_penalty(states)
    assert daqp_penalty.terminal == pytest.approx(penalty.terminal, rel=1e-4)
    assert daqp_penalty.state == penalty.state


@pytest.mark.parametrize("solver", SOLVERS)
def test_soft_equals_hard_where_hard_is_feasible(design, penalty, solver):
    hard = _controller(design, solver)
    soft = _controller(design, solver, constraints="soft", penalty=penalty)
    probe = design.controller(solver="clarabel")
    tol = 1e-3 if solver == "daqp" else 1e-2  # see the module docstring
    compared = beyond = 0
    for dx in _sample(np.random.default_rng(SEED + 1), 100):  # other states than the calibration's
        hard.reset()
        soft.reset()
        a, b = hard.solve(dx), soft.solve(dx)
        assert b.success and not b.reference_fallback, (dx, b.status)
        if not a.success:
            continue
        multipliers = largest_multipliers(probe.qp, probe.solve_condensed(dx).multipliers)
        if multipliers[0] >= penalty.state or multipliers[1] >= penalty.terminal:
            beyond += 1  # outside the guarantee: the penalty is exact only below the weights
            continue
        compared += 1
        assert b.slack <= SLACK_TOL and a.slack == 0.0
        np.testing.assert_allclose(b.du_pred, a.du_pred, atol=tol)
        assert b.cost == pytest.approx(a.cost, rel=1e-7)  # the penalty adds nothing at s = 0
    assert compared >= 70 and beyond <= 0.05 * (compared + beyond)


def test_a_penalty_below_the_multipliers_is_not_exact(design):
    """The weights matter: below the multipliers the soft plan leaves X_f where the hard one is feasible."""
    hard = design.controller(solver="daqp")
    weak = design.controller(solver="daqp", constraints="soft", penalty=SoftPenalty(1e-3, 1e-3))
    a, b = hard.solve(KOOPMAN_DX0), weak.solve(KOOPMAN_DX0)
    assert a.success and b.success
    assert b.slack > 1e-2 and b.cost < a.cost - 1.0
    assert not design.terminal_set.contains(b.dx_pred[-1], tol=1e-6)


@pytest.mark.parametrize("where", ["disturbed", "outside", "box_edge"])
def test_soft_solves_where_hard_is_infeasible(design, penalty, disturbed_state, where):
    dx = {
        "disturbed": disturbed_state,
        "outside": np.array([0.0, 0.0, 15.0]),  # dv_x = 15 m/s > 10 m/s allowed by (44b)
        "box_edge": 0.98 * design.state_set.ub,  # a large deviation near the box's corner
    }[where]
    plans = []
    for solver in SOLVERS:
        hard, soft = _controller(design, solver), _controller(design, solver, constraints="soft", penalty=penalty)
        a, b = hard.solve(dx), soft.solve(dx)
        assert not a.success
        assert b.success and b.slack > SLACK_TOL and not b.reference_fallback and not b.fallback, (solver, b.status)
        assert np.all(design.input_set.contains(b.du_pred, tol=1e-3))  # (33d) stays hard
        plans.append((b.du_pred, b.slack))
    # the small quadratic slack term makes the soft solution unique: the three solvers find the same one
    for du, slack in plans[1:]:
        np.testing.assert_allclose(du, plans[0][0], atol=1.0)
        assert slack == pytest.approx(plans[0][1], rel=1e-5)


def test_soft_closed_loop_through_the_disturbance(design, penalty):
    n = 300
    d = PAPER_DISTURBANCE.function(0, n)
    hard = simulate(design.system, design.controller(solver="daqp"), KOOPMAN_DX0, n, disturbance=d)
    soft_ctl = design.controller(solver="daqp", constraints="soft", penalty=penalty)
    soft = simulate(design.system, soft_ctl, KOOPMAN_DX0, n, disturbance=d)
    assert hard.solver_failures > 0  # the hard problem is infeasible after the disturbance ...
    assert soft.solver_failures == 0 and soft.reference_fallbacks == 0  # ... the soft one is not
    assert soft.slack_steps > 0 and np.all(soft.slack[:55] <= SLACK_TOL)  # slack only after the disturbance
    assert soft.max_constraint_violation() <= 1e-6 and not soft.terminated
    # before the disturbance both follow the paper's plan; both return towards the reference
    np.testing.assert_allclose(soft.du[:55], hard.du[:55], atol=1e-3)
    assert np.linalg.norm(soft.dx[-1]) < 0.5 * np.linalg.norm(soft.dx[0])


def test_soft_daqp_form_is_the_soft_qp(design, penalty, rng):
    d = design
    args = (d.dmdc.A_D, d.dmdc.B_D, d.Q, d.R, d.horizon, d.state_set, d.input_set, d.terminal_set, d.terminal.P)
    hard = condensed_qp(*args)
    qp = soften(hard, penalty)
    form = daqp_form(qp)
    assert qp.n_slack == 3 * (d.horizon - 1) + len(d.terminal_set.b) == form.n_slack
    assert np.all(np.linalg.eigvalsh(form.H) > 0)  # DAQP needs a positive definite Hessian
    np.testing.assert_allclose(form.lb[qp.n_inputs :], 0.0)  # slack >= 0 as simple bounds
    dx = rng.normal(size=3)
    z = np.concatenate([rng.normal(scale=500, size=qp.n_inputs), rng.uniform(0, 2, qp.n_slack)])
    V = z / np.concatenate([np.full(qp.n_inputs, form.scale), np.ones(qp.n_slack)])
    f = form.f_0 + form.f_x @ dx
    J = 0.5 * V @ form.H @ V + f @ V
    assert J == pytest.approx(qp.cost(z, dx) - qp.constant(dx), rel=1e-9)
    # the cost is (34a) + the l1 penalty + the small quadratic term
    s_x, s_f = z[qp.n_inputs : qp.n_inputs + 42], z[qp.n_inputs + 42 :]
    l1 = penalty.state * s_x.sum() + penalty.terminal * s_f.sum()
    assert qp.cost(z, dx) - hard.cost(z[: qp.n_inputs], dx) == pytest.approx(l1, rel=1e-5)
    # the rows of the soft QP relax each state bound by half-width * slack: check one at stage 1
    X1 = hard.S_x[:3] @ dx + hard.S_u[:3] @ z[: qp.n_inputs]
    half = 0.5 * (d.state_set.ub - d.state_set.lb)
    rows = qp.C @ z - qp.b(dx)
    first = qp.n_input_rows
    np.testing.assert_allclose(rows[first : first + 3], d.state_set.ub + half * s_x[:3] - X1, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("solver", SOLVERS)
def test_hard_controllers_report_zero_slack(design, solver):
    res = _controller(design, solver).solve(KOOPMAN_DX0)
    assert res.success and res.slack == 0.0


def test_bad_arguments_raise(design, penalty):
    d = design
    base = (d.dmdc.A_D, d.dmdc.B_D, d.Q, d.R, 15, d.state_set, d.input_set)
    with pytest.raises(ValueError, match=r"constraints must be one of \('hard', 'soft'\), got 'medium'"):
        KoopmanMPC(*base, constraints="medium")
    with pytest.raises(ValueError, match="constraints='soft' needs penalty=SoftPenalty"):
        d.controller(solver="daqp", constraints="soft")
    with pytest.raises(ValueError, match="constraints='soft' needs penalty=SoftPenalty"):
        KoopmanMPC(*base, constraints="soft", penalty=(1.0, 1.0))
    with pytest.raises(ValueError, match="penalty is used only with constraints='soft'"):
        d.controller(solver="cvxpy", penalty=penalty)
    soft = d.controller(solver="clarabel", constraints="soft", penalty=penalty)
    with pytest.raises(ValueError, match="needs the hard controller"):
        soft.exact_penalty(np.zeros((1, 3)))
    with pytest.raises(ValueError, match="needs the hard controller"):
        d.controller(solver="daqp", constraints="soft", penalty=penalty).exact_penalty(np.zeros((1, 3)))
    hard = d.controller(solver="clarabel")
    with pytest.raises(ValueError, match=r"states must be a finite \(M, 3\) array"):
        hard.exact_penalty(np.zeros(3))
    with pytest.raises(ValueError, match="infeasible at all 2 states"):
        hard.exact_penalty(np.array([[0.0, 0.0, 15.0], [0.5, -0.05, 1.0]]))
    with pytest.raises(ValueError, match="factor must be a finite number > 1"):
        hard.exact_penalty(KOOPMAN_DX0[None, :], factor=1.0)
    with pytest.raises(ValueError, match="takes a hard QP"):
        soften(soft.qp, penalty)
    with pytest.raises(ValueError, match="penalty must be a drift.control.base.SoftPenalty"):
        soften(hard.qp, 2.0)
    with pytest.raises(ValueError, match="regularization"):
        soften(hard.qp, penalty, regularization=-1.0)
    with pytest.raises(ValueError, match="SoftPenalty.state must be a finite number > 0"):
        SoftPenalty(0.0, 1.0)
