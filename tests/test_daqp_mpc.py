"""Real-time Koopman-MPC (Problem 3 with DAQP) against cvxpy Problem 2: same optimum, same closed loop, fallbacks.

Tolerances.  DAQP is an active-set solver: once it has the optimal active set
its solution is exact up to round-off and its primal tolerance (1e-6 on unit
rows in kN, i.e. about 1 mN).  The reference, Problem 2 by Clarabel with
TIGHT_TOLERANCES, is an interior-point solution whose cost is optimal to about
1e-12 relative; since the cost is strongly convex with modulus mu =
lambda_min(2 H_QP) (about 2e-5 per N^2), a feasible plan with excess cost dJ
lies within sqrt(2 dJ / mu) of the optimum.  With costs up to ~1e6 that is up
to ~0.1 N on inputs of order 1e4 N, which the tests check as such, next to a
plain bound of 0.5 N (relative 5e-5).
"""

import daqp
import numpy as np
import pytest

from conftest import SEED
from drift.koopman.daqp_mpc import DaqpKoopmanMPC
from drift.koopman.mpc import KoopmanMPC, QPSolve
from drift.koopman.qp import condensed_qp, daqp_form
from drift.scenarios import KOOPMAN_DX0, PAPER_DISTURBANCE, paper_koopman_design
from drift.simulation import simulate
from drift.studies.formulations import TIGHT_TOLERANCES


@pytest.fixture(scope="module")
def design():
    return paper_koopman_design(seed=0)


def _states(design, rng):
    """300 states: 80 in Delta X_D, 140 nearer the reference, 60 close to a face of Delta X_D, 20 outside it."""
    lb, ub = design.state_set.lb, design.state_set.ub
    inside = rng.uniform(lb, ub, (80, 3))
    near = np.vstack(
        [
            rng.uniform([-1.5, -0.2, -2.5], [1.5, 0.2, 2.5], (80, 3)),
            rng.uniform([-4.0, -0.4, -6.0], [4.0, 0.4, 6.0], (60, 3)),
        ]
    )  # where X_f starts to bind
    face = rng.uniform(lb, ub, (60, 3))
    k, upper = rng.integers(0, 3, 60), rng.integers(0, 2, 60).astype(bool)
    face[np.arange(60), k] = 0.98 * np.where(upper, ub[k], lb[k])
    outside = rng.uniform(lb, ub, (20, 3))
    k = rng.integers(0, 3, 20)
    outside[np.arange(20), k] = np.where(rng.integers(0, 2, 20) == 1, ub[k] + 0.1, lb[k] - 0.1)
    return np.vstack([inside, near, face, outside])


def _at_bound(z, box, tol):
    """Whether any point of z (..., n) is within tol of a bound of box."""
    return bool(np.any(np.isclose(z, box.lb, atol=tol) | np.isclose(z, box.ub, atol=tol)))


def _edge_states(design, ctl, rng, n=40):
    """n states just inside the feasible set of (35), by bisection along rays from the reference to Delta X_D."""
    out = []
    for far in rng.uniform(design.state_set.lb, design.state_set.ub, (n, 3)):
        lo, hi = 0.0, 1.0
        for _ in range(12):
            mid = 0.5 * (lo + hi)
            ctl.reset()
            lo, hi = (mid, hi) if ctl.solve(mid * far).success else (lo, mid)
        out.append(0.999 * lo * far)
    return np.array(out)


