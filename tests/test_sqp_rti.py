"""The real-time iteration of Problem 1 (drift.realtime.rti) and the SQP's caps on its work per step.

Behaviour only, never a timing: the classic RTI (``preparation="shift"``) converges to the SQP's solution
when it is called repeatedly at a fixed state (each call is one more SQP iteration from the shifted plan,
and at a fixed state the shift of a converged plan of the steady state is that plan); the advanced-step
RTI, initialized before the first sample, answers every step with one feedback QP, says which of its
preparations did not converge, and once the loop has settled its input is IPOPT's converged solution at
the measured state and its loop the SQP's; the preparation phase is timed into its own list; a cap on the
SQP's iterations keeps the best iterate and says so in the status; the QP with the terminal slack alone is the
soft QP where the state rows are priced below their weight; the dependable settings' step tolerance (0.1 N)
ends a settled step on a perturbed plant one iteration earlier than the default, at IPOPT's solution.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from conftest import propagated_input_tolerance
from drift.realtime.rti import RTINMPC
from drift.realtime.sqp import CAP_STATUS, SQPNMPC, SQPSettings
from drift.scenarios import NMPC_DX0, PAPER_PERTURBATIONS, dependable_nmpc
from drift.scenarios.dependable import DEPENDABLE_SQP
from drift.simulation import perturbed_plant, simulate


@pytest.fixture(scope="module")
def soft(nmpc_system) -> SQPNMPC:
    return dependable_nmpc("soft", nmpc_system)


def test_rti_converges_to_the_sqp_solution_at_a_fixed_state(soft):
    rti = RTINMPC(soft.reference, DEPENDABLE_SQP, preparation="shift")
    dx = np.array([-0.05, 0.01, -0.1])
    first = rti.solve(dx)
    assert first.status.startswith("rti:initial_sqp")
    for _ in range(30):
        res = rti.solve(dx)
        assert res.success and res.status == "rti:feedback" and res.iterations == 1
    soft.reset()
    ref = soft.solve(dx)
    # the RTI's fixed point (shift, then one full step) is not exactly a KKT point of Problem 1 at dx: the
    # shift moves the tail of the guess each call; it agrees with the SQP's input to the 1e-2 N of
    # tests/test_sqp.py (measured: 2e-3 N)
    assert np.max(np.abs(res.du - ref.du)) <= 1e-2
    assert len(rti.preparation_times) == 31 and all(t > 0 for t in rti.preparation_times)
    rti.reset()
    assert rti.preparation_times == []


def test_rti_closed_loop_is_close_to_the_sqp_and_reports_every_step(soft, nmpc_system, nmpc_terminal):
    rti = RTINMPC(soft.reference, DEPENDABLE_SQP)
    r = simulate(nmpc_system, rti, NMPC_DX0, 100)
    # initialized before the first sample: every step is one feedback QP; the transient's preparations hit
    # the SQP's iteration cap and the steps they prepared say so
    assert rti.initialization_time is not None and rti.initialization_time > 0
    assert all(s.startswith("rti:feedback") for s in r.status)
    assert r.status[0] == f"rti:feedback <- {CAP_STATUS['max_iter']}"
    assert len(rti.preparation_status) == len(rti.preparation_times) == 100
    capped = [s == CAP_STATUS["max_iter"] for s in rti.preparation_status[:-1]]
    assert capped == [s.endswith(CAP_STATUS["max_iter"]) for s in r.status[1:]] and any(capped)
    # a feedback on a QP prepared by a capped SQP is a capped step: counted as such, beside the failures
    assert r.capped.tolist() == [True, *capped] and r.capped_steps == 1 + sum(capped)
    assert r.solver_failures == 0 and r.reference_fallbacks == 0 and not r.terminated
    # settled (steps 70-99; just after the transient the preparing SQP stops at its step tolerance before its
    # quadratic convergence sets in), on the nominal plant the prediction is the plant: the feedback returns the
    # converged solution for the state it measures, against a cold-started IPOPT on Problem 1 there, to well within
    # IPOPT's own tolerance on the scaled inputs (1e-8 kN)
    ref = soft.reference
    for k in range(70, 100, 8):
        ref.reset()
        assert np.max(np.abs(ref.solve(r.dx[k]).du - r.du[k])) <= 1e-6
    # so, settled, the SQP's loop started at the RTI's state of step 60 is the same feedback law: the two answer one
    # state with inputs at most the SQP's step tolerance apart (DEPENDABLE_SQP.step_tol, 0.1 N), and each state, in its
    # own unit, stays within what that makes of it through the linearized loop. Before step 60, the capped
    # preparations (above) make the RTI another controller, whose distance from the SQP's loop no solver tolerance
    # bounds.
    tail = simulate(nmpc_system, soft, r.dx[60], 40)
    assert set(tail.status) == {"sqp:converged"}
    tol = propagated_input_tolerance(nmpc_system, nmpc_terminal, 1e3 * DEPENDABLE_SQP.step_tol, 40)  # kN -> N
    assert np.all(np.abs(tail.dx - r.dx[60:]) <= tol)


def test_stopping_at_a_step_of_0_1_newton_leaves_the_plan_at_ipopts_solution(soft, nmpc_system):
    """DEPENDABLE_SQP stops at a step of 1e-4 kN: on a perturbed plant (mu - 0.05) the settled steps take two
    iterations (the default 1e-5 takes three), and the input is the cold-started IPOPT's at the measured state."""
    plant = perturbed_plant(nmpc_system, **PAPER_PERTURBATIONS["mu-0.05"])
    soft.reset()
    r = simulate(nmpc_system, soft, NMPC_DX0, 120, plant=plant)
    settled = r.iterations[80:]
    assert set(r.status[80:]) == {"sqp:converged"} and np.all(settled == 2)
    tight = SQPNMPC(soft.reference, replace(DEPENDABLE_SQP, step_tol=1e-5))
    assert simulate(nmpc_system, tight, NMPC_DX0, 120, plant=plant).iterations[80:].min() == 3
    ref = soft.reference
    for k in range(80, 120, 10):
        ref.reset()
        # measured: 2e-8 N, as with the default 1e-5
        assert np.max(np.abs(ref.solve(r.dx[k]).du - r.du[k])) <= 1e-6


