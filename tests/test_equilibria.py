"""Equilibria (7), Jacobians (8)-(9), classification, and the transformed system's reference check."""

from __future__ import annotations

import re

import numpy as np
import pytest

from drift.vehicle.constraints import Box
from drift.vehicle.equilibria import classify, equilibrium_sweep, find_equilibria, find_equilibrium, jacobians
from drift.vehicle.model import VehicleModel
from drift.vehicle.params import PAPER_PARAMS
from drift.vehicle.transformed import TransformedSystem
from test_model import paper_car_rates

DEG = np.pi / 180
RESIDUAL_TOL = 1e-8  # m/s^2, rad/s^2; the search accepts roots at 1e-9 (scaled residual), Newton-polished
MU_FZR = 6190.4
"""mu F_zr = |D_sr| as printed in Table 1 (N), the limit (4b); printed to 0.1 N, so known to +-0.05 N."""


@pytest.fixture(scope="module")
def roots_vx20():
    m = VehicleModel(PAPER_PARAMS, rear_limit="clip")
    return {d: find_equilibria(m, d * DEG, 20.0) for d in (0, 2, -10)}


def test_residuals_vanish(model):
    eqs = equilibrium_sweep(model, np.arange(-8, 9, 2) * DEG, 20.0)
    assert len(eqs) > 9  # several roots per angle in [-3, 3] deg
    for e in eqs:
        assert e.residual < RESIDUAL_TOL
        # a root of eq. (1) as typed from the paper (tests/test_model.py), not only of the library's model
        assert np.max(np.abs(paper_car_rates(e.x, e.delta, e.u[1], "clip"))) < RESIDUAL_TOL
        assert np.max(np.abs(model.rates(e.x, e.u))) < RESIDUAL_TOL  # the force form (6) too
        assert np.max(np.abs(model.car_rates(e.x, e.delta, e.u[1]))) < RESIDUAL_TOL
        assert float(model.front_force(e.x, e.delta)) == pytest.approx(e.u[0], abs=1e-6)  # N, same tire call


def test_three_equilibria_at_zero_steering(roots_vx20):
    eqs = roots_vx20[0]
    assert [e.kind for e in eqs] == ["saddle", "stable", "saddle"]
    assert [e.x[2] for e in eqs] == [20.0, 20.0, 20.0]
    vy = [e.x[0] for e in eqs]
    assert vy == sorted(vy)
    stable = eqs[1]
    # near straight driving: only the (small) lateral air force -C_y A rho/2 v^2 acts at delta_f = 0
    assert abs(stable.x[0]) < 0.1 and abs(stable.x[1]) < 0.01
    assert np.all(np.real(stable.eigenvalues) < 0)


def test_three_equilibria_at_two_degrees(roots_vx20):
    assert [e.kind for e in roots_vx20[2]] == ["saddle", "stable", "saddle"]


def test_single_saddle_at_minus_ten_degrees(roots_vx20):
    eqs = roots_vx20[-10]
    assert len(eqs) == 1 and eqs[0].kind == "saddle"
    # regression against the project's reference (36) as rounded here: each value must round to the digits
    # written (half a unit of the last one: 5e-5 m/s, 5e-5 rad/s, 0.05 N), far above the 1e-9 solver
    # tolerance and far below the gap to the paper's printed (36) (-5.1, 0.3, 5879.9, 1970.4)
    x, u = eqs[0].x, eqs[0].u
    assert abs(x[0] - (-5.1424)) <= 5e-5 and abs(x[1] - 0.3004) <= 5e-5 and x[2] == 20.0
    assert abs(u[0] - 5960.0) <= 0.05 and abs(u[1] - 1967.6) <= 0.05
    assert np.max(np.abs(paper_car_rates(x, eqs[0].delta, u[1], "clip"))) < RESIDUAL_TOL  # eq. (1) as printed
    assert eqs[0].admissible and abs(u[1]) < MU_FZR