@pytest.mark.parametrize("terminal", [True, False])
def test_same_optimum_as_problem2_on_many_states(design, terminal):
    d = design
    p2 = d.controller(terminal=terminal, solver="cvxpy", clarabel=TIGHT_TOLERANCES)
    fast = d.controller(terminal=terminal, solver="daqp")
    assert isinstance(fast, DaqpKoopmanMPC)
    qp = fast.qp
    mu = np.linalg.eigvalsh(2.0 * qp.H)[0]  # strong convexity modulus of (34a) in U (per N^2)
    n = {
        "feasible": 0,
        "infeasible_qp": 0,
        "certified": 0,
        "outside": 0,
        "input_active": 0,
        "state_active": 0,
        "terminal_active": 0,
    }
    rng = np.random.default_rng(SEED)
    for dx in np.vstack([_states(d, rng), _edge_states(d, fast, rng)]):
        p2.reset()
        fast.reset()
        a, b = p2.solve(dx), fast.solve(dx)
        assert a.success == b.success, (dx, a.status, b.status)
        if not d.state_set.contains(dx):
            n["outside"] += 1
            assert b.status == "infeasible_initial_state" and b.fallback == "saturated_feedback"
            assert not b.reference_fallback
            continue
        if not a.success:  # the QP itself is infeasible: DAQP says so and proves it, or the reference confirms it
            n["infeasible_qp"] += 1
            if b.status == "daqp:infeasible_certified":
                n["certified"] += 1
                assert not b.reference_fallback and fast.last_certificate.infeasible
                assert fast.last_certificate.margin > 1e-6
            else:
                assert b.reference_fallback and b.status.startswith("daqp:infeasible -> clarabel:")
            assert b.fallback == "saturated_feedback"
            continue
        n["feasible"] += 1
        assert b.status == "optimal" and not b.reference_fallback and b.solver_time is not None
        U2, U = a.du_pred.reshape(-1), b.du_pred.reshape(-1)
        J2 = qp.cost(U2, dx)
        assert b.cost == pytest.approx(qp.cost(U, dx), rel=1e-11)  # the reported cost is (34a) of the plan
        assert b.cost <= J2 + 1e-10 * abs(J2)  # the active-set solution is at least as good as the reference
        gap = max(J2 - b.cost, 0.0)
        assert np.linalg.norm(U - U2) <= np.sqrt(2.0 * gap / mu) + 1e-2  # strong convexity (see module text)
        assert np.max(np.abs(U - U2)) <= 0.5
        np.testing.assert_allclose(b.du, U[:2])
        np.testing.assert_allclose(
            b.dx_pred, fast.reference.predict(dx, b.du_pred), atol=1e-9
        )  # cheap prediction = rollout
        np.testing.assert_allclose(b.dx_pred, a.dx_pred, atol=1e-5)
        # the plan satisfies (33d)-(33f) to DAQP's tolerance
        assert np.all(d.input_set.contains(b.du_pred, tol=1e-3))
        assert np.all(d.state_set.contains(b.dx_pred[:-1], tol=1e-6))
        n["input_active"] += _at_bound(b.du_pred, d.input_set, 1e-3)
        n["state_active"] += _at_bound(b.dx_pred[1:-1], d.state_set, 1e-6)
        if terminal:
            assert d.terminal_set.contains(b.dx_pred[-1], tol=1e-6)
            n["terminal_active"] += bool(np.max(d.terminal_set.H @ b.dx_pred[-1] - d.terminal_set.b) > -1e-6)
    # the sample reaches every kind of active constraint (counts are about twice these bounds)
    assert n["outside"] == 20
    if terminal:
        assert n["feasible"] >= 60 and n["infeasible_qp"] >= 100
        assert n["certified"] >= 0.9 * n["infeasible_qp"]  # the proof is found for nearly every infeasible QP
        assert n["terminal_active"] >= 20 and n["input_active"] >= 25
    else:
        assert n["feasible"] >= 200 and n["state_active"] >= 7 and n["input_active"] >= 90


def test_closed_loop_matches_problem2(design):
    d = design
    ref = simulate(d.system, d.controller(solver="cvxpy", clarabel=TIGHT_TOLERANCES), KOOPMAN_DX0, 300)
    run = simulate(d.system, d.controller(solver="daqp"), KOOPMAN_DX0, 300)
    assert not run.terminated and run.solver_failures == 0 and run.reference_fallbacks == 0
    assert np.linalg.norm(run.dx[-1]) < 0.5 * np.linalg.norm(run.dx[0])  # on its way to the reference
    # 300 steps of a stable loop: the per-step input differences (< 1e-3 N here) do not grow
    assert np.max(np.abs(run.du - ref.du)) <= 1e-2
    assert np.max(np.abs(run.dx - ref.dx)) <= 1e-6
    assert run.max_constraint_violation() <= 1e-6
    assert np.all(run.solver_time > 0) and np.all(run.solver_time <= run.solve_time)