def test_bad_preparation_raises(soft):
    with pytest.raises(ValueError, match="preparation"):
        RTINMPC(soft.reference, DEPENDABLE_SQP, preparation="predict")


def test_iteration_cap_keeps_the_best_iterate_and_says_so(soft, nmpc_system):
    capped = SQPNMPC(soft.reference, replace(DEPENDABLE_SQP, max_iter=2, cap_policy="best_iterate"))
    res = capped.solve(np.asarray(NMPC_DX0))  # a cold start far outside Omega needs ~45 iterations
    assert res.status in CAP_STATUS.values() and res.success and not res.reference_fallback
    assert res.capped and res.iterations <= 2
    f = soft.reference.prediction_step()
    defects = [
        np.max(np.abs(np.asarray(f(res.dx_pred[k], res.du_pred[k])).ravel() - res.dx_pred[k + 1])) for k in range(15)
    ]
    assert max(defects) <= 1e-9  # the kept plan is the inputs simulated from dx(k): no defects
    assert np.allclose(res.dx_pred[0], NMPC_DX0)
    # the default policy hands the same step to IPOPT, visibly
    ref = SQPNMPC(soft.reference, replace(DEPENDABLE_SQP, max_iter=2, cap_policy="reference"))
    out = ref.solve(np.asarray(NMPC_DX0))
    assert out.reference_fallback and not out.capped and out.status.startswith("sqp:max_iter -> ipopt:")
    # and a converged step is not capped
    soft.reset()
    at_rest = soft.solve(np.zeros(3))
    assert at_rest.status == "sqp:converged" and not at_rest.capped


def test_time_budget_bounds_the_step_and_says_so(soft, nmpc_system):
    """A budget of 0 s stops every step after its first iteration: the same closed loop as max_iter=1, step by
    step, with the time cap's status where the iteration cap stood; a budget no step reaches changes nothing."""
    one = simulate(nmpc_system, SQPNMPC(soft.reference, replace(DEPENDABLE_SQP, max_iter=1)), NMPC_DX0, 40)
    now = simulate(nmpc_system, SQPNMPC(soft.reference, replace(DEPENDABLE_SQP, time_budget=0.0)), NMPC_DX0, 40)
    np.testing.assert_array_equal(now.du_applied, one.du_applied)
    np.testing.assert_array_equal(now.iterations, one.iterations)
    assert set(now.iterations) == {1}
    capped = [k for k, s in enumerate(one.status) if s.startswith("sqp:iteration_cap")]
    assert capped and [k for k, s in enumerate(now.status) if s.startswith("sqp:time_cap")] == capped
    assert np.flatnonzero(one.capped).tolist() == capped and np.flatnonzero(now.capped).tolist() == capped
    assert all(s == t.replace("sqp:iteration_cap", "sqp:time_cap") for s, t in zip(now.status, one.status))
    assert now.step_success.all() and now.reference_fallbacks == 0
    free = simulate(nmpc_system, soft, NMPC_DX0, 40)
    ample = simulate(nmpc_system, SQPNMPC(soft.reference, replace(DEPENDABLE_SQP, time_budget=3600.0)), NMPC_DX0, 40)
    np.testing.assert_array_equal(ample.du_applied, free.du_applied)
    assert ample.status == free.status


