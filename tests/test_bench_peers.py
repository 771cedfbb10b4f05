"""The peers pose the reference NMPC's Problem 1: the do-mpc peer (same first inputs, same closed loop, failures
reported) and the CasADi plugins on the NLP in stage order (the same program, the same solution)."""

from __future__ import annotations

import numpy as np
import pytest

from drift.bench.cases import problem_of
from drift.bench.peers import CASADI_PEERS, DoMPCPeer, StageWiseSolver, casadi_peer
from drift.control import nmpc_nlp
from drift.control.nmpc import NMPC
from drift.control.nmpc_nlp import NLP_INPUT_SCALE, NLP_STATE_SCALE, nlp_key, stage_order
from drift.scenarios import NMPC_DX0 as DX0
from drift.scenarios import dependable_nmpc, paper_nmpc
from drift.simulation import simulate

# Half-widths of the box of test states around the reference (m/s, rad/s, m/s), about 10 % of the
# initial deviation of Section 4.1 in v_y and v_x: close enough that Problem 1 has one local solution
# (at three times these widths one state in twelve has two, which IPOPT reaches from the two different
# initial guesses; see test_closed_loop_matches_the_reference).
NEAR = np.array([0.3, 0.03, 0.3])


@pytest.fixture(scope="module")
def nmpc(nmpc_system, nmpc_terminal) -> NMPC:
    """The paper's NMPC (N = 15, Q, R of (39), alpha = 13433, LQR terminal ingredients)."""
    return paper_nmpc(nmpc_system, solver="ipopt")


@pytest.fixture(scope="module")
def peer(nmpc) -> DoMPCPeer:
    """The do-mpc peer of the paper's NMPC."""
    return DoMPCPeer(nmpc)


def test_first_input_matches_the_reference_near_the_reference(nmpc, peer, rng):
    states = rng.uniform(-1.0, 1.0, (12, 3)) * NEAR
    for dx in states:
        nmpc.reset()
        peer.reset()
        ref, res = nmpc.solve(dx), peer.solve(dx)
        assert ref.success and res.success, (dx, ref.status, res.status)
        # Both stop at IPOPT's tol 1e-8 on the same scaled NLP: measured agreement is below 1e-7
        # relative; 1e-3 relative (with a 1 N floor) leaves room for other BLAS/linear-solver builds.
        scale = max(float(np.max(np.abs(ref.du))), 1.0)
        np.testing.assert_allclose(res.du, ref.du, rtol=0, atol=1e-3 * scale)
        np.testing.assert_allclose(res.dx_pred, ref.dx_pred, rtol=0, atol=1e-4)  # m/s, rad/s
        assert res.cost == pytest.approx(ref.cost, rel=1e-6)
        assert res.solver_time is not None and res.solver_time >= 0.0
        assert res.iterations > 0


def test_closed_loop_matches_the_reference(nmpc, peer, nmpc_system):
    ref = simulate(nmpc_system, nmpc, DX0, 60)
    run = simulate(nmpc_system, peer, DX0, 60)
    assert not run.terminated
    # The first two solves from the paper's dx0 fail for both (Problem 1 is infeasible there at
    # alpha = 13433), so both apply the saturated LQR input; every later solve succeeds for both.
    assert list(run.step_success) == list(ref.step_success)
    assert run.fallback == ref.fallback
    assert run.fallback[:2] == ["lqr_saturated", "lqr_saturated"] and all(run.step_success[2:])
    # Identical for the first 20 steps (measured: 1e-11).  Later the two starting points of IPOPT (do-mpc
    # keeps the previous solution, the NMPC shifts it) reach different local solutions at a few steps
    # (measured at step 23: costs 11376 and 11392, 0.14 % apart); the trajectories then part by at most
    # 0.07 m/s, 0.05 rad/s in 60 steps (0.09 m/s in 300), against dx0 = (-1.2, 0.2, -2.0).
    np.testing.assert_allclose(run.dx[:21], ref.dx[:21], rtol=0, atol=1e-6)
    np.testing.assert_array_less(np.max(np.abs(run.dx - ref.dx), axis=0), [0.15, 0.1, 0.15])
    assert np.all(np.isfinite(run.solver_time)) and np.all(run.solver_time <= run.solve_time)


