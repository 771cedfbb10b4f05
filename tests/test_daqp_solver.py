"""The DAQP workspace, and solve_dense_qp: DAQP's answer, and the Jacobi-scaled QP after DAQP fails on a badly
scaled one.

The reference values are independent of DAQP: the KKT conditions of the QP, and the optimum of cvxpy + Clarabel.
"""

from __future__ import annotations

import cvxpy as cp
import daqp
import numpy as np
import pytest

from drift.realtime.dense_qp import DAQP_INF, DAQP_RESCALED_FLAGS, DaqpWorkspace, solve_dense_qp


def _badly_scaled_qp(seed: int, n: int = 30, m: int = 40):
    """H = D M D with D spanning 1e-1 .. 1e5 (as condensed NMPC Hessians far from the reference), box and rows."""
    rng = np.random.default_rng(seed)
    M = rng.standard_normal((n, n))
    M = M @ M.T / n + 0.1 * np.eye(n)
    d = 10.0 ** rng.uniform(-1, 5, n)
    H = np.ascontiguousarray(M * d[:, None] * d[None, :])
    f = 10 * rng.standard_normal(n) * d
    A = np.ascontiguousarray(rng.standard_normal((m, n)))
    bu = np.concatenate([np.ones(n), rng.uniform(0.1, 1.0, m)])
    bl = np.concatenate([-np.ones(n), np.full(m, -DAQP_INF)])
    return H, f, A, bu, bl


def _clarabel_optimum(H, f, A, bu, bl) -> float:
    n = H.shape[0]
    x = cp.Variable(n)
    rows = np.vstack([np.eye(n), A])
    up, lo = bu < DAQP_INF, bl > -DAQP_INF
    prob = cp.Problem(
        cp.Minimize(0.5 * cp.quad_form(x, cp.psd_wrap(H)) + f @ x), [rows[up] @ x <= bu[up], rows[lo] @ x >= bl[lo]]
    )
    prob.solve(solver="CLARABEL", tol_gap_abs=1e-10, tol_gap_rel=1e-12, tol_feas=1e-10)
    assert prob.status == "optimal"
    return float(prob.value)


def test_badly_scaled_qps_that_daqp_fails_are_solved_scaled():
    rescued = 0
    for seed in range(40):
        H, f, A, bu, bl = _badly_scaled_qp(seed)
        _, _, flag, _ = daqp.solve(H, f, A, bu, bl, primal_tol=1e-9, iter_limit=200)
        sol = solve_dense_qp(H, f, A, bu, bl, iter_limit=200)
        assert sol.rescaled == (flag in DAQP_RESCALED_FLAGS)
        if not sol.rescaled:
            continue
        rescued += 1
        assert sol.optimal, sol.status
        n = H.shape[0]
        x, lam = sol.x, sol.lam
        # primal feasibility of the original QP, stationarity with the multipliers mapped back, complementarity
        rows = np.concatenate([x, A @ x])
        assert np.all(rows <= bu + 1e-8) and np.all(rows >= bl - 1e-8)
        grad = H @ x + f
        assert np.abs(grad + lam[:n] + A.T @ lam[n:]).max() <= 1e-9 * np.abs(grad).max()
        active = np.minimum(np.abs(rows - bu), np.abs(rows - bl))
        assert np.abs(lam * active).max() <= 1e-6 * np.abs(grad).max()
        opt = _clarabel_optimum(H, f, A, bu, bl)
        assert abs(0.5 * x @ H @ x + f @ x - opt) <= 1e-7 * abs(opt)
    assert rescued >= 5  # the family does make DAQP fail (measured: 61 of 200 seeds at 200 iterations)


def test_a_qp_daqp_solves_is_answered_by_that_solve_alone():
    H, f, A, bu, bl = _badly_scaled_qp(0)
    x, _, flag, info = daqp.solve(H, f, A, bu, bl, primal_tol=1e-9, iter_limit=200)
    assert flag == 1
    sol = solve_dense_qp(H, f, A, bu, bl, iter_limit=200)
    assert not sol.rescaled and sol.iterations == info["iterations"]
    np.testing.assert_array_equal(sol.x, x)
    # and without rescaling a failing QP keeps DAQP's verdict
    for seed in range(40):
        qp = _badly_scaled_qp(seed)
        if daqp.solve(*qp, primal_tol=1e-9, iter_limit=200)[2] in DAQP_RESCALED_FLAGS:
            sol = solve_dense_qp(*qp, iter_limit=200, rescale=False)
            assert not sol.rescaled and not sol.optimal
            break
    else:
        raise AssertionError("no seed made DAQP fail")