def test_capped_steps_survive_the_offset_free_wrapper_and_are_counted(nmpc_system):
    """The offset-free NMPC copies its inner SQP's result (``with_fields``): its capped steps are the steps whose
    status names a cap, and the closed loop counts them."""
    ctrl = dependable_nmpc("offset_free", nmpc_system)
    r = simulate(nmpc_system, ctrl, NMPC_DX0, 30)
    by_status = [any(c in s for c in CAP_STATUS.values()) for s in r.status]
    assert r.capped.tolist() == by_status and r.capped_steps == sum(by_status) > 0
    assert r.step_success.all()  # capped steps are solved steps


def test_hard_qp_first_gives_the_same_steps(soft, nmpc_system):
    plain = SQPNMPC(soft.reference, replace(DEPENDABLE_SQP, hard_qp_first=False))
    a = simulate(nmpc_system, soft, NMPC_DX0, 30)
    b = simulate(nmpc_system, plain, NMPC_DX0, 30)
    # the hard QP's solution is the soft QP's when it is used (exact), up to DAQP's tolerance
    assert np.max(np.abs(a.dx - b.dx)) <= 1e-6


@pytest.mark.parametrize(
    "bad",
    [
        {"cap_policy": "ignore"},
        {"hard_qp_first": 1},
        {"time_budget": -1e-3, "cap_policy": "best_iterate"},
        {"time_budget": float("nan"), "cap_policy": "best_iterate"},
        {"time_budget": True, "cap_policy": "best_iterate"},
        {"time_budget": "1 ms", "cap_policy": "best_iterate"},
        {"time_budget": 0.005},  # the default cap policy hands a capped step to IPOPT: no bound
    ],
)
def test_bad_new_settings_raise(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        SQPSettings(**bad)


def test_terminal_slack_qp_is_the_soft_qp_where_the_state_rows_are_priced_below_their_weight():
    # a random strictly convex condensed QP (n = 6 inputs, 4 state rows, a terminal row the origin violates)
    from drift.control.base import SoftPenalty
    from drift.realtime.dense_qp import DAQP_INF, solve_dense_qp
    from drift.realtime.slack_qp import SlackQP

    rng = np.random.default_rng(7)
    n, ns = 6, 4
    M = rng.normal(size=(n, n))
    H, q = M @ M.T + n * np.eye(n), rng.normal(size=n)
    A = rng.normal(size=(ns + 1, n))
    hi = np.append(np.full(ns, 5.0), -1.0)  # the terminal row needs a_t'dU <= -1
    lo = np.append(np.full(ns, -5.0), -DAQP_INF)
    lbu, ubu = np.full(n, -10.0), np.full(n, 10.0)
    qp = SlackQP(n, np.full(ns, 0.5), True, SoftPenalty(state=100.0, terminal=3.0), 1e-2)
    s_k = np.append(np.zeros(ns), 1.0)
    full = solve_dense_qp(*qp.assemble(H, q, A, lo, hi, lbu, ubu, s_k))
    term = solve_dense_qp(*qp.assemble_terminal(H, q, A, lo, hi, lbu, ubu, s_k[-1]))
    assert full.optimal and term.optimal and qp.boxes_exact(term.lam[n + 1 :])
    dU_f, nu_f, lt_f, s_f = qp.split(full.x, full.lam)
    dU_t, nu_t, lt_t, s_t = qp.split_terminal(term.x, term.lam)
    assert s_t[-1] > 0  # the terminal slack is used: the weight 3 is below the row's price
    assert np.allclose(dU_t, dU_f, atol=1e-8) and np.allclose(s_t, s_f, atol=1e-8)
    assert np.allclose(nu_t, nu_f, atol=1e-6) and abs(lt_t - lt_f) <= 1e-6
    # a state weight below the state rows' price is not exact: the soft QP must answer
    cheap = SlackQP(n, np.full(ns, 0.5), True, SoftPenalty(state=1e-6, terminal=3.0), 1e-2)
    tight_hi, tight_lo = np.append(np.full(ns, 0.01), -1.0), np.append(np.full(ns, -0.01), -DAQP_INF)
    t2 = solve_dense_qp(*cheap.assemble_terminal(H, q, A, tight_lo, tight_hi, lbu, ubu, 1.0))
    assert not (t2.optimal and cheap.boxes_exact(t2.lam[n + 1 :]))
    with pytest.raises(ValueError, match="terminal row"):
        SlackQP(n, np.full(ns, 0.5), False, SoftPenalty(1.0, 1.0), 1e-2).assemble_terminal(H, q, A, lo, hi, lbu, ubu, 0)
