"""Terminal ingredients (Section 3.1): LQR gain, Lyapunov penalty, certified alpha; Fig. 7/8 helpers."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from drift.control.terminal import alpha_input_set, alpha_state_set, lqr_terminal
from drift.control.terminal_region import certify_alpha, check_alpha, worst_decrease
from drift.plots.closed_loop import ellipse_projection
from drift.scenarios import PAPER_ALPHA as ALPHA_PAPER
from drift.scenarios import PAPER_Q as Q
from drift.scenarios import PAPER_R as R
from drift.vehicle.pose import car_outline, integrate_pose


def test_gain_solves_the_riccati_equation(nmpc_terminal):
    # Independent solution of the DARE by SciPy; K must be the paper-sign LQR gain -(R + B'SB)^-1 B'SA.
    A, B = nmpc_terminal.A_hat, nmpc_terminal.B_hat
    S = sla.solve_discrete_are(A, B, Q, R)
    K = -np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A)
    # rtol 1e-6: two DARE solvers on a problem with condition number ~1e9 (R = 1e-5 against Q = 250)
    np.testing.assert_allclose(nmpc_terminal.K, K, rtol=1e-6, atol=1e-6 * np.abs(K).max())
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


def test_gain_regression_and_open_loop_instability(nmpc_terminal):
    # Reference gain of the project's model at the 20 m/s, -10 deg equilibrium (shared context of the issue);
    # 0.1 % of each row's largest entry covers the rounding of the quoted numbers.
    K_ref = np.array([[5566.7, -30225.0, 9.1], [428.0, -356.4, -1733.6]])
    np.testing.assert_allclose(nmpc_terminal.K, K_ref, atol=1e-3 * np.abs(K_ref).max())
    assert nmpc_terminal.A_hat_unstable and nmpc_terminal.controllable


def test_certified_alpha_holds_on_fresh_samples(nmpc_system, nmpc_terminal):
    # a coarse certification (bracket from 1000, 2 % bisection) keeps the test fast; the notebook uses finer settings
    cert = certify_alpha(nmpc_system, nmpc_terminal, seed=3, n_samples=1000, rtol=2e-2, alpha_max=1000.0)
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
    from drift.control.terminal_region import _rowwise_margin, decrease_margin, sample_ellipsoid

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
