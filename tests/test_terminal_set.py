"""Maximal admissible set (Gilbert & Tan, Algorithm 3.2) and (C3)-(C5)."""

import numpy as np
import pytest

from drift.koopman.terminal_set import Polytope, box_polytope, check_terminal_set, maximal_admissible_set
from drift.scenarios import paper_koopman_design
from drift.vehicle.constraints import Box


@pytest.fixture(scope="module")
def design():
    return paper_koopman_design(seed=0)


def test_known_two_dimensional_set():
    # A_K = 0.5 I shrinks every row, so only the t = 0 constraints matter:
    # X_f = {|x1| <= 1, |x2| <= 1, |x1 + x2| <= 1}, a hexagon
    A_K = 0.5 * np.eye(2)
    K = np.array([[1.0, 1.0]])
    X_f = maximal_admissible_set(A_K, K, Box([-1, -1], [1, 1], "ab"), Box([-1], [1], "u"))
    assert len(X_f.b) == 6
    assert len(X_f.vertices()) == 6
    assert X_f.contains([0.0, 1.0]) and X_f.contains([1.0, 0.0])
    assert not X_f.contains([0.6, 0.6])


def test_rotation_needs_more_steps_and_is_invariant():
    th = 0.3
    A_K = 0.95 * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    K = np.array([[2.0, 0.0]])
    xs, us = Box([-1, -1], [1, 1], "ab"), Box([-1], [1], "u")
    X_f = maximal_admissible_set(A_K, K, xs, us)
    assert len(X_f.b) > 4  # the rotated rows cut the box |x1| <= 0.5, |x2| <= 1
    chk = check_terminal_set(X_f, A_K, K, xs, us)
    assert chk.C3 and chk.C4 and chk.C5


def test_unstable_closed_loop_is_rejected():
    with pytest.raises(ValueError, match="not Schur stable"):
        maximal_admissible_set(1.1 * np.eye(2), np.zeros((1, 2)), Box([-1, -1], [1, 1], "ab"), Box([-1], [1], "u"))


XS, US = Box([-1, -1], [1, 1], "ab"), Box([-1], [1], "u")


@pytest.mark.parametrize(
    "A_K, K, message",
    [
        # a single input's gain given as a vector: before, an IndexError from K.shape[1]
        (0.5 * np.eye(2), np.array([1.0, 1.0]), r"K must be a 2-D array \(m, 2\).*got shape \(2,\)"),
        (0.5 * np.eye(2), np.ones((1, 3)), r"K must be a 2-D array \(m, 2\).*got shape \(1, 3\)"),
        (0.5 * np.eye(2), np.ones((0, 2)), r"K must be a 2-D array \(m, 2\).*got shape \(0, 2\)"),
        (0.5 * np.ones((2, 3)), np.ones((1, 3)), r"A_K must be a square 2-D array \(n, n\), got shape \(2, 3\)"),
        (np.array([0.5, 0.5]), np.ones((1, 2)), r"A_K must be a square 2-D array \(n, n\), got shape \(2,\)"),
        (np.array([[0.5, np.nan], [0.0, 0.5]]), np.ones((1, 2)), "A_K must be finite"),
        (0.5 * np.eye(2), np.array([[1.0, np.inf]]), "K must be finite"),
    ],
)
def test_bad_shapes_raise_naming_them(A_K, K, message):
    with pytest.raises(ValueError, match=message):
        maximal_admissible_set(A_K, K, XS, US)
    X_f = box_polytope(XS)
    with pytest.raises(ValueError, match=message):
        check_terminal_set(X_f, A_K, K, XS, US)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(max_steps=0), "max_steps must be an integer >= 1, got 0"),
        (dict(max_steps=2.5), "max_steps must be an integer >= 1, got 2.5"),
        (dict(tol=-1e-9), r"tol must be a finite number >= 0, got -1e-09"),
        (dict(tol=float("nan")), "tol must be a finite number >= 0, got nan"),
        (dict(state_set=Box([-1, -1, -1], [1, 1, 1], "abc")), r"constraint boxes have dimensions 3, 1; expected 2, 1"),
    ],
)
def test_bad_settings_raise_naming_them(kwargs, message):
    args = dict(A_K=0.5 * np.eye(2), K=np.array([[1.0, 1.0]]), state_set=XS, input_set=US) | kwargs
    with pytest.raises(ValueError, match=message):
        maximal_admissible_set(**args)


def test_check_rejects_boxes_of_the_wrong_dimension():
    with pytest.raises(ValueError, match=r"constraint boxes have dimensions 2, 2; expected 2, 1"):
        check_terminal_set(box_polytope(XS), 0.5 * np.eye(2), np.ones((1, 2)), XS, Box([-1, -1], [1, 1], "uv"))


