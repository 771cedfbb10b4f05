"""Problem 1 with soft state and terminal constraints (exact l1 penalty) and with a steady-state target.

Checks, for the IPOPT reference (drift.control.nmpc) and the SQP path (drift.realtime.sqp):

* exactness: with weights calibrated by NMPC.exact_penalty, the soft problem returns the hard solution
  wherever the hard problem is feasible with multipliers below the weights, and a weight below the
  multiplier does not (so the conversion of the multipliers to relative units is checked from both sides),
  for the terminal constraint (18f) and for the rows of the state box (18e);
* where the hard problem is infeasible (the paper's initial state, N = 15), the soft one is solved with a
  visible slack;
* a Target moves the steady state: the closed loop on the disturbed model converges to it, and Target()
  is the paper's problem to the last bit;
* bad arguments raise errors that name the value.

Tolerances: IPOPT stops at tol = 1e-8 (relative) and the hard and soft NLPs have different variables, so
their solutions agree to about 1e-5 N on inputs of ~1e4 N (measured 1e-5); INPUT_TOL = 1e-3 N leaves a
margin of 100 and is 1e-7 of the inputs.  The SQP stops at step_tol = 1e-5 kN with quadratic
convergence; it matches IPOPT to the same INPUT_TOL.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.optimize import fsolve

from drift.control.base import SLACK_TOL, SoftPenalty, Target
from drift.control.nmpc import NMPC
from drift.realtime.sqp import SQPNMPC, SQPSettings
from drift.scenarios import NMPC_DX0 as DX0
from drift.scenarios import PAPER_ALPHA
from drift.scenarios import PAPER_Q as Q
from drift.scenarios import PAPER_R as R
from drift.vehicle.constraints import Box
from drift.vehicle.transformed import TransformedSystem

INPUT_TOL = 1e-3  # N, see the module docstring
TINY = 1e-12  # floor of the raw multipliers (no weight floor)
RAW = 1.0 + 1e-9  # factor of the raw multipliers (exact_penalty needs a factor > 1)


def _nmpc(system, terminal, N=15, **kw) -> NMPC:
    return NMPC(system, Q, R, N, terminal=terminal, alpha=PAPER_ALPHA, **kw)


def _around(seed: int, n: int, low: float, high: float) -> np.ndarray:
    """n states c * DX0, c uniform in [low, high], each component perturbed by up to 5 % (seeded)."""
    rng = np.random.default_rng(seed)
    return DX0 * rng.uniform(low, high, (n, 1)) * rng.uniform(0.95, 1.05, (n, 3))


def _multipliers(hard: NMPC, dx: np.ndarray) -> SoftPenalty:
    """The hard problem's largest multipliers at dx, in relative units (no safety factor, no floor)."""
    return hard.exact_penalty(np.atleast_2d(dx), factor=RAW, floor=TINY)


@pytest.fixture(scope="module")
def hard(nmpc_system, nmpc_terminal) -> NMPC:
    return _nmpc(nmpc_system, nmpc_terminal)


@pytest.fixture(scope="module")
def penalty(hard) -> SoftPenalty:
    """Weights calibrated near the border of the feasible set of the paper's NMPC (N = 15)."""
    return hard.exact_penalty(np.vstack([_around(1, 8, 0.85, 0.97), _around(2, 4, 0.1, 0.5)]))


@pytest.fixture(scope="module")
def soft(nmpc_system, nmpc_terminal, penalty) -> NMPC:
    return _nmpc(nmpc_system, nmpc_terminal, constraints="soft", penalty=penalty)


def _agree(a, b) -> bool:
    return a.success and b.success and bool(np.max(np.abs(a.du - b.du)) <= INPUT_TOL)