@pytest.mark.parametrize("terminal", [True, False])
def test_warm_and_cold_start_agree(design, terminal):
    warm = simulate(design.system, design.controller(terminal, solver="daqp"), KOOPMAN_DX0, 300)
    cold = simulate(design.system, design.controller(terminal, solver="daqp", warm_start=False), KOOPMAN_DX0, 300)
    np.testing.assert_allclose(warm.du, cold.du, atol=1e-6)  # the same active set from any start: round-off only
    assert warm.iterations.sum() <= cold.iterations.sum()  # the warm start does not cost iterations


def test_reset_forgets_the_warm_start(design):
    ctl = design.controller(solver="daqp")
    first = ctl.solve(KOOPMAN_DX0)
    again = ctl.solve(KOOPMAN_DX0)  # from the optimal active set: one iteration checks it
    ctl.reset()
    after_reset = ctl.solve(KOOPMAN_DX0)
    assert again.iterations == 1 and after_reset.iterations == first.iterations > 1
    np.testing.assert_allclose(after_reset.du_pred, first.du_pred, atol=1e-9)


def test_daqp_failure_falls_back_to_the_reference_path(design):
    d = design
    good = simulate(d.system, d.controller(solver="daqp"), KOOPMAN_DX0, 300)
    ctl = d.controller(solver="daqp", warm_start=False, daqp_settings={"iter_limit": 1})
    assert ctl.daqp_settings["iter_limit"] == 1
    run = simulate(d.system, ctl, KOOPMAN_DX0, 300)
    assert run.solver_failures == 0 and run.reference_fallbacks == 300  # every step needs more than one iteration
    assert set(run.status) == {"daqp:iteration_limit -> clarabel:Solved"}
    assert np.max(np.abs(run.du - good.du)) <= 0.05  # Clarabel at its default tolerance (see test_koopman_mpc.py)
    assert np.all(run.solver_time < run.solve_time)  # Clarabel's own time, inside the wall time of the step


def test_certified_infeasible_steps_apply_the_fallback_the_reference_would(design):
    """Disturbance (47): the steps where Problem 3 is infeasible, proved by the certificate or confirmed by Clarabel."""
    d = design
    dist = PAPER_DISTURBANCE.function(0, 300)
    proved = d.controller(solver="daqp")
    run = simulate(d.system, proved, KOOPMAN_DX0, 300, disturbance=dist)
    confirmed = simulate(
        d.system, d.controller(solver="daqp", certify_infeasibility=False), KOOPMAN_DX0, 300, disturbance=dist
    )
    failed = np.flatnonzero(~run.step_success)
    assert len(failed) >= 3 and np.array_equal(failed, np.flatnonzero(~confirmed.step_success))
    assert {run.status[k] for k in failed} == {"daqp:infeasible_certified"} and run.reference_fallbacks == 0
    assert {confirmed.status[k] for k in failed} == {"daqp:infeasible -> clarabel:PrimalInfeasible"}
    assert [run.fallback[k] for k in failed] == [confirmed.fallback[k] for k in failed]
    np.testing.assert_array_equal(run.du_applied, confirmed.du_applied)  # the same loop, without Clarabel


def test_non_finite_daqp_output_is_never_applied(design, monkeypatch):
    class NaNModel(daqp.Model):
        def solve(self):
            x, fval, flag, info = super().solve()
            return np.full_like(x, np.nan), fval, flag, info

    monkeypatch.setattr(daqp, "Model", NaNModel)  # the Model of every DaqpWorkspace made from now on
    ctl = design.controller(solver="daqp")
    res = ctl.solve(KOOPMAN_DX0)
    assert res.success and res.reference_fallback
    assert res.status == "daqp:non_finite_solution -> clarabel:Solved"
    assert np.all(np.isfinite(res.du)) and np.all(np.isfinite(res.dx_pred))


def test_reference_failure_uses_the_documented_fallback(design, monkeypatch):
    ctl = design.controller(solver="daqp", daqp_settings={"iter_limit": 1})
    ok = ctl.solve(KOOPMAN_DX0)  # iteration limit -> Clarabel succeeds, and its plan is stored
    assert ok.success and ok.reference_fallback
    monkeypatch.setattr(
        ctl.reference, "solve_condensed", lambda dx: QPSolve(False, "PrimalInfeasible", 3, None, float("inf"), None)
    )
    res = ctl.solve(KOOPMAN_DX0)
    assert not res.success and res.reference_fallback and res.fallback == "previous_plan"
    assert res.status == "daqp:iteration_limit -> clarabel:PrimalInfeasible"
    np.testing.assert_allclose(res.du, ok.du_pred[1])
    ctl.reset()
    res = ctl.solve(KOOPMAN_DX0)
    assert res.fallback == "saturated_feedback"
    K_dx = design.terminal.K @ KOOPMAN_DX0
    np.testing.assert_allclose(res.du, np.clip(K_dx, design.input_set.lb, design.input_set.ub))