@pytest.mark.parametrize("rear_limit", ["none", "scale", "clip"])
def test_every_root_the_project_uses_is_admissible(rear_limit):
    # The default inputs="admissible" (u^eq in U (12a), i.e. |F_xr^eq| <= mu F_zr (4b)) must not change the
    # equilibria the project uses: the sweep of Fig. 2 (-8..8 deg at 20 m/s) and delta_f = -10 deg at 20 and
    # 30 m/s (references (36), (43)), for each reading of (4c) that drift.studies.readings scores and with the
    # roots past the front peak included.  Measured: |F_xr^eq| <= 0.86 mu F_zr for all of them.
    m = VehicleModel(PAPER_PARAMS, rear_limit=rear_limit)
    for d, vx in [(d, 20.0) for d in range(-8, 9)] + [(-10, 20.0), (-10, 30.0)]:
        every = find_equilibria(m, d * DEG, vx, front_branch="any", inputs="any")
        assert every and all(e.admissible for e in every), (d, vx)
        assert max(abs(e.u[1]) for e in every) < 0.9 * MU_FZR, (d, vx)
        kept = find_equilibria(m, d * DEG, vx, front_branch="any")
        np.testing.assert_array_equal([e.x for e in kept], [e.x for e in every])


def test_a_root_beyond_the_drive_force_limit_4b_is_dropped_by_default():
    # Without the friction circle (rear_limit="none") the rear tire keeps its lateral force at any F_xr, and at
    # delta_f = -16 deg, v_x = 20 m/s a root far past the front peak needs F_xr^eq = 6.8 kN > mu F_zr = 6190.4 N.
    m = VehicleModel(PAPER_PARAMS, rear_limit="none")
    delta = -16 * DEG
    every = find_equilibria(m, delta, 20.0, front_branch="any", inputs="any")
    over = [e for e in every if abs(e.u[1]) > MU_FZR + 0.05]
    assert len(every) == 3 and len(over) == 1
    bad = over[0]
    assert not bad.admissible and abs(bad.front_slip) > 40 * DEG  # alpha_f = 49 deg, the peak is 7 deg
    # it is a root of eq. (1) as typed from the paper: only the limit (4b) rules it out
    assert np.max(np.abs(paper_car_rates(bad.x, delta, bad.u[1], "none"))) < RESIDUAL_TOL
    kept = find_equilibria(m, delta, 20.0, front_branch="any")
    assert len(kept) == 2 and all(e.admissible and abs(e.u[1]) < MU_FZR - 0.05 for e in kept)
    np.testing.assert_array_equal([e.x for e in kept], [e.x for e in every if e is not bad])
    assert bad.as_dict()["admissible"] is False and kept[0].as_dict()["admissible"] is True
    # equilibrium_sweep and find_equilibrium pass the choice on
    assert len(equilibrium_sweep(m, [delta], 20.0, front_branch="any", inputs="any")) == 3
    with pytest.raises(ValueError, match="no equilibrium of kind unstable"):
        find_equilibrium(m, delta, 20.0, kind="unstable", front_branch="any")


def test_front_branch_filter(model):
    invertible = find_equilibria(model, -10 * DEG, 20.0)
    every = find_equilibria(model, -10 * DEG, 20.0, front_branch="any")
    assert len(every) >= len(invertible)
    peak = np.tan(np.pi / (2 * PAPER_PARAMS.C_sf)) / PAPER_PARAMS.B_sf
    assert all(abs(e.front_slip) <= peak for e in invertible)
    kept = {tuple(np.round(e.x, 9)) for e in invertible}
    assert kept <= {tuple(np.round(e.x, 9)) for e in every}


def _central_differences(f, z: np.ndarray, h: np.ndarray) -> np.ndarray:
    cols = []
    for i in range(z.size):
        dz = np.zeros(z.size)
        dz[i] = h[i]
        cols.append((f(z + dz) - f(z - dz)) / (2 * h[i]))
    return np.array(cols).T


@pytest.mark.parametrize("delta_deg, index", [(0, 0), (0, 1), (2, 2), (-10, 0)])
def test_jacobians_agree_with_central_differences(model, roots_vx20, delta_deg, index):
    e = roots_vx20[delta_deg][index]
    A, B = jacobians(model, e.x, e.u)
    np.testing.assert_array_equal(A, e.A)
    h_x = 1e-4 * np.maximum(1.0, np.abs(e.x))
    h_u = 1e-4 * np.maximum(1.0, np.abs(e.u))
    A_fd = _central_differences(lambda x: model.rates(x, e.u), e.x, h_x)
    B_fd = _central_differences(lambda u: model.rates(e.x, u), e.u, h_u)
    # Central differences with h = 1e-4 * scale: truncation O(h^2) ~ 1e-8 and rounding
    # eps/h ~ 1e-12, relative to the largest entry (measured ~1e-11 for A, ~1e-8 for B).
    # 1e-6 leaves margin yet catches any wrong entry (a sign error or a missing term is O(1e-3) or more).
    assert np.max(np.abs(A - A_fd)) <= 1e-6 * np.max(np.abs(A))
    assert np.max(np.abs(B - B_fd)) <= 1e-6 * np.max(np.abs(B))


