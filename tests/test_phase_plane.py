"""Tests of drift.vehicle.phase_plane (Section 2.2, Fig. 3)."""

from __future__ import annotations

import numpy as np
import pytest

from drift.vehicle.equilibria import find_equilibria
from drift.vehicle.model import VehicleModel
from drift.vehicle.phase_plane import (
    frozen_fixed_point,
    phase_trajectories,
    plane_eigenvalues,
    stability_region,
)

MODEL = VehicleModel(rear_limit="clip")
VX = 20.0
D0 = 0.0
D2 = np.deg2rad(2.0)
DM10 = np.deg2rad(-10.0)


@pytest.fixture(scope="module")
def region_0():
    # A coarse grid keeps the test fast; 41 x 41 puts a node within 0.25 m/s / 0.025 rad/s of any point.
    return stability_region(MODEL, D0, VX, grid=(41, 41), t_final=4.0)


def _stable(delta):
    return [e for e in find_equilibria(MODEL, delta, VX) if e.kind == "stable"][0]


def test_stable_equilibrium_is_in_region(region_0):
    eq = region_0.equilibrium
    assert eq is not None and eq.kind == "stable"
    assert region_0.contains(eq.x[0], eq.x[1])
    assert 0.0 < region_0.area_fraction < 1.0


def test_region_agrees_with_an_independent_integration(region_0):
    # Every 5th grid node is integrated again with SciPy's adaptive RK45 (rtol 1e-9) on eq. (1) as typed from
    # the paper (tests/test_model.py), v_x frozen at 20 m/s and F_xr held as in the region.  A node is surely
    # inside if it comes within half of tol of the stable equilibrium by 0.9 t_final, surely outside if it
    # leaves X (12b) by then; the region (fixed-step RK4, dt = 0.02 s) must agree on those.  Nodes near the
    # separatrix, decided late, or starting on the boundary |gamma| = 1 rad/s of X are skipped.
    from scipy.integrate import solve_ivp

    from test_model import paper_car_rates

    reg, eq = region_0, region_0.equilibrium
    tol, t_final = reg.tol, reg.t_final

    def rhs(t, z):
        return paper_car_rates(np.array([z[0], z[1], VX]), reg.delta, reg.Fxr, "clip")[:2]

    def near(t, z):
        return max(abs(z[0] - eq.x[0]) / tol[0], abs(z[1] - eq.x[1]) / tol[1]) - 0.5

    def leaves(t, z):
        return max(abs(z[0]) / 20.0, abs(z[1]) / 1.0) - 1.0

    near.terminal = leaves.terminal = True
    inside, outside = [], []
    for i in range(0, len(reg.vy), 5):
        for j in range(0, len(reg.r), 5):
            if abs(reg.r[j]) >= 1.0:
                continue
            sol = solve_ivp(rhs, (0.0, t_final), [reg.vy[i], reg.r[j]], events=(near, leaves), rtol=1e-9, atol=1e-9)
            t_near, t_out = sol.t_events
            if t_near.size and t_near[0] <= 0.9 * t_final:
                inside.append(bool(reg.mask[i, j]))
            elif t_out.size and t_out[0] <= 0.9 * t_final:
                outside.append(bool(reg.mask[i, j]))
    assert len(inside) >= 20 and len(outside) >= 20  # both kinds are decided (measured: 37 and 24 of 63)
    assert all(inside) and not any(outside)


def test_far_point_is_not_in_region():
    reg = stability_region(MODEL, D2, VX, grid=(3, 3), box=_box(15.0, 15.0, 0.0, 0.0), t_final=4.0)
    assert not reg.mask.any()
    # the trajectory from v_y = 15 m/s spins out of X rather than lingering
    assert reg.left_fraction == 1.0


def _box(vy_lo, vy_hi, r_lo, r_hi):
    from drift.vehicle.constraints import Box

    return Box([vy_lo, r_lo], [vy_hi, r_hi], ["v_y", "gamma"])


@pytest.mark.parametrize("longitudinal", ["frozen", "free"])
@pytest.mark.parametrize("delta", [D0, D2, DM10])
def test_equilibria_are_fixed_points(delta, longitudinal):
    for eq in find_equilibria(MODEL, delta, VX):
        tr = phase_trajectories(
            MODEL, delta, VX, eq.x[None, :2], t_final=1.0, dt=0.01, Fxr=eq.u[1], longitudinal=longitudinal
        )
        # The root is polished to a residual < 1e-9; even the saddles (eigenvalue <= 4.2 1/s)
        # amplify it by at most e^4.2 ~ 70 over 1 s, far below 1e-6.
        assert not tr.left[0]
        assert np.max(np.abs(tr.states[:, 0, :] - eq.x)) < 1e-6


def test_vectorized_equals_looped():
    points = np.array([[-8.0, 0.5], [0.5, -0.2], [3.0, 0.9], [9.0, -0.9], [-2.0, 0.36]])
    for longitudinal in ("frozen", "free"):
        together = phase_trajectories(MODEL, D2, VX, points, t_final=1.5, dt=0.01, longitudinal=longitudinal)
        for j, z in enumerate(points):
            alone = phase_trajectories(MODEL, D2, VX, z, t_final=1.5, dt=0.01, longitudinal=longitudinal)
            # identical arithmetic per point; 1e-12 allows for SIMD reassociation only
            np.testing.assert_allclose(together.states[:, j, :], alone.states[:, 0, :], rtol=0, atol=1e-12)
            assert together.exit_step[j] == alone.exit_step[0]