def test_calibrated_penalty_is_exact_where_the_hard_problem_is_feasible(hard, soft, penalty):
    assert penalty.terminal > 1e3  # the calibration saw an active (18f) (multipliers of ~1e3-1e4)
    states = _around(4, 10, 0.6, 0.96)  # other states than the calibration's, some with (18f) active
    fast_hard, fast_soft = SQPNMPC(hard), SQPNMPC(soft)
    checked = active = 0
    for dx in states:
        for c in (hard, soft, fast_hard, fast_soft):
            c.reset()
        a = hard.solve(dx)
        if not a.success:
            continue
        lam = _multipliers(hard, dx)
        if not (lam.state < penalty.state and lam.terminal < penalty.terminal):
            continue  # outside the theorem's condition (weights above the multipliers)
        checked += 1
        active += lam.terminal > 1.0
        b, c, d = soft.solve(dx), fast_hard.solve(dx), fast_soft.solve(dx)
        assert _agree(a, b) and b.slack <= SLACK_TOL and a.slack == 0.0
        assert _agree(b, d) and d.slack <= SLACK_TOL and c.slack == 0.0
        assert not d.reference_fallback or c.reference_fallback  # the soft SQP is no weaker than the hard one
    assert checked >= 8 and active >= 2  # (18f) active at some of them, not only inactive constraints


def test_weights_below_the_multipliers_are_not_exact(nmpc_system, nmpc_terminal):
    """N = 20 from the paper's initial state: feasible, (18f) active; the weight decides exactness."""
    hard20 = _nmpc(nmpc_system, nmpc_terminal, N=20)
    a = hard20.solve(DX0)
    assert a.success
    lam = _multipliers(hard20, DX0).terminal
    assert lam > 100.0  # measured ~3e3 (per unit of V / alpha)
    for scale, exact in ((2.0, True), (0.5, False)):
        soft20 = _nmpc(nmpc_system, nmpc_terminal, N=20, constraints="soft", penalty=SoftPenalty(1.0, scale * lam))
        for ctrl in (soft20, SQPNMPC(soft20)):
            b = ctrl.solve(DX0)
            assert b.success and not b.reference_fallback
            if exact:
                assert _agree(a, b) and b.slack <= SLACK_TOL
            else:
                assert b.slack > 1e-3 and np.max(np.abs(a.du - b.du)) > 1.0


class _TightBox(TransformedSystem):
    """The paper's system with the lower bound of dgamma raised to -0.07 rad/s, so that (18e) is active."""

    @property
    def state_set(self) -> Box:
        box = super().state_set
        lb = box.lb
        lb[1] = -0.07
        return Box(lb, box.ub, box.names)


def test_state_box_rows_are_exact_and_priced_in_relative_units(nmpc_system, nmpc_terminal):
    tight = _TightBox(**{f.name: getattr(nmpc_system, f.name) for f in dataclasses.fields(nmpc_system) if f.init})
    dx = 0.5 * DX0  # the plan's dgamma falls to -0.08 rad/s
    hard = _nmpc(tight, nmpc_terminal)
    a = hard.solve(dx)
    assert a.success and np.min(a.dx_pred[1:-1, 1]) == pytest.approx(-0.07, abs=1e-7)  # active
    lam = _multipliers(hard, dx).state
    assert lam > 100.0  # measured ~3e3 per unit of the half-width (0.70 rad/s)
    fast_hard = SQPNMPC(hard)
    assert _agree(a, fast_hard.solve(dx))
    for scale, exact in ((2.0, True), (0.5, False)):
        soft = _nmpc(tight, nmpc_terminal, constraints="soft", penalty=SoftPenalty(scale * lam, 1.0))
        ipopt, sqp = soft.solve(dx), SQPNMPC(soft).solve(dx)
        assert ipopt.success and sqp.success and not sqp.reference_fallback
        assert _agree(ipopt, sqp)
        if exact:
            assert _agree(a, ipopt) and ipopt.slack <= SLACK_TOL
        else:
            assert ipopt.slack > 1e-3 and np.max(np.abs(a.du - ipopt.du)) > 1.0
            assert sqp.slack == pytest.approx(ipopt.slack, abs=1e-6)