def test_infeasible_initial_state_uses_documented_fallback(design):
    ctl = design.controller(solver="daqp")
    bad = np.array([0.0, 0.0, 15.0])  # dv_x = 15 m/s > 10 m/s allowed by (44b)
    res = ctl.solve(bad)
    assert not res.success and res.status == "infeasible_initial_state" and res.fallback == "saturated_feedback"
    np.testing.assert_allclose(res.du, np.clip(design.terminal.K @ bad, design.input_set.lb, design.input_set.ub))
    ok = ctl.solve([-0.5, 0.1, -1.0])  # a list is accepted
    res = ctl.solve(bad)
    assert ok.success and res.fallback == "previous_plan"
    np.testing.assert_allclose(res.du, ok.du_pred[1])


def test_daqp_form_is_problem3(design):
    d = design
    for terminal in (True, False):
        qp = condensed_qp(
            d.dmdc.A_D,
            d.dmdc.B_D,
            d.Q,
            d.R,
            d.horizon,
            d.state_set,
            d.input_set,
            d.terminal_set if terminal else None,
            d.terminal.P if terminal else None,
        )
        form = daqp_form(qp)
        s = form.scale
        np.testing.assert_allclose(form.lb * s, np.tile(d.input_set.lb, d.horizon))
        np.testing.assert_allclose(form.ub * s, np.tile(d.input_set.ub, d.horizon))
        np.testing.assert_allclose(np.linalg.norm(form.A, axis=1), 1.0)
        n_general = len(qp.b_0) - 2 * 2 * d.horizon  # (33e) and (33f): all rows but the input box
        n_two_sided = int(np.sum(form.upper_0 < 1e29))
        assert n_two_sided >= 3 * (d.horizon - 1)  # both sides of each state bound in one row (+ opposite rows of X_f)
        assert form.A.shape == (n_general - n_two_sided, 2 * d.horizon)
        rng = np.random.default_rng(SEED)
        dx, U = rng.normal(size=3), rng.normal(scale=500, size=2 * d.horizon)
        V = U / s
        # same cost and the same constraints C U >= b(dx) as (35)
        J = 0.5 * V @ form.H @ V + (form.f_x @ dx) @ V
        assert J == pytest.approx(qp.cost(U, dx) - dx @ qp.cost_x @ dx, rel=1e-9)
        AV, lo, up = form.A @ V, form.lower_0 + form.lower_x @ dx, form.upper_0 + form.upper_x @ dx
        slack = np.concatenate([AV - lo, (up - AV)[form.upper_0 < 1e29], V - form.lb, form.ub - V])
        norms = np.linalg.norm(s * qp.C, axis=1)
        np.testing.assert_allclose(np.sort(slack), np.sort((s * qp.C @ V - qp.b(dx)) / norms), rtol=1e-9, atol=1e-9)
    with pytest.raises(ValueError, match="scale"):
        daqp_form(qp, scale=0.0)


def test_bad_arguments_raise(design):
    d = design
    ctl = d.controller(solver="daqp")
    with pytest.raises(ValueError, match="3 entries"):
        ctl.solve(np.zeros(4))
    with pytest.raises(ValueError, match="finite"):
        ctl.solve(np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="bogus"):
        d.controller(solver="daqp", daqp_settings={"bogus": 1})
    with pytest.raises(ValueError, match="warm_start"):
        d.controller(solver="daqp", warm_start="yes")
    with pytest.raises(ValueError, match="certify_infeasibility"):
        d.controller(solver="daqp", certify_infeasibility=1)
    with pytest.raises(ValueError, match="reference must be a KoopmanMPC"):
        DaqpKoopmanMPC(d.controller(solver="daqp"))
    with pytest.raises(ValueError, match="A_D must have shape"):
        KoopmanMPC(np.eye(2), d.dmdc.B_D, d.Q, d.R, 15, d.state_set, d.input_set, solver="clarabel")
    with pytest.raises(ValueError, match="horizon"):
        KoopmanMPC(d.dmdc.A_D, d.dmdc.B_D, d.Q, d.R, 0, d.state_set, d.input_set, solver="clarabel")


