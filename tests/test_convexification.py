"""The SQP's convexification on the saturated inputs (drift.realtime.sqp._convexify_saturated).

The reference values are computed here, independently of the function: the Newton step on the free
variables from a linear solve with the exact H_FF, positive definiteness from eigenvalues, and the QPs'
optima from Clarabel (through cvxpy) on the modified Hessian.
"""

from __future__ import annotations

from dataclasses import replace

import cvxpy as cp
import numpy as np
import pytest

from drift.realtime.dense_qp import solve_dense_qp
from drift.realtime.sqp import SQPNMPC, _convexify_saturated
from drift.scenarios import NMPC_DX0, dependable_nmpc
from drift.scenarios.dependable import DEPENDABLE_SQP
from drift.simulation import simulate

SEED = 11


def _indefinite(seed: int, n: int = 12, n_sat: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """A symmetric H, positive definite on the first n - n_sat variables, strongly indefinite on the rest."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    H = A @ A.T + n * np.eye(n)
    sat = np.zeros(n, dtype=bool)
    sat[n - n_sat :] = True
    H[np.ix_(sat, sat)] -= 1e3 * np.eye(n_sat)
    return H, sat


@pytest.mark.parametrize("seed", range(5))
def test_result_is_positive_definite_and_keeps_the_free_rows(seed):
    H, sat = _indefinite(seed)
    assert np.linalg.eigvalsh(H).min() < -100.0  # the case the function is for
    Hm = _convexify_saturated(H, sat, 1e-6)
    assert Hm is not None
    assert np.linalg.eigvalsh(Hm).min() > 0.0
    free = ~sat
    assert np.array_equal(Hm[free], H[free]) and np.array_equal(Hm[:, free], H[:, free])
    assert np.allclose(Hm, Hm.T, rtol=0, atol=1e-9 * np.abs(Hm).max())


def test_positive_definite_matrix_is_returned_unchanged():
    rng = np.random.default_rng(SEED)
    A = rng.standard_normal((10, 10))
    H = A @ A.T + np.eye(10)
    sat = np.arange(10) % 3 == 0
    Hm = _convexify_saturated(H, sat, 1e-6)
    assert np.allclose(Hm, H, rtol=1e-12, atol=1e-12)
    assert np.array_equal(_convexify_saturated(H, np.zeros(10, dtype=bool), 1e-6), H)


def test_indefinite_free_block_is_refused():
    H, sat = _indefinite(SEED)
    assert _convexify_saturated(H, ~sat, 1e-6) is None  # now the indefinite block is the "free" one
    assert _convexify_saturated(H, np.zeros(H.shape[0], dtype=bool), 1e-6) is None


@pytest.mark.parametrize("seed", range(4))
def test_qp_with_the_saturated_bounds_active_gets_the_newton_step(seed):
    """min 0.5 x'Hx + g'x over lb <= x <= ub with the saturated variables pushed onto their upper bound:
    the QP on the modified Hessian returns x_B = ub_B and x_F = -H_FF^-1 (g_F + H_FB ub_B), the stationary
    point of the exact (nonconvex) H on that face."""
    H, sat = _indefinite(seed)
    n, free = H.shape[0], ~sat
    ub, lb = np.ones(n), -np.ones(n)
    xB = ub[sat]
    rng = np.random.default_rng(100 + seed)
    xF = rng.uniform(-0.5, 0.5, free.sum())  # strictly inside its bounds
    g = np.empty(n)
    g[free] = -(H[np.ix_(free, free)] @ xF + H[np.ix_(free, sat)] @ xB)
    Hm = _convexify_saturated(H, sat, 1e-6)
    # the gradient at the face pushes every saturated variable outwards: bound multipliers > 0
    g[sat] = -(Hm[np.ix_(sat, free)] @ xF + Hm[np.ix_(sat, sat)] @ xB) - rng.uniform(1.0, 2.0, sat.sum())
    expected = np.empty(n)
    expected[sat] = xB
    expected[free] = np.linalg.solve(H[np.ix_(free, free)], -(g[free] + H[np.ix_(free, sat)] @ xB))
    assert np.allclose(expected[free], xF, atol=1e-9)
    qp = solve_dense_qp(Hm, g, np.zeros((0, n)), ub, lb)
    assert qp.optimal
    assert np.allclose(qp.x, expected, atol=1e-7)
    x = cp.Variable(n)
    cp.Problem(cp.Minimize(0.5 * cp.quad_form(x, cp.psd_wrap(Hm)) + g @ x), [x <= ub, x >= lb]).solve(
        solver=cp.CLARABEL
    )
    assert np.allclose(x.value, expected, atol=1e-5)


class _Recorder:
    """A controller that keeps every ControlResult of the one it wraps."""

    def __init__(self, inner: SQPNMPC) -> None:
        self.inner, self.results = inner, []

    def reset(self) -> None:
        self.inner.reset()
        self.results = []

    def solve(self, dx):
        res = self.inner.solve(dx)
        self.results.append(res)
        return res


@pytest.fixture(scope="module")
def transients(nmpc_system):
    """The soft NMPC of the benchmark on the paper's nominal transient, with either convexification."""
    out = {}
    for mode in ("saturated", "blockwise"):
        ctrl = dependable_nmpc("soft", nmpc_system, sqp=replace(DEPENDABLE_SQP, convexification=mode))
        assert isinstance(ctrl, SQPNMPC)
        rec = _Recorder(ctrl)
        out[mode] = simulate(nmpc_system, rec, NMPC_DX0, 80), rec
    return out


def test_saturated_convexification_caps_fewer_transient_steps(transients):
    """Measured on the benchmark's six cases (300 steps each): 92 capped steps against 250 blockwise."""
    capped = {m: sum(s.startswith("sqp:iteration_cap") for s in r.status) for m, (r, _) in transients.items()}
    assert capped["saturated"] < capped["blockwise"]
    assert all(not r.terminated and r.step_success.all() for r, _ in transients.values())


def test_converged_transient_steps_are_kkt_points_of_the_soft_problem(transients):
    """IPOPT, started from the SQP's plan at the same measured state, stays on it: the converged steps of the
    transient (more than two SQP iterations, so the convexification acted) are KKT points of Problem 1."""
    run, rec = transients["saturated"]
    steps = [k for k, (s, it) in enumerate(zip(run.status, run.iterations)) if s.startswith("sqp:converged") and it > 2]
    assert len(steps) >= 3
    ref = rec.inner.reference
    for k in steps[:4]:
        res = rec.results[k]
        ref.set_plan(res.dx_pred, res.du_pred, shift=False)
        check = ref.solve(run.dx[k])
        assert check.success, check.status
        assert np.abs(check.du_pred - res.du_pred).max() <= 1e-2  # N (measured: 2e-5 at most)


def test_reported_slack_is_the_references_plan_slack(transients):
    """SQPNMPC.solve takes the slack of a plan without violations from its merit terms; it must equal the
    reference's plan_slack of the returned plan exactly, on the transient's slack steps and on the others."""
    run, rec = transients["saturated"]
    ref = rec.inner.reference
    slacks = [(res.slack, ref.plan_slack(res.dx_pred)) for res in rec.results]
    assert all(a == b for a, b in slacks)
    assert any(b > 0.0 for _, b in slacks) and any(b == 0.0 for _, b in slacks)