def test_failures_are_reported_with_the_fallback(nmpc, peer):
    peer.reset()
    res = peer.solve(DX0)  # infeasible at the paper's alpha: reported, not raised
    assert not res.success and res.status == "Infeasible_Problem_Detected"
    assert res.fallback == "lqr_saturated" and res.dx_pred is None
    np.testing.assert_allclose(res.du, np.clip(nmpc.K @ DX0, nmpc.input_box.lb, nmpc.input_box.ub))
    ok = peer.solve(0.5 * NEAR)
    assert ok.success
    res = peer.solve(DX0)  # a failure after a success applies the next input of the last plan
    assert not res.success and res.fallback == "shifted_plan"
    np.testing.assert_array_equal(res.du, ok.du_pred[1])
    res = peer.solve(np.array([0.0, 0.9, 0.0]))  # gamma = 0.30 + 0.9 > 1 rad/s, outside Delta X
    assert not res.success and res.status == "initial_state_outside_state_set" and res.fallback == "shifted_plan"
    assert np.all(np.isfinite(res.du))


def test_reset_makes_runs_reproducible(peer):
    peer.reset()
    first = [peer.solve(s * NEAR).du for s in (0.5, 0.4, -0.3)]
    peer.reset()
    again = [peer.solve(s * NEAR).du for s in (0.5, 0.4, -0.3)]
    np.testing.assert_array_equal(np.array(first), np.array(again))


def test_without_terminal_ingredients_and_silent(nmpc_system, capfd):
    nmpc = paper_nmpc(nmpc_system, terminal=False, horizon=8, solver="ipopt")
    peer = DoMPCPeer(nmpc)
    dx = 0.5 * NEAR
    ref, res = nmpc.solve(dx), peer.solve(dx)
    assert ref.success and res.success
    np.testing.assert_allclose(res.du, ref.du, rtol=0, atol=1e-3 * max(float(np.max(np.abs(ref.du))), 1.0))
    assert capfd.readouterr().out == ""  # neither do-mpc nor IPOPT prints


def test_each_peer_states_the_problem_it_poses(nmpc, peer, nmpc_system, soft_nmpc):
    """do-mpc poses the paper's hard problem, the one the SQP of paper_nmpc solves; a CasADi peer its NMPC's."""
    hard = problem_of(peer)
    assert hard == problem_of(nmpc) == problem_of(paper_nmpc(nmpc_system, solver="sqp"))
    assert (hard.name, hard.constraints, hard.alpha, hard.horizon) == ("Problem 1", "hard", 13433.0, 15)
    assert hard.penalty is None
    soft = problem_of(casadi_peer(soft_nmpc, *CASADI_PEERS["casadi_sqp_qrqp"]))
    assert soft == problem_of(soft_nmpc) and soft.constraints == "soft" and not soft.same_as(hard)
    assert soft.penalty == (soft_nmpc.penalty.state, soft_nmpc.penalty.terminal)
    assert problem_of(DoMPCPeer(paper_nmpc(nmpc_system, terminal=False, horizon=8, solver="ipopt"))).label() == (
        "P1 hard no terminal N=8"
    )
    with pytest.raises(ValueError, match="no problem known for a controller of type object"):
        problem_of(object())


