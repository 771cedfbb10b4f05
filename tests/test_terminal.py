"""Terminal ingredients (Section 3.1): LQR gain, Lyapunov penalty, certified alpha; Fig. 7/8 helpers."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from drift.control.terminal import alpha_input_set, alpha_state_set, lqr_terminal
from drift.plots.closed_loop import ellipse_projection
from drift.proof.sampled import check_alpha, estimate_alpha, worst_decrease
from drift.scenarios import PAPER_ALPHA as ALPHA_PAPER
from drift.scenarios import PAPER_Q as Q
from drift.scenarios import PAPER_R as R
from drift.vehicle.pose import car_outline, integrate_pose


def _riccati_iteration(A, B, Q, R, n_iter: int = 3000) -> np.ndarray:
    """The DARE's solution S by value iteration S <- Q + A'SA - A'SB (R + B'SB)^-1 B'SA from S = Q.

    A different algorithm from the Schur methods of SciPy and python-control.  The error contracts by about
    rho(A + BK)^2 = 0.981 per iteration here (rho = 0.9906): after 3000 iterations it is below rounding.
    """
    S = Q.copy()
    for _ in range(n_iter):
        S = Q + A.T @ S @ A - A.T @ S @ B @ np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A)
        S = 0.5 * (S + S.T)
    return S


def _gain(A, B, R, S) -> np.ndarray:
    return -np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A)  # paper sign, dU = K dx


def test_gain_solves_the_riccati_equation(nmpc_terminal):
    # K must be the paper-sign LQR gain -(R + B'SB)^-1 B'SA for the DARE's solution S, compared entry by entry
    # (no absolute tolerance: K[0, 2] = 9.09 is 3e3 times smaller than K[0, 1] and must be right too).
    A, B = nmpc_terminal.A_hat, nmpc_terminal.B_hat
    # (i) SciPy's DARE solver on the same A, B, Q, R: measured identical here (python-control may call the same
    # routine); rtol 1e-9 allows for another LAPACK on a well-conditioned problem (cond(S) = 43, cond(R + B'SB) = 1.1).
    K_scipy = _gain(A, B, R, sla.solve_discrete_are(A, B, Q, R))
    np.testing.assert_allclose(nmpc_terminal.K, K_scipy, rtol=1e-9, atol=0)
    # (ii) the Riccati value iteration: measured agreement 7e-10 relative on the smallest entry K[0, 2]
    # (the other entries 1e-10 or better); rtol 1e-8 leaves a factor 14.
    K_iter = _gain(A, B, R, _riccati_iteration(A, B, Q, R))
    np.testing.assert_allclose(nmpc_terminal.K, K_iter, rtol=1e-8, atol=0)
    assert nmpc_terminal.riccati_residual < 1e-9
    assert np.max(np.abs(np.linalg.eigvals(nmpc_terminal.A_k))) < 1.0


def test_penalty_solves_lyapunov_23(nmpc_terminal):
    lhs = (
        nmpc_terminal.A_k.T @ nmpc_terminal.P @ nmpc_terminal.A_k
        - nmpc_terminal.P
        + nmpc_terminal.kappa * (Q + nmpc_terminal.K.T @ R @ nmpc_terminal.K)
    )
    # 1e-9 relative to |P| (~1e5): far below any entry of P printed in (41)
    assert np.linalg.norm(lhs) < 1e-9 * np.linalg.norm(nmpc_terminal.P)
    assert np.all(np.linalg.eigvalsh(nmpc_terminal.P) > 0)
    # P = kappa sum_t (A_k')^t Q* A_k^t, the series summed independently of SciPy's Lyapunov solver: the terms
    # shrink by rho(A_k)^2 = 0.981 per step, so 3000 terms leave a tail below 1e-24 of the sum; measured
    # agreement 7e-15 relative, and rtol 1e-9 still resolves the smallest entry, P[1, 2] = 673, to 1e-6.
    Q_star, A_k = Q + nmpc_terminal.K.T @ R @ nmpc_terminal.K, nmpc_terminal.A_k
    P, term = np.zeros((3, 3)), nmpc_terminal.kappa * Q_star
    for _ in range(3000):
        P, term = P + term, A_k.T @ term @ A_k
    np.testing.assert_allclose(nmpc_terminal.P, P, rtol=1e-9, atol=0)


def test_gain_regression_and_open_loop_instability(nmpc_terminal):
    # Regression on the project's linearization (22) at the reference (36): K of the project's model (7
    # significant digits, measured).  The DARE tests above check K against A_hat and B_hat; this one pins A_hat
    # and B_hat themselves (the equilibrium, the RK4 map and its derivatives).  rtol 1e-6 per entry: the quoted
    # digits are good to 5e-7, and the equilibrium is solved to a residual of 1e-9; any change of the model or
    # of the reference moves the entries by far more.  The paper's own (40) differs by up to 80 % (K[0, 2] = 16.4):
    # its printed (36) is not an equilibrium of this model (tests/test_equilibria.py).
    K_ref = np.array([[5566.680, -30225.14, 9.088920], [428.0346, -356.3639, -1733.585]])
    np.testing.assert_allclose(nmpc_terminal.K, K_ref, rtol=1e-6, atol=0)
    assert nmpc_terminal.A_hat_unstable and nmpc_terminal.controllable


def test_sampled_alpha_holds_on_fresh_samples(nmpc_system, nmpc_terminal):
    # a coarse estimate (bracket from 1000, 2 % bisection) keeps the test fast; the notebook uses finer settings
    cert = estimate_alpha(nmpc_system, nmpc_terminal, seed=3, n_samples=1000, rtol=2e-2, alpha_max=1000.0)
    assert cert.alpha == min(cert.components().values())
    # fresh samples: another seed and more points than the certification used
    check = check_alpha(nmpc_system, nmpc_terminal, cert.alpha, seed=777, n_samples=6000)
    assert check.state_set and check.input_set and check.decrease
    assert check.state_violation == 0.0 and check.input_violation == 0.0
    # and a clearly larger level fails the decrease condition (the bisection bracket is meaningful)
    assert not worst_decrease(nmpc_system, nmpc_terminal, 3.0 * cert.alpha, n_samples=1500, seed=5).holds


def test_paper_alpha_violates_input_set(nmpc_system, nmpc_terminal):
    U = nmpc_system.input_set.symmetric()
    X = nmpc_system.state_set.symmetric()
    assert alpha_input_set(nmpc_terminal.P, nmpc_terminal.K, U) < ALPHA_PAPER < alpha_state_set(nmpc_terminal.P, X)


def test_bad_terminal_input(nmpc_terminal):
    with pytest.raises(ValueError, match="kappa"):
        lqr_terminal(nmpc_terminal.A_hat, nmpc_terminal.B_hat, Q, R, kappa=1.0)
    with pytest.raises(ValueError, match="Q must be positive definite"):
        lqr_terminal(nmpc_terminal.A_hat, nmpc_terminal.B_hat, np.diag([1.0, -1.0, 1.0]), R)
    with pytest.raises(ValueError, match=r"R must have shape \(2, 2\)"):
        lqr_terminal(nmpc_terminal.A_hat, nmpc_terminal.B_hat, Q, np.eye(3))


def test_ellipse_projection_is_the_shadow(nmpc_terminal, rng):
    # The projection's extent along v_y equals max over the ellipsoid, sqrt(alpha (P^-1)_11).
    poly = ellipse_projection(nmpc_terminal.P, ALPHA_PAPER)
    expected = np.sqrt(ALPHA_PAPER * np.linalg.inv(nmpc_terminal.P)[0, 0])
    # 1e-3 relative: 200 boundary points resolve the extreme to (pi/200)^2 / 2 ~ 1.2e-4
    assert abs(poly[:, 0].max() - expected) < 1e-3 * expected
    # every point of the ellipsoid projects inside the ellipse
    L = np.linalg.cholesky(nmpc_terminal.P)
    s = rng.standard_normal((2000, 3))
    pts = np.sqrt(ALPHA_PAPER) * np.linalg.solve(L.T, (s / np.linalg.norm(s, axis=1, keepdims=True)).T).T
    M = np.linalg.inv(np.linalg.inv(nmpc_terminal.P)[:2, :2])
    assert np.all(np.einsum("ni,ij,nj->n", pts[:, :2], M, pts[:, :2]) <= ALPHA_PAPER * (1 + 1e-9))


def test_pose_of_a_steady_drift_is_a_circle():
    # Constant velocities: the centre of mass moves on a circle of radius |v| / gamma.
    vy, r, vx = -5.0, 0.3, 20.0
    pose = integrate_pose(np.tile([vy, r, vx], (600, 1)), Ts=0.01)
    radius = np.hypot(vx, vy) / r
    centre = np.array([-radius * np.sin(np.arctan2(vy, vx)), radius * np.cos(np.arctan2(vy, vx))])
    dist = np.hypot(pose.X - centre[0], pose.Y - centre[1])
    # the trapezoidal rule on a 0.003 rad step is exact to ~1e-5 relative
    np.testing.assert_allclose(dist, radius, rtol=1e-4)
    np.testing.assert_allclose(pose.psi[-1], r * 0.01 * 599)


def test_car_outline_nose_points_along_heading():
    poly = car_outline(1.0, 2.0, np.pi / 2)
    nose = poly[2]
    assert nose[1] == pytest.approx(poly[:, 1].max()) and nose[0] == pytest.approx(1.0)


def test_rowwise_margins_equal_single_evaluations(nmpc_system, nmpc_terminal):
    # worst_decrease evaluates SLSQP's finite-difference points as one stack; each value must be the
    # bitwise value of a single evaluation (a stacked matrix product would round differently)
    from drift.proof.sampled import _rowwise_margin, decrease_margin, sample_ellipsoid

    pts = sample_ellipsoid(nmpc_terminal.P, 5e4, 40, np.random.default_rng(11))
    pts[5] = [0.0, 0.0, -25.0]  # successor with v_x <= 0: outside the model's domain
    for k in (1, 3, 4):
        for i in range(0, len(pts) - k, 7):
            stack = pts[i : i + k]
            single = np.array([decrease_margin(nmpc_system, nmpc_terminal, p) for p in stack])
            np.testing.assert_array_equal(_rowwise_margin(nmpc_system, nmpc_terminal, stack), single)
    assert np.isinf(decrease_margin(nmpc_system, nmpc_terminal, pts[5]))


def test_animation_frames_and_determinism(tmp_path):
    from PIL import Image

    from drift.plots.vehicle_motion import animate_drift

    poses = {
        "a": integrate_pose(np.tile([-5.0, 0.3, 20.0], (101, 1)), Ts=0.01),
        "b": integrate_pose(np.tile([-4.0, 0.25, 20.0], (101, 1)), Ts=0.01),
    }
    first = animate_drift(poses, tmp_path / "a.gif", fps=10)
    second = animate_drift(poses, tmp_path / "b.gif", fps=10)
    assert first.read_bytes() == second.read_bytes()
    with Image.open(first) as im:
        assert im.n_frames == 11 and im.info["duration"] == 100  # 1 s of data, one frame per 0.1 s
    with pytest.raises(ValueError, match="poses is empty"):
        animate_drift({}, tmp_path / "c.gif")
    with pytest.raises(ValueError, match="fps"):
        animate_drift(poses, tmp_path / "c.gif", fps=0)