def test_infeasible_hard_problem_is_solved_with_a_visible_slack(hard, soft, penalty):
    hard.reset()
    soft.reset()
    a = hard.solve(DX0)
    assert not a.success and a.status == "Infeasible_Problem_Detected" and a.slack == 0.0
    b = soft.solve(DX0)
    assert b.success and b.slack > SLACK_TOL and b.fallback == ""
    # the slack is the one the returned plan needs, here of (18f): V(dx_N) / alpha - 1
    V = soft.terminal.V(b.dx_pred[-1])
    assert b.slack == pytest.approx(V / PAPER_ALPHA - 1.0, rel=1e-9)
    assert b.cost >= penalty.terminal * b.slack  # the penalty is part of the cost
    c = SQPNMPC(soft).solve(DX0)
    assert c.success and not c.reference_fallback and c.status == "sqp:converged"
    assert _agree(b, c) and c.slack == pytest.approx(b.slack, abs=1e-7)
    assert c.cost == pytest.approx(b.cost, rel=1e-7)


def test_soft_problem_solves_a_measured_state_outside_the_state_set(hard, soft):
    outside = np.array([0.0, -1.35, 0.0])  # gamma = 0.30 - 1.35 < -1 rad/s
    hard.reset()
    assert hard.solve(outside).status == "initial_state_outside_state_set"
    soft.reset()
    res = soft.solve(outside)
    assert res.success and res.slack > SLACK_TOL
    np.testing.assert_allclose(res.dx_pred[0], outside, rtol=0, atol=1e-12)  # (18c) holds to IPOPT rounding


def _steady_state(step, du_s, d) -> np.ndarray:
    """dx_s with step(dx_s, du_s) + d = dx_s, by scipy's fsolve (independent of the NMPC and its solvers)."""
    dx_s = fsolve(lambda x: step(x, du_s) + d - x, np.zeros(3))
    assert np.max(np.abs(step(dx_s, du_s) + d - dx_s)) < 1e-10
    return dx_s


DU_S, D = np.array([100.0, -50.0]), np.array([0.005, -0.001, 0.002])  # N; m/s, rad/s, m/s per step


def test_steady_state_of_the_prediction_model_is_a_fixed_point(nmpc_system, nmpc_terminal):
    ref = _nmpc(nmpc_system, nmpc_terminal)
    f = ref.prediction_step()
    dx_s = _steady_state(lambda x, u: np.asarray(f(x, u)).ravel(), DU_S, D)
    target = Target(dx_s, DU_S, D)
    for ctrl in (ref, SQPNMPC(ref)):
        ctrl.reset()
        at = ctrl.solve(dx_s, target)  # zero cost: the plan stays at (dx_s, du_s)
        assert at.success and at.cost < 1e-10 and not at.reference_fallback
        np.testing.assert_allclose(at.du_pred, np.tile(DU_S, (ref.N, 1)), atol=1e-5)
        np.testing.assert_allclose(at.dx_pred, np.tile(dx_s, (ref.N + 1, 1)), atol=1e-9)
        # without the target the same state is regulated towards the reference: another input
        ctrl.reset()
        assert np.max(np.abs(ctrl.solve(dx_s).du - DU_S)) > 100.0


def test_target_closed_loop_converges_to_the_steady_state_of_the_disturbed_model(nmpc_system, nmpc_terminal):
    # The plant is the system's own step (the "clip" reading of (4c)) plus d; the NMPC predicts with the
    # smoothed clip, 2e-6 m/s away at dx_s: the loop converges to dx_s up to that mismatch.
    dx_s = _steady_state(nmpc_system.step, DU_S, D)
    assert np.linalg.norm(dx_s) > 0.5  # far from the reference: regulating to 0 would not pass
    target = Target(dx_s, DU_S, D)
    for ctrl in (_nmpc(nmpc_system, nmpc_terminal), SQPNMPC(_nmpc(nmpc_system, nmpc_terminal))):
        x = dx_s + 0.1 * DX0
        e0 = np.abs(x - dx_s)
        for _ in range(300):
            res = ctrl.solve(x, target)
            assert res.success
            x = nmpc_system.step(x, res.du) + D  # the disturbed model as the plant
        # the slowest closed-loop mode (v_x) decays by ~0.99 per step: 300 steps leave ~5 % of the error
        assert np.all(np.abs(x - dx_s) <= 0.1 * e0 + 1e-6)
        assert np.linalg.norm(x - dx_s) < 0.02 * np.linalg.norm(dx_s)