def test_trajectories_stop_at_exit_and_stay_finite():
    tr = phase_trajectories(MODEL, D0, VX, np.array([[9.0, -0.9], [0.5, 0.0]]), t_final=5.0, dt=0.01)
    assert np.all(np.isfinite(tr.states))
    assert tr.left[0] and not tr.left[1]
    assert tr.exit_reason[0] in ("v_y", "gamma") and tr.exit_reason[1] == ""
    k = tr.exit_step[0]
    assert np.all(tr.states[k:, 0, :] == tr.states[k, 0, :])  # held after the exit, not integrated
    assert len(tr.trajectory(0)) == k + 1


def test_delta_minus_10_region_is_empty_and_says_why():
    reg = stability_region(MODEL, DM10, VX, grid=(11, 11), t_final=2.0)
    assert reg.equilibrium is None
    assert reg.empty and reg.area_fraction == 0.0
    assert "Empty region" in reg.notes and "stable" in reg.notes


def test_delta_minus_10_any_branch_has_plough_root():
    reg = stability_region(MODEL, DM10, VX, grid=(11, 11), t_final=10.0, front_branch="any")
    assert reg.equilibrium is not None
    assert abs(reg.equilibrium.front_slip) > np.deg2rad(7.0)  # past the front peak slip angle (6.96 deg)
    assert not reg.empty


def test_frozen_fixed_point_and_plane_eigenvalues():
    eq = _stable(D2)
    z = frozen_fixed_point(MODEL, D2, VX, eq.u[1], eq.x[:2] + [0.1, 0.01])
    np.testing.assert_allclose(z, eq.x[:2], atol=1e-8)  # root solver tolerance 1e-13 on the rates
    lam = plane_eigenvalues(MODEL, D2, eq.x, eq.u[1])
    assert lam.shape == (2,) and np.all(lam.real < 0)
    assert plane_eigenvalues(MODEL, D2, eq.x, eq.u[1], "free").shape == (3,)


@pytest.mark.parametrize(
    "kwargs, word",
    [
        (dict(t_final=0.0), "t_final"),
        (dict(t_final=-1.0), "t_final"),
        (dict(vx=0.0), "vx"),
        (dict(vx=-3.0), "vx"),
        (dict(grid=(1, 50)), "grid"),
        (dict(grid=(50,)), "grid"),
        (dict(dt=0.0), "dt"),
        (dict(longitudinal="loose"), "longitudinal"),
        (dict(tol=(0.0, 0.01)), "tol"),
        (dict(front_branch="invertable"), r"front_branch must be one of \('invertible', 'any'\), got 'invertable'"),
    ],
)
def test_stability_region_bad_input(kwargs, word):
    args = dict(model=MODEL, delta=D0, vx=VX, grid=(5, 5), t_final=1.0)
    args.update(kwargs)
    with pytest.raises(ValueError, match=word):
        stability_region(**args)


@pytest.mark.parametrize(
    "kwargs, word",
    [
        (dict(t_final=0.0), "t_final"),
        (dict(vx=0.0), "vx"),
        (dict(initial_states=np.zeros((2, 3))), "initial_states"),
        (dict(initial_states=np.array([[np.nan, 0.0]])), "initial_states"),
        (dict(Fxr=np.inf), "F_xr"),
    ],
)
def test_phase_trajectories_bad_input(kwargs, word):
    args = dict(model=MODEL, delta=D0, vx=VX, initial_states=np.zeros((1, 2)), t_final=1.0)
    args.update(kwargs)
    with pytest.raises(ValueError, match=word):
        phase_trajectories(**args)


def test_fig3_markers_follow_the_branches():
    from drift.plots.section2 import marker_group

    eqs = find_equilibria(MODEL, D0, VX)
    keys = [marker_group(e)[0] for e in eqs]
    # delta_f = 0: one stable equilibrium and the two mirror-image unstable ones, drawn blue and black
    assert sorted(keys) == ["gamma < 0", "gamma > 0", "stable"]
    assert [marker_group(e, "kind")[0] for e in eqs].count("stable") == 1
    with pytest.raises(ValueError, match="color_by"):
        marker_group(eqs[0], "colour")


def test_phase_plane_panel_draws(tmp_path):
    import matplotlib.pyplot as plt

    from drift.plots.section2 import figure_phase_portraits, plot_phase_portrait

    tr = phase_trajectories(MODEL, D2, VX, np.array([[0.5, 0.0], [9.0, -0.9]]), t_final=0.5)
    reg = stability_region(MODEL, D2, VX, grid=(5, 5), t_final=0.5)
    eqs = find_equilibria(MODEL, D2, VX)
    fig, ax = plt.subplots()
    assert plot_phase_portrait(tr, eqs, ax=ax, region=reg, window=(-10, 10, -1, 1)) is ax
    assert len(ax.lines) >= 2 + 1 + 3  # two trajectories, the initial dots, three equilibria
    plt.close(fig)
    fig = figure_phase_portraits([tr, tr], [eqs, eqs], [reg, None])
    assert len(fig.axes) == 2 and all(len(a.lines) >= 6 for a in fig.axes)
    plt.close(fig)
    with pytest.raises(ValueError, match="per panel"):
        figure_phase_portraits([tr], [eqs, eqs], [reg])


def test_region_with_a_given_drive_force_targets_the_planes_fixed_point():
    eq = _stable(D2)
    reg = stability_region(MODEL, D2, VX, grid=(9, 9), t_final=4.0, Fxr=eq.u[1] + 1500.0)
    z = frozen_fixed_point(MODEL, D2, VX, eq.u[1] + 1500.0, eq.x[:2])
    assert reg.Fxr == eq.u[1] + 1500.0
    assert f"({z[0]:.3f} m/s" in reg.notes
    assert not reg.empty
