"""The do-mpc peer poses the reference NMPC's Problem 1: same first inputs, same closed loop, failures reported."""

from __future__ import annotations

import numpy as np
import pytest

from drift.bench.peers import DoMPCPeer
from drift.control.nmpc import NMPC
from drift.scenarios import NMPC_DX0 as DX0
from drift.scenarios import paper_nmpc
from drift.simulation import simulate

# Half-widths of the box of test states around the reference (m/s, rad/s, m/s), about 10 % of the
# initial deviation of Section 4.1 in v_y and v_x: close enough that Problem 1 has one local solution
# (at three times these widths one state in twelve has two, which IPOPT reaches from the two different
# initial guesses; see test_closed_loop_matches_the_reference).
NEAR = np.array([0.3, 0.03, 0.3])


@pytest.fixture(scope="module")
def nmpc(nmpc_system, nmpc_terminal) -> NMPC:
    """The paper's NMPC (N = 15, Q, R of (39), alpha = 13433, LQR terminal ingredients)."""
    return paper_nmpc(nmpc_system)


@pytest.fixture(scope="module")
def peer(nmpc) -> DoMPCPeer:
    """The do-mpc peer of the paper's NMPC."""
    return DoMPCPeer.from_nmpc(nmpc)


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
    nmpc = paper_nmpc(nmpc_system, terminal=False, horizon=8)
    peer = DoMPCPeer(nmpc)
    dx = 0.5 * NEAR
    ref, res = nmpc.solve(dx), peer.solve(dx)
    assert ref.success and res.success
    np.testing.assert_allclose(res.du, ref.du, rtol=0, atol=1e-3 * max(float(np.max(np.abs(ref.du))), 1.0))
    assert capfd.readouterr().out == ""  # neither do-mpc nor IPOPT prints


def test_bad_input(nmpc, peer, nmpc_system):
    with pytest.raises(ValueError, match="NMPC"):
        DoMPCPeer(nmpc_system)
    with pytest.raises(ValueError, match="finite 3-vector"):
        peer.solve(np.array([0.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match="finite 3-vector"):
        peer.solve(np.zeros(2))