def test_remove_redundant_drops_duplicate_and_loose_rows():
    box = box_polytope(Box([-1, -2], [1, 2], "ab"))
    P = Polytope(np.vstack([box.H, box.H[:1], [[1.0, 1.0]]]), np.concatenate([box.b, box.b[:1], [10.0]]))
    R = P.remove_redundant()
    assert len(R.b) == 4
    pts = np.random.default_rng(0).uniform(-3, 3, (500, 2))
    np.testing.assert_array_equal(R.contains(pts), P.contains(pts))


def test_check_detects_a_non_invariant_set():
    th = 0.3
    A_K = 0.95 * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    not_invariant = box_polytope(Box([-0.5, -1], [0.5, 1], "ab"))
    chk = check_terminal_set(
        not_invariant, A_K, np.array([[2.0, 0.0]]), Box([-1, -1], [1, 1], "ab"), Box([-1], [1], "u")
    )
    assert chk.C3 and chk.C4 and not chk.C5


def test_paper_terminal_set_vertices_stay_inside(design):
    X_f, A_K, K = design.terminal_set, design.terminal.A_k, design.terminal.K
    chk = check_terminal_set(X_f, A_K, K, design.state_set, design.input_set)
    assert chk.C3 and chk.C4 and chk.C5
    V = X_f.vertices()
    # vertex coordinates come from an LP/hull computation; 1e-7 absorbs its round-off
    tol = 1e-7
    for _ in range(50):  # the closed loop A_D + B_D K_D from every vertex, 50 steps
        assert np.all(X_f.contains(V, tol=tol))
        assert np.all(design.state_set.contains(V, tol=tol))
        assert np.all(design.input_set.contains(V @ K.T, tol=1e-6 * 1e4))  # N, relative 1e-6 of 1e4 N
        V = V @ A_K.T
    poly = X_f.vertices_2d((0, 1))
    assert poly.shape[1] == 2 and len(poly) >= 3


def test_dense_sample_of_paper_terminal_set_is_invariant(design):
    X_f, A_K, K = design.terminal_set, design.terminal.A_k, design.terminal.K
    V = X_f.vertices()
    rng = np.random.default_rng(7)
    pts = rng.uniform(V.min(axis=0), V.max(axis=0), (200_000, 3))
    pts = pts[X_f.contains(pts, tol=0.0)]
    assert len(pts) > 100  # X_f is thin; the rejection sample still keeps a few thousand points
    assert np.all(X_f.contains(pts @ A_K.T, tol=1e-9))  # (C5); 1e-9 absorbs round-off of H x
    assert np.all(design.input_set.contains(pts @ K.T))  # (C4)
    assert np.all(design.state_set.contains(pts))  # (C3)


def _lp_reference(A_K, K, xs, us, tol=1e-9):
    """Algorithm 3.2 with one LP per row at every step (the textbook form), as an oracle."""
    from scipy.optimize import linprog

    Y = box_polytope(xs)
    H_Y = np.vstack([Y.H, box_polytope(us).H @ K])
    b_Y = np.concatenate([Y.b, box_polytope(us).b])
    n = np.linalg.norm(H_Y, axis=1)
    H_Y, b_Y = H_Y / n[:, None], b_Y / n
    H, b, power = H_Y.copy(), b_Y.copy(), np.eye(A_K.shape[0])
    while True:
        power = power @ A_K
        rows = H_Y @ power
        if all(
            -linprog(-h, A_ub=H, b_ub=b, bounds=[(None, None)] * len(h), method="highs").fun <= bi + tol
            for h, bi in zip(rows, b_Y)
        ):
            return Polytope(H, b).remove_redundant(tol)
        H, b = np.vstack([H, rows]), np.concatenate([b, b_Y])


def test_vertex_checks_give_the_lp_algorithms_set(design):
    th = 0.3
    rot = 0.95 * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    cases = [
        (rot, np.array([[2.0, 0.0]]), Box([-1, -1], [1, 1], "ab"), Box([-1], [1], "u")),
        (design.terminal.A_k, design.terminal.K, design.state_set, design.input_set),
    ]
    for A_K, K, xs, us in cases:
        fast, ref = maximal_admissible_set(A_K, K, xs, us), _lp_reference(A_K, K, xs, us)
        np.testing.assert_array_equal(fast.H, ref.H)
        np.testing.assert_array_equal(fast.b, ref.b)


def test_remove_redundant_tests_only_the_candidates():
    box = box_polytope(Box([-1, -2], [1, 2], "ab"))
    P = Polytope(np.vstack([box.H, [[1.0, 1.0]]]), np.concatenate([box.b, [10.0]]))
    R = P.remove_redundant(candidates=np.array([True, True, True, True, False]))
    assert len(R.b) == 4
    np.testing.assert_array_equal(R.H, P.remove_redundant().H)