@pytest.mark.parametrize(
    "eigs, kind",
    [
        ([-1.0, -2.0, -3.0], "stable"),
        ([-1 + 2j, -1 - 2j, -0.5], "stable"),
        ([1.0, 2.0, 3.0], "unstable"),
        ([0.5 + 1j, 0.5 - 1j, 2.0], "unstable"),
        ([-1.0, 2.0, -3.0], "saddle"),
        ([0.3 + 4j, 0.3 - 4j, -1.0], "saddle"),
        ([1e-12, -1.0, -1.0], "saddle"),  # a zero eigenvalue is neither stable nor unstable
        ([-1e-12, 1.0, 1.0], "saddle"),
    ],
)
def test_classify(eigs, kind):
    assert classify(eigs) == kind


def test_find_equilibrium_unique_kind_and_nearest(model):
    ref = find_equilibrium(model, -10 * DEG, 20.0)
    assert ref.kind == "saddle"
    assert find_equilibrium(model, 0.0, 20.0, kind="stable").kind == "stable"
    right = find_equilibrium(model, 0.0, 20.0, near=[2.0, -0.3])
    assert right.x[0] > 2.0


def test_find_equilibrium_raises_on_ambiguity(model):
    with pytest.raises(ValueError, match="3 equilibria"):
        find_equilibrium(model, 0.0, 20.0)
    with pytest.raises(ValueError, match="2 equilibria"):
        find_equilibrium(model, 0.0, 20.0, kind="saddle")


def test_find_equilibrium_raises_when_none_is_left(model):
    with pytest.raises(ValueError, match="no equilibrium of kind stable"):
        find_equilibrium(model, -10 * DEG, 20.0, kind="stable")


@pytest.mark.parametrize("vx", [45.0, 40.5])
def test_speed_outside_the_state_box_raises(model, vx):
    with pytest.raises(ValueError, match=rf"v_x = {vx!r} m/s is outside the state box"):
        find_equilibrium(model, -10 * DEG, vx)


@pytest.mark.parametrize("vx", [0.0, -5.0])
def test_non_positive_speed_raises(model, vx):
    with pytest.raises(ValueError, match=r"must be > 0"):
        find_equilibria(model, 0.0, vx)


def test_non_finite_steering_raises(model):
    with pytest.raises(ValueError, match="not finite"):
        find_equilibria(model, float("nan"), 20.0)


@pytest.mark.parametrize("value", ["invertable", "Invertible", "", None, 1])
def test_front_branch_typo_raises_listing_the_choices(model, value):
    # before: any value but "invertible" silently meant "any"
    message = r"front_branch must be one of \('invertible', 'any'\), got " + re.escape(repr(value))
    with pytest.raises(ValueError, match=message):
        find_equilibria(model, -10 * DEG, 20.0, front_branch=value)
    with pytest.raises(ValueError, match=message):
        find_equilibrium(model, -10 * DEG, 20.0, front_branch=value)


@pytest.mark.parametrize("name, value", [("inputs", "admissable"), ("inputs", None), ("kind", "sadle")])
def test_inputs_and_kind_typos_raise_listing_the_choices(model, name, value):
    with pytest.raises(ValueError, match=rf"{name} must be one of \(.*\), got {re.escape(repr(value))}"):
        find_equilibrium(model, -10 * DEG, 20.0, **{name: value})


@pytest.mark.parametrize("grid", [(1, 50), (50,), (50, 50, 50), (10.5, 10), (True, 10), 100, "ab", None])
def test_bad_grid_raises_naming_it(model, grid):
    with pytest.raises(
        ValueError, match=r"grid must be two integers >= 2 \(n_vy, n_gamma\), got " + re.escape(repr(grid))
    ):
        find_equilibria(model, 0.0, 20.0, grid=grid)