# the first input at 0.5 DX0 before soft constraints and targets existed (same machine; IPOPT and the SQP
# converge to far better than 1e-6 N, so a change of the problem shows, a change of BLAS rounding does not)
PINNED_IPOPT = np.array([-6166.961556523282, 1435.0330356633235])
PINNED_SQP = np.array([-6166.961557191305, 1435.0330369898286])


def test_zero_target_is_the_papers_problem(hard):
    fast = SQPNMPC(hard)
    for ctrl, pinned in ((hard, PINNED_IPOPT), (fast, PINNED_SQP)):
        ctrl.reset()
        a = ctrl.solve(0.5 * DX0)
        ctrl.reset()
        b = ctrl.solve(0.5 * DX0, Target())
        np.testing.assert_array_equal(a.du_pred, b.du_pred)
        assert a.iterations == b.iterations and a.slack == b.slack == 0.0
        np.testing.assert_allclose(a.du, pinned, atol=1e-6)
        # warm-started: the next solve from the shifted plan is the same too
        c = ctrl.solve(0.4 * DX0)
        ctrl.reset()
        ctrl.solve(0.5 * DX0, Target())
        np.testing.assert_array_equal(c.du_pred, ctrl.solve(0.4 * DX0, Target()).du_pred)


def test_target_moves_the_fallback_input(nmpc_system, nmpc_terminal):
    ctrl = _nmpc(nmpc_system, nmpc_terminal)
    t = Target(np.array([0.1, 0.0, -0.2]), np.array([50.0, -20.0]), np.zeros(3))
    du, name = ctrl.fallback_input(DX0, None, 0, t)
    assert name == "lqr_saturated"
    np.testing.assert_allclose(du, ctrl.saturate(nmpc_terminal.K @ (DX0 - t.dx) + t.du))
    np.testing.assert_array_equal(ctrl.fallback_input(DX0, None, 0)[0], ctrl.saturate(nmpc_terminal.K @ DX0))


def test_bad_input(nmpc_system, nmpc_terminal, hard, soft):
    with pytest.raises(ValueError, match=r"constraints must be one of \('hard', 'soft'\), got 'medium'"):
        _nmpc(nmpc_system, nmpc_terminal, constraints="medium")
    with pytest.raises(ValueError, match="constraints='soft' needs penalty=SoftPenalty.*exact_penalty"):
        _nmpc(nmpc_system, nmpc_terminal, constraints="soft")
    with pytest.raises(ValueError, match="needs penalty=SoftPenalty.*got"):
        _nmpc(nmpc_system, nmpc_terminal, constraints="soft", penalty=(1.0, 1.0))
    with pytest.raises(ValueError, match="only used with constraints='soft'"):
        _nmpc(nmpc_system, nmpc_terminal, penalty=SoftPenalty(1.0, 1.0))
    with pytest.raises(ValueError, match="exact_penalty needs the hard problem.*constraints='soft'"):
        soft.exact_penalty([0.1 * DX0])
    with pytest.raises(ValueError, match="feasible at none of the 1 states.*Infeasible_Problem_Detected"):
        hard.exact_penalty([DX0])
    with pytest.raises(ValueError, match="feasible at none of the 1 states.*initial_state_outside_state_set"):
        hard.exact_penalty([[0.0, 0.9, 0.0]])
    for bad in (np.zeros((0, 3)), DX0, [[0.0, np.nan, 0.0]]):
        with pytest.raises(ValueError, match=r"states must be a finite \(M, 3\) array"):
            hard.exact_penalty(bad)
    with pytest.raises(ValueError, match="factor must be a finite number > 1, got 1.0"):
        hard.exact_penalty([0.1 * DX0], factor=1.0)
    with pytest.raises(ValueError, match="target must be a drift.control.base.Target or None, got ndarray"):
        hard.solve(0.1 * DX0, np.zeros(8))
    with pytest.raises(ValueError, match="target must be"):
        SQPNMPC(hard).solve(0.1 * DX0, "zero")
    with pytest.raises(ValueError, match="SQPSettings.slack_regularization must be > 0"):
        SQPSettings(slack_regularization=0.0)