def test_a_hessian_without_a_positive_diagonal_is_not_rescaled():
    """A zero diagonal entry has no Jacobi scaling: DAQP's own verdict comes back, with no NaN made up."""
    H, f, A, bu, bl = _badly_scaled_qp(6)
    H = H.copy()
    H[0, :] = H[:, 0] = 0.0
    H = np.ascontiguousarray(H)
    first = daqp.solve(H, f, A, bu, bl, primal_tol=1e-9, iter_limit=200)
    assert first[2] in DAQP_RESCALED_FLAGS  # a failure that would be rescaled if it could be
    sol = solve_dense_qp(H, f, A, bu, bl, iter_limit=200)
    assert not sol.rescaled and sol.flag == first[2] and sol.iterations == first[3]["iterations"]


def _small_qp(seed: int = 3, n: int = 8, m: int = 12):
    """A well-scaled strictly convex QP with a box and one-sided rows, some of them active at the optimum."""
    rng = np.random.default_rng(seed)
    M = rng.standard_normal((n, n))
    H = M @ M.T + np.eye(n)
    A = rng.standard_normal((m, n))
    f = 5 * rng.standard_normal(n)
    bu = np.concatenate([np.ones(n), rng.uniform(0.1, 1.0, m)])
    bl = np.concatenate([-np.ones(n), np.full(m, -DAQP_INF)])
    return H, f, A, bu, bl


def test_workspace_warm_starts_and_a_reset_repeats_the_cold_solve():
    H, f, A, bu, bl = _small_qp()
    ws = DaqpWorkspace()
    assert ws.setup(H, f.copy(), A, bu.copy(), bl.copy())
    first = ws.solve()
    new = DaqpWorkspace.solve_new(H, f, A, bu, bl)  # the same QP from scratch
    assert first.optimal and first.status == "optimal" and first.iterations == new.iterations > 1
    np.testing.assert_allclose(first.x, new.x, atol=1e-12)
    assert first.fval == pytest.approx(0.5 * first.x @ H @ first.x + f @ first.x, rel=1e-12)
    ws.update(f=f)
    assert ws.solve().iterations == 1  # from the optimal working set: one iteration confirms it
    ws.reset()
    assert ws.cold
    ws.update(f=f)
    assert not ws.cold
    again = ws.solve()
    assert again.iterations == first.iterations
    np.testing.assert_allclose(again.x, first.x, atol=1e-12)  # the same working sets; round-off of the update


def test_workspace_reads_its_buffers_and_copies_other_values_into_them():
    H, f, A, bu, bl = _small_qp()
    ws = DaqpWorkspace()
    buffer = f.copy()
    ws.setup(H, buffer, A, bu.copy(), bl.copy())
    assert ws.f is buffer and ws.bounds_read_in_place()
    shifted = f + 1.0
    ws.update(f=shifted)  # copied into the buffer, which stays DAQP's
    assert ws.f is buffer and np.array_equal(buffer, shifted)
    np.testing.assert_allclose(ws.solve().x, DaqpWorkspace.solve_new(H, shifted, A, bu, bl).x, atol=1e-12)


def test_workspace_settings_and_setup_failures():
    H, f, A, bu, bl = _small_qp()
    with pytest.raises(ValueError, match="bogus"):
        DaqpWorkspace({"bogus": 1})
    limited = DaqpWorkspace({"iter_limit": 1})
    limited.setup(H, f.copy(), A, bu.copy(), bl.copy())
    assert limited.settings["iter_limit"] == 1 and limited.solve().status == "iteration_limit"
    ws = DaqpWorkspace()
    assert not ws.setup(-H, f.copy(), A, bu.copy(), bl.copy())  # a negative definite Hessian
    with pytest.raises(RuntimeError, match="setup of the test QP failed with exit flag -5"):
        ws.setup(-H, f.copy(), A, bu.copy(), bl.copy(), name="the test QP")