@pytest.mark.parametrize("tol", [0.0, -1e-9, float("nan"), float("inf"), "1e-9", None, True])
def test_bad_tolerance_raises_naming_it(model, tol):
    with pytest.raises(ValueError, match=r"tol must be a finite number > 0 .*, got " + re.escape(repr(tol))):
        find_equilibria(model, 0.0, 20.0, tol=tol)


def test_grid_as_list_or_numpy_integers_is_accepted(model):
    a = find_equilibria(model, 0.0, 20.0, grid=[121, np.int64(61)])
    b = find_equilibria(model, 0.0, 20.0, grid=(121, 61))
    assert [e.kind for e in a] == [e.kind for e in b] == ["saddle", "stable", "saddle"]


def test_a_smaller_box_finds_fewer_roots(model):
    box = Box([-1.0, -0.2, 0.0], [1.0, 0.2, 40.0], ["v_y", "gamma", "v_x"])
    eqs = find_equilibria(model, 0.0, 20.0, box=box)
    assert [e.kind for e in eqs] == ["stable"]


# -------------------------------------------------------------- transformed system
def test_transformed_system_at_the_reference(model, roots_vx20):
    e = roots_vx20[-10][0]
    sys = TransformedSystem.from_equilibrium(model, e)
    np.testing.assert_allclose(sys.step(np.zeros(3), np.zeros(2)), 0.0, atol=1e-12)  # f~(0, 0) = 0, (A1)
    A_hat, B_hat = sys.linearize()
    assert A_hat.shape == (3, 3) and B_hat.shape == (3, 2)


def test_transformed_system_rejects_a_non_equilibrium(model):
    # the paper's printed (36) is not a root of (1) with Table 1 parameters
    with pytest.raises(ValueError, match="not an equilibrium"):
        TransformedSystem(model, [-5.1, 0.3, 20.0], [5879.9, 1970.4])


def test_transformed_system_rejects_a_reference_outside_the_sets(model):
    with pytest.raises(ValueError, match="outside the set"):
        TransformedSystem(model, [-5.1, 1.3, 20.0], [5879.9, 1970.4])
    with pytest.raises(ValueError, match="outside the set"):
        TransformedSystem(model, [-5.1, 0.3, 20.0], [9000.0, 1970.4])


@pytest.mark.parametrize("rear_limit", ["none", "scale", "clip"])
@pytest.mark.parametrize(
    "x_printed, u_printed, half_unit",
    [((-5.1, 0.3, 20.0), (5879.9, 1970.4), 0.05), ((-7.62, 0.20, 30.0), (5749.1, 2176.9), 0.005)],
    ids=["eq36", "eq43"],
)
def test_printed_references_are_not_equilibria(rear_limit, x_printed, u_printed, half_unit):
    # The reproduction report explains the gap to (36) and (43) by this: no state that rounds to the
    # printed x_ref (v_x fixed), with u_ref within its printed 0.05 N, is a root of (6) with Table 1
    # parameters.  Bounded least squares from four starts; the smallest |F| found is ~0.04 for (36)
    # and ~0.06 for (43) (also with 25 starts and tight tolerances), against 1e-9 for a true root,
    # so 0.01 separates the two cases safely.
    from scipy.optimize import least_squares

    m = VehicleModel(PAPER_PARAMS, rear_limit=rear_limit)
    lo = [x_printed[0] - half_unit, x_printed[1] - half_unit, u_printed[0] - 0.05, u_printed[1] - 0.05]
    hi = [x_printed[0] + half_unit, x_printed[1] + half_unit, u_printed[0] + 0.05, u_printed[1] + 0.05]

    def residual(z):
        return m.rates(np.array([z[0], z[1], x_printed[2]]), np.array([z[2], z[3]]))

    best = np.inf
    for s in (0.25, 0.75):
        for t in (0.25, 0.75):
            z0 = [lo[0] + s * (hi[0] - lo[0]), lo[1] + t * (hi[1] - lo[1]), *u_printed]
            sol = least_squares(residual, z0, bounds=(lo, hi), x_scale=[1.0, 0.1, 1e3, 1e3], max_nfev=200)
            best = min(best, float(np.linalg.norm(residual(sol.x))))
    assert best > 0.01