def test_bad_input(nmpc, peer, nmpc_system):
    with pytest.raises(ValueError, match="NMPC"):
        DoMPCPeer(nmpc_system)
    with pytest.raises(ValueError, match="finite 3-vector"):
        peer.solve(np.array([0.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match="finite 3-vector"):
        peer.solve(np.zeros(2))


@pytest.fixture(scope="module")
def soft_nmpc(nmpc_system) -> NMPC:
    """The IPOPT NMPC of Problem 1 with soft constraints (the benchmark's reference)."""
    return dependable_nmpc("soft", nmpc_system).reference


@pytest.mark.parametrize("variant", ["soft", "hard", "hard_no_terminal"])
def test_stage_order_reorders_the_same_program(variant, nmpc_system, soft_nmpc, rng):
    hard = paper_nmpc(nmpc_system, solver="ipopt")
    ctrl = {"soft": soft_nmpc, "hard": hard}.get(variant) or paper_nmpc(nmpc_system, terminal=False, solver="ipopt")
    N, nlp = ctrl.N, ctrl._nlp
    oracle = nlp.solver.oracle()
    order = stage_order(N, ctrl.constraints == "soft", ctrl.terminal is not None)
    n_z, n_g = oracle.size1_in(0), oracle.size1_out(1)
    assert sorted(order.variables) == list(range(n_z)) and sorted(order.constraints) == list(range(n_g))
    staged = StageWiseSolver(oracle, order, "sqpmethod", {"qpsol": "qrqp"}, nlp.lbg, nlp.ubg).solver.oracle()
    z, dx0 = rng.normal(size=n_z), rng.normal(size=3) * 0.1
    f_z, g_z = (np.asarray(v).ravel() for v in oracle(z, dx0)[:2])
    f_w, g_w = (np.asarray(v).ravel() for v in staged(z[order.variables], dx0)[:2])
    assert f_w[0] == pytest.approx(f_z[0], rel=1e-12)
    np.testing.assert_allclose(g_w, order.signs * g_z[order.constraints], rtol=1e-12, atol=1e-12)
    # stage by stage, the reordered rows start with the gap-closing rows x(k+1) - f~(x(k), u(k)), in the
    # NLP's scaled units, computed here from the prediction map itself
    f = ctrl.prediction_step()
    X = (z[: 3 * (N + 1)].reshape(N + 1, 3)) * NLP_STATE_SCALE
    U = (z[3 * (N + 1) : 3 * (N + 1) + 2 * N].reshape(N, 2)) * NLP_INPUT_SCALE
    row, per_stage = 0, [3 + 3] + [3 + (6 if variant == "soft" else 0)] * (N - 1)
    for k in range(N):
        gap = (X[k + 1] - np.asarray(f(X[k], U[k])).ravel()) / NLP_STATE_SCALE
        np.testing.assert_allclose(g_w[row : row + 3], gap, rtol=1e-10, atol=1e-10)
        row += per_stage[k]
    assert row + int(ctrl.terminal is not None) == n_g


def test_fatrop_needs_the_stage_order_and_then_finds_ipopts_solution(soft_nmpc):
    peer_def = CASADI_PEERS["fatrop"]
    assert peer_def.layout == "stage_wise"
    with pytest.raises(RuntimeError, match="fatrop"):
        casadi_peer(soft_nmpc, peer_def.plugin, peer_def.options, layout="nmpc")
    ref = soft_nmpc.solve(np.asarray(DX0))
    assert ref.success
    z_opt = soft_nmpc._z.copy()
    peer = casadi_peer(soft_nmpc, *peer_def)
    nlp = peer._nlp
    sol = nlp.solver(x0=z_opt, p=np.asarray(DX0), lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg)
    stats = nlp.solver.stats()
    assert stats["success"] and isinstance(stats["return_status"], str)
    assert float(sol["f"]) == pytest.approx(ref.cost, rel=1e-8)
    # the solution comes back in the NMPC's order: its first input is IPOPT's
    u0 = np.asarray(sol["x"]).ravel()[3 * (soft_nmpc.N + 1) : 3 * (soft_nmpc.N + 1) + 2] * NLP_INPUT_SCALE
    np.testing.assert_allclose(u0, ref.du, atol=1e-3)


def test_casadi_peer_rejects_bad_input(soft_nmpc):
    with pytest.raises(ValueError, match="layout"):
        casadi_peer(soft_nmpc, "fatrop", {}, layout="stagewise")
    with pytest.raises(ValueError, match="NMPC"):
        casadi_peer(object(), "fatrop", {})


def test_casadi_peer_keeps_its_own_solver_and_counts(soft_nmpc, nmpc_system):
    """A CasADi peer shares the NMPC's bounds but not its IPOPT bookkeeping: compiling derivatives never replaces
    the peer's plugin, and the peer's solves do not count toward IpoptSettings.compile_after (an NMPC's first
    solve does, whatever the process holds)."""
    peer = casadi_peer(soft_nmpc, *CASADI_PEERS["casadi_sqp_qrqp"])
    key = nlp_key(soft_nmpc._nlp, soft_nmpc.options)  # the process counts the NLP's solves under its content
    solver, before = peer._nlp.solver, nmpc_nlp._SOLVES[key]
    peer.solve(0.2 * NEAR)
    peer.compile_derivatives()
    assert peer._nlp.solver is solver  # still CasADi's sqpmethod, not an IPOPT built on its NLP
    assert nmpc_nlp._SOLVES[key] == before
    fresh = dependable_nmpc("soft", nmpc_system).reference  # the same NLP; counted until it is compiled
    fresh.solve(0.2 * NEAR)
    assert nmpc_nlp._SOLVES[key] == before + 1