def test_lazy_fields_are_those_of_the_solution(design):
    """dx_pred, du_pred and cost, read after later steps, are the prediction (26) and cost (34a) of each plan."""
    ctl = design.controller(solver="daqp")
    states = simulate(design.system, design.controller(solver="daqp"), KOOPMAN_DX0, 40).dx
    results = [ctl.solve(dx) for dx in states]  # nothing read until every step is solved
    assert all(r.success and not r.reference_fallback for r in results)
    for dx, r in zip(states, results):
        np.testing.assert_array_equal(r.du, r.du_pred[0])
        # round-off of one product against another order of summation: inputs of ~1e4 N, states of ~1 m/s
        np.testing.assert_allclose(r.dx_pred, ctl.reference.predict(dx, r.du_pred), rtol=1e-9, atol=1e-9)
        assert r.cost == pytest.approx(ctl.qp.cost(r.du_pred.ravel(), dx), rel=1e-7)  # DAQP's fval (1e-6 kN)


def test_result_copies_are_complete_control_results(design):
    import copy
    import dataclasses
    import pickle

    from drift.control.base import ControlResult

    res = design.controller(solver="daqp").solve(KOOPMAN_DX0)
    for other in (pickle.loads(pickle.dumps(res)), copy.copy(res), dataclasses.replace(res, status="x")):
        assert isinstance(other, ControlResult)
        for f in dataclasses.fields(ControlResult):
            if f.name != "status" or other.status != "x":
                np.testing.assert_array_equal(getattr(other, f.name), getattr(res, f.name))


def test_bounds_read_in_place_as_if_passed(design):
    """DAQP reads the bounds from the buffers given at setup; passing them every step changes nothing."""
    lean = design.controller(solver="daqp")
    assert lean._reads_buffers  # daqp's Model keeps the contiguous arrays it was set up with
    passed = design.controller(solver="daqp")
    passed._reads_buffers = False
    a = simulate(design.system, lean, KOOPMAN_DX0, 100)
    b = simulate(design.system, passed, KOOPMAN_DX0, 100)
    np.testing.assert_array_equal(a.du, b.du)


def test_with_fields_keeps_the_plan_pending_and_equal(design):
    """ControlResult.with_fields replaces fields without computing the pending plan; read later, it is the same."""
    import dataclasses

    ctl = design.controller(solver="daqp")
    res = ctl.solve(KOOPMAN_DX0)
    noted = res.with_fields(status="optimal; noted", solve_time=1.5)
    assert "_solution" in noted.__dict__ and "_solution" in res.__dict__  # neither has computed its plan yet
    assert (noted.status, noted.solve_time) == ("optimal; noted", 1.5)
    assert (res.status, res.solve_time) != (noted.status, noted.solve_time)  # the original is unchanged
    for f in dataclasses.fields(res):
        if f.name not in ("status", "solve_time"):
            np.testing.assert_array_equal(getattr(noted, f.name), getattr(res, f.name))
    # a pending field that is replaced stays replaced when the others are computed
    other = ctl.solve(KOOPMAN_DX0).with_fields(cost=-1.0)
    assert other.cost == -1.0 and other.dx_pred is not None and other.cost == -1.0
    with pytest.raises(TypeError, match="not fields of ControlResult"):
        res.with_fields(stat="x")


def test_a_reset_controller_repeats_its_work_step_by_step(design):
    """Disturbance (47), twice with one controller: reset() forgets the warm starts of Problem 3 and of the
    certificate's phase-1 QP, so the second loop repeats the first one's statuses and iteration counts, the
    certified-infeasible steps included (the benchmark times repeated loops as one computation)."""
    ctl = design.controller(solver="daqp")
    dist = PAPER_DISTURBANCE.function(0, 300)
    first, second = (simulate(design.system, ctl, KOOPMAN_DX0, 300, disturbance=dist) for _ in range(2))
    certified = [k for k, s in enumerate(first.status) if s == "daqp:infeasible_certified"]
    assert len(certified) >= 3
    assert second.status == first.status
    np.testing.assert_array_equal(second.iterations, first.iterations)
    np.testing.assert_array_equal(second.du_applied, first.du_applied)
