"""Offset-free MPC: tracked outputs, the disturbance observer, the steady-state target and the wrapper.

The wrapper is tested around a minimal inner controller written here, an LQR around the target
du = du_s + K (dx - dx_s) saturated at Delta U, so that these tests do not depend on the NMPC's or the
Koopman-MPC's own target support.
"""

from __future__ import annotations

from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

from drift.control.base import ControlResult, Target
from drift.control.nmpc import require_target
from drift.control.offset_free import (
    DRIFT_TRACKED,
    ObserverTuning,
    OffsetFreeMPC,
    TargetMargin,
    TargetSettings,
    tightened_alpha,
)
from drift.control.offset_free.gain import augmented_model, design_observer_gain, detectability
from drift.control.offset_free.margin import tightened_boxes
from drift.control.offset_free.observer import DisturbanceObserver
from drift.control.offset_free.outputs import require_tracked, tracked_outputs
from drift.control.offset_free.target import TARGET_FLAGS, SteadyStateTarget
from drift.control.terminal import alpha_input_set, alpha_state_set, lqr_terminal
from drift.errors import DomainError
from drift.koopman.offset_free import koopman_offset_free
from drift.scenarios import KOOPMAN_DX0, KOOPMAN_REFERENCE, NMPC_DX0, PAPER_KAPPA, PAPER_Q, PAPER_R, reference_system
from drift.simulation import perturbed_plant, simulate
from drift.vehicle.constraints import Box

D_TRUE = np.array([0.002, -0.001, 0.003])
"""A constant additive disturbance (m/s, rad/s, m/s per sample), of the size a friction change of 0.05 makes."""


class TargetLQR:
    """du = du_s + K (dx - dx_s), saturated at the input box: an LQR around the target."""

    def __init__(self, K: np.ndarray, box: Box) -> None:
        self.K, self.box, self.resets, self.targets = K, box, 0, []

    def reset(self) -> None:
        self.resets += 1
        self.targets = []

    def solve(self, dx: np.ndarray, target: Target | None = None) -> ControlResult:
        t = Target() if target is None else target
        self.targets.append(t)
        du = np.clip(t.du + self.K @ (dx - t.dx), self.box.lb, self.box.ub)
        return ControlResult(du=du, success=True, status="lqr", solve_time=0.0)


@pytest.fixture(scope="module")
def system(nmpc_system):
    """The transformed system at the NMPC reference (36)."""
    return nmpc_system


@pytest.fixture(scope="module")
def terminal(nmpc_terminal):
    """The LQR terminal ingredients at (36) with the paper's weights."""
    return nmpc_terminal


@pytest.fixture(scope="module")
def gain_K(nmpc_terminal):
    """The LQR gain K of (40) (N s/m, N s/rad, N s/m)."""
    return nmpc_terminal.K


def _relative_output_error(system, dx: np.ndarray) -> np.ndarray:
    """|h(x) - h(x_ref)| / |h(x_ref)| of (beta, gamma), computed here by hand: (n, 2)."""
    x = system.x_ref + dx
    y = np.stack([np.arctan(x[:, 0] / x[:, 2]), x[:, 1]], axis=-1)
    y_ref = np.array([np.arctan(system.x_ref[0] / system.x_ref[2]), system.x_ref[1]])
    return np.abs(y - y_ref) / np.abs(y_ref)


# ------------------------------------------------------------------ tracked outputs
def test_tracked_outputs_match_hand_values():
    x = np.array([-5.0, 0.3, 20.0])
    beta = np.arctan(-0.25)  # -0.2449786631 rad
    assert tracked_outputs(x) == pytest.approx([beta, 0.3], abs=1e-15)
    assert tracked_outputs(x, ("vx", "vy")) == pytest.approx([20.0, -5.0])
    assert tracked_outputs(x, ("gamma", "beta")) == pytest.approx([0.3, beta], abs=1e-15)
    xs = np.array([[[-5.0, 0.3, 20.0], [3.0, -0.1, 3.0]]] * 4)  # (4, 2, 3)
    out = tracked_outputs(xs, ("beta", "vx"))
    assert out.shape == (4, 2, 2)
    assert out[0, 1] == pytest.approx([np.pi / 4, 3.0])


def test_tracked_outputs_casadi_agrees_with_numpy():
    z = ca.SX.sym("x", 3)
    f = ca.Function("h", [z], [tracked_outputs(z, DRIFT_TRACKED)])
    x = np.array([-7.5, 0.21, 30.0])
    assert np.array(f(x).full()).ravel() == pytest.approx(tracked_outputs(x), abs=1e-15)


@pytest.mark.parametrize("bad", ["beta", ("beta",), ("beta", "beta"), ("beta", "gamma", "vx"), ("beta", "yaw"), 3])
def test_tracked_names_are_checked(bad):
    with pytest.raises(ValueError, match="tracked output"):
        require_tracked(bad)


def test_beta_needs_positive_vx_and_states_need_three_components():
    with pytest.raises(DomainError, match="v_x > 0"):
        tracked_outputs(np.array([1.0, 0.1, 0.0]))
    assert tracked_outputs(np.array([1.0, 0.1, 0.0]), ("vy", "gamma")) == pytest.approx([1.0, 0.1])
    with pytest.raises(ValueError, match="last dimension 3"):
        tracked_outputs(np.zeros(2))


# ------------------------------------------------------------------ observer design
def test_default_augmented_model_is_detectable_for_any_A(rng):
    for _ in range(5):
        A = rng.normal(size=(3, 3)) * 2
        test = detectability(A)
        assert test.detectable and test.rank == 6 and test.required == 6


def test_too_few_measurements_are_not_detectable(system):
    A, _ = system.linearize()
    C = np.array([[1.0, 0.0, 0.0]])  # v_y only: 1 output cannot see 3 disturbances
    test = detectability(A, C)
    assert not test.detectable and test.rank < 6
    with pytest.raises(ValueError, match="not detectable.*rank"):
        design_observer_gain(A, C=C)


def test_an_unseen_unstable_mode_is_reported():
    A = np.diag([1.1, 0.5, 0.5])
    C = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])  # the unstable first state is not measured
    B_d = np.array([[0.0], [1.0], [0.0]])
    test = detectability(A, C, B_d)
    assert test.rank == test.required == 4  # the rank condition holds ...
    assert test.undetectable_modes == pytest.approx((1.1,))  # ... but (A, C) is not detectable
    assert not test.detectable
    with pytest.raises(ValueError, match="not detectable.*1.1"):
        design_observer_gain(A, C=C, B_d=B_d)


def test_kalman_gain_is_dlqes_and_stabilizes_the_error(system):
    import control

    A, _ = system.linearize()
    tuning = ObserverTuning()
    gain = design_observer_gain(A, tuning)
    A_aug = np.block([[A, np.eye(3)], [np.zeros((3, 3)), np.eye(3)]])
    C_aug = np.hstack([np.eye(3), np.zeros((3, 3))])
    QN = np.diag(np.r_[tuning.state_std, tuning.disturbance_std] ** 2)
    RN = np.diag(np.array(tuning.measurement_std) ** 2)
    L, P, E = control.dlqe(A_aug, np.eye(6), C_aug, QN, RN)
    assert np.allclose(gain.A_aug, A_aug) and np.allclose(gain.C_aug, C_aug)
    assert np.allclose(gain.L, L, rtol=1e-10, atol=1e-14)
    assert np.allclose(A_aug @ gain.L_filter, L, rtol=1e-8, atol=1e-14)  # the filter form of the same filter
    rho = gain.spectral_radius
    assert rho < 1 and rho == pytest.approx(np.max(np.abs(E)), rel=1e-8)
    assert rho == pytest.approx(np.max(np.abs(np.linalg.eigvals(A_aug - L @ C_aug))), rel=1e-8)
    assert 0.9 < rho < 0.99  # the documented design point: a time constant of about 0.2 s


def test_augmented_model_checks_shapes():
    with pytest.raises(ValueError, match="A must have shape"):
        augmented_model(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="C must have shape"):
        augmented_model(np.eye(3), C=np.eye(2))
    with pytest.raises(ValueError, match="B_d must have shape"):
        augmented_model(np.eye(3), B_d=np.eye(2))


@pytest.mark.parametrize(
    "kwargs",
    [
        {"measurement_std": (0.05, 0.0, 0.05)},
        {"state_std": (-1e-3, 0.0, 0.0)},
        {"disturbance_std": (0.0, 1e-5, 1e-4)},
        {"disturbance_std": (1e-4, 1e-5)},
        {"measurement_std": (0.05, np.nan, 0.05)},
    ],
)
def test_observer_tuning_is_validated(kwargs):
    with pytest.raises(ValueError, match="ObserverTuning|must be"):
        ObserverTuning(**kwargs)


# ------------------------------------------------------------------ observer
def test_disturbance_estimate_converges_on_the_nominal_system(system, gain_K):
    """dx+ = f(dx, du) + d_true: the observer on f itself recovers d_true (the inputs are the LQR's)."""
    obs = DisturbanceObserver.from_system(system)
    dx, du, errors = np.array([0.3, -0.05, 0.5]), None, []
    for _ in range(400):
        est = obs.update(dx, du)
        errors.append(np.max(np.abs(est.d - D_TRUE)))
        du = gain_K @ dx
        dx = system.step(dx, du) + D_TRUE
    assert errors[0] == pytest.approx(np.max(np.abs(D_TRUE)))  # d^ starts at 0
    assert errors[100] < 0.1 * errors[0]
    assert errors[-1] < 1e-9  # exact model, constant d: the error decays like rho^k (rho ~ 0.955)
    assert est.disturbance == pytest.approx(est.d)  # B_d = I


def test_disturbance_estimate_on_a_linear_model():
    A = np.array([[0.99, 0.02, 0.0], [0.0, 0.98, 0.01], [0.0, 0.0, 0.999]])
    B = np.array([[1e-4, 0.0], [0.0, 2e-5], [1e-5, 1e-4]])
    obs = DisturbanceObserver.from_linear(A, B)
    dx, du = np.zeros(3), np.array([10.0, -20.0])
    est = obs.update(dx)
    for _ in range(500):
        dx = A @ dx + B @ du + D_TRUE
        est = obs.update(dx, du)
    # the error decays like rho^k: rho^500 ~ 7e-7 of the initial error |D_TRUE| for this A (rho = 0.972)
    bound = 10 * obs.gain.spectral_radius**500 * np.max(np.abs(D_TRUE))
    assert np.max(np.abs(est.d - D_TRUE)) < bound < 1e-7
    assert np.max(np.abs(est.dx - dx)) < bound / (1 - obs.gain.spectral_radius)  # d^ errors summed over ~1/(1-rho)


def test_observer_from_a_casadi_step_is_the_systems(system):
    """from_step(system.casadi_step) is the observer of from_system: the same gain, the same predictions."""
    a, b = DisturbanceObserver.from_system(system), DisturbanceObserver.from_step(system.casadi_step)
    assert np.allclose(a.gain.L_filter, b.gain.L_filter, rtol=1e-9, atol=1e-15)
    dx, du = np.array([0.4, -0.03, 1.0]), np.array([120.0, -80.0])
    assert a.predict(dx, du) == pytest.approx(b.predict(dx, du), abs=1e-12)
    with pytest.raises(ValueError, match="casadi.Function"):
        x = ca.SX.sym("x", 3)
        DisturbanceObserver.from_step(ca.Function("g", [x], [x]))  # no input argument


def test_observer_needs_the_previous_input_and_resets(system):
    obs = DisturbanceObserver.from_system(system)
    first = obs.update(np.array([0.1, 0.0, 0.2]))
    assert first.dx == pytest.approx([0.1, 0.0, 0.2]) and not np.any(first.d)
    with pytest.raises(ValueError, match="du_prev"):
        obs.update(np.zeros(3))
    with pytest.raises(ValueError, match="measurement y"):
        obs.update(np.zeros(2), np.zeros(2))
    obs.reset()
    again = obs.update(np.array([0.3, 0.0, 0.0]))  # the first measurement again: no du_prev, d^ = 0
    assert again.dx == pytest.approx([0.3, 0.0, 0.0]) and not np.any(again.d)


# ------------------------------------------------------------------ steady-state target
def test_target_is_a_true_steady_state_with_the_outputs_held(system):
    solver = SteadyStateTarget.from_system(system)
    sol = solver.solve(D_TRUE)
    assert sol.accepted and sol.converged and sol.residual <= 1e-10 and 1 <= sol.iterations <= 10
    dx_s, du_s = sol.target.dx, sol.target.du
    # the 5 equations, checked independently of the solver: the NumPy map of (15), beta by hand
    assert np.max(np.abs(system.step(dx_s, du_s) + D_TRUE - dx_s)) < 1e-10
    x, x_ref = system.x_ref + dx_s, system.x_ref
    assert np.arctan(x[0] / x[2]) == pytest.approx(np.arctan(x_ref[0] / x_ref[2]), abs=1e-10)
    assert x[1] == pytest.approx(x_ref[1], abs=1e-10)
    assert abs(dx_s[2]) > 0.1  # v_x is the coordinate given up
    assert sol.target.d == pytest.approx(D_TRUE) and solver.previous is sol.target
    # warm start: the same disturbance again needs no iteration
    assert solver.solve(D_TRUE).iterations == 0


def test_target_without_disturbance_is_the_reference(system):
    sol = SteadyStateTarget.from_system(system).solve(np.zeros(3))
    assert sol.accepted and sol.target.is_zero and sol.iterations == 0


def test_target_of_a_linear_model(system):
    A, B = system.linearize()
    solver = SteadyStateTarget.from_linear(A, B, system.x_ref, system.state_set, system.input_set, ("vy", "gamma"))
    sol = solver.solve(D_TRUE)
    assert sol.accepted
    dx_s, du_s = sol.target.dx, sol.target.du
    assert np.max(np.abs(A @ dx_s + B @ du_s + D_TRUE - dx_s)) < 1e-10
    assert dx_s[:2] == pytest.approx([0.0, 0.0], abs=1e-12)  # v_y and gamma held
    assert sol.converged and sol.residual <= 1e-10


def test_rejected_targets_keep_the_previous_one_and_say_why(system):
    solver = SteadyStateTarget.from_system(system)
    good = solver.solve(D_TRUE).target
    # a yaw disturbance of 0.05 rad/s per sample (5 rad/s^2) cannot be balanced inside Delta X, Delta U
    bad = solver.solve(np.array([0.0, 0.05, 0.0]))
    assert not bad.accepted and bad.target is good and solver.previous is good
    assert set(bad.flags) & {"not_converged", "outside_state_set", "outside_input_set"}
    assert "target kept" in bad.text
    capped = SteadyStateTarget.from_system(system, settings=TargetSettings(max_iter=1, tol=1e-14))
    sol = capped.solve(D_TRUE)
    assert sol.flags == ("not_converged",) and sol.target.is_zero and sol.iterations == 1


def test_a_target_outside_the_margin_is_flagged(system):
    margin = TargetMargin(x=(1e-3, 1e-3, 1e-3), u=(1.0, 1.0))
    sol = SteadyStateTarget.from_system(system, settings=TargetSettings(margin=margin)).solve(D_TRUE)
    assert sol.converged and sol.flags == ("outside_margin",) and sol.target.is_zero
    wide = TargetMargin(x=(5.0, 0.5, 5.0), u=(3000.0, 3000.0))
    assert SteadyStateTarget.from_system(system, settings=TargetSettings(margin=wide)).solve(D_TRUE).accepted


def test_target_solver_checks_its_arguments(system):
    A, _ = system.linearize()
    with pytest.raises(ValueError, match="singular"):  # no input acts: no output can be held
        SteadyStateTarget.from_linear(A, np.zeros((3, 2)), system.x_ref, system.state_set, system.input_set)
    with pytest.raises(ValueError, match="casadi.Function"):
        SteadyStateTarget(lambda dx, du: dx, system.x_ref, system.state_set, system.input_set)
    with pytest.raises(ValueError, match="tracked output"):
        SteadyStateTarget.from_system(system, ("beta", "beta"))
    with pytest.raises(ValueError, match="disturbance d"):
        SteadyStateTarget.from_system(system).solve(np.zeros(2))
    with pytest.raises(ValueError, match="tol"):
        TargetSettings(tol=0.0)
    with pytest.raises(ValueError, match="max_iter"):
        TargetSettings(max_iter=0)
    with pytest.raises(ValueError, match="margin"):
        TargetSettings(margin=(1.0, 1.0))
    with pytest.raises(ValueError, match="TargetMargin.u"):
        TargetMargin(x=(1.0, 1.0, 1.0), u=(0.0, 1.0))


# ------------------------------------------------------------------ margins and the terminal level
def test_tightened_alpha_is_the_closed_form_on_the_shrunk_boxes(system, terminal):
    margin = TargetMargin(x=(1.0, 0.1, 1.0), u=(300.0, 300.0))
    t = tightened_alpha(terminal.P, terminal.K, system.state_set, system.input_set, margin, alpha=13433.0)
    hx = np.minimum(-system.state_set.lb, system.state_set.ub) - np.array(margin.x)
    hu = np.minimum(-system.input_set.lb, system.input_set.ub) - np.array(margin.u)
    assert t.alpha_state == pytest.approx(alpha_state_set(terminal.P, Box(-hx, hx, "abc")))
    assert t.alpha_input == pytest.approx(alpha_input_set(terminal.P, terminal.K, Box(-hu, hu, "ab")))
    assert t.alpha == min(t.alpha_state, t.alpha_input, 13433.0)
    full = alpha_input_set(terminal.P, terminal.K, system.input_set.symmetric())
    assert t.alpha_input < full  # tightening shrinks the level
    xs, us = tightened_boxes(system.state_set, system.input_set, margin)
    assert xs.ub == pytest.approx(hx) and us.ub == pytest.approx(hu)
    with pytest.raises(ValueError, match="input margin"):
        tightened_boxes(system.state_set, system.input_set, TargetMargin(x=(1.0, 0.1, 1.0), u=(1e5, 1.0)))
    with pytest.raises(ValueError, match="alpha"):
        tightened_alpha(terminal.P, terminal.K, system.state_set, system.input_set, margin, alpha=0.0)


# ------------------------------------------------------------------ the closed loop
@pytest.fixture(scope="module")
def mu_runs(system, gain_K):
    """Offset-free and plain LQR on the plant with mu - 0.05, 500 samples (5 s) from Delta x_0 of Section 4.1."""
    plant = perturbed_plant(system, d_mu=-0.05)
    ofc = OffsetFreeMPC.from_system(system, TargetLQR(gain_K, system.input_set))
    with_of = simulate(system, ofc, NMPC_DX0, 500, plant=plant)
    plain = simulate(system, TargetLQR(gain_K, system.input_set), NMPC_DX0, 500, plant=plant)
    return SimpleNamespace(plant=plant, controller=ofc, offset_free=with_of, plain=plain)


def test_offset_free_action_removes_the_offset_that_the_lqr_keeps(system, mu_runs):
    of, plain = mu_runs.offset_free, mu_runs.plain
    assert not of.terminated and not plain.terminated
    err_of = _relative_output_error(system, of.dx)[-50:]
    err_plain = _relative_output_error(system, plain.dx)[-50:]
    assert np.max(err_of) < 0.005  # beta and gamma within 0.5 % of the reference
    assert np.min(err_plain[:, 0]) > 0.02 and np.min(err_plain[:, 1]) > 0.05  # 3.7 % and 7.5 % offsets
    assert np.all(of.step_success) and not any("target kept" in s for s in of.status)


def test_the_disturbance_estimate_explains_the_plant(system, mu_runs):
    """At the settled point, d^ is the one-step mismatch of the plant and the nominal model."""
    of, h = mu_runs.offset_free, mu_runs.controller.history
    x, u = system.x_ref + of.dx[-2], system.u_ref + of.du_applied[-1]
    mismatch = mu_runs.plant.model.step(x, u, system.Ts) - system.model.step(x, u, system.Ts)
    assert h.d_hat[-1] == pytest.approx(mismatch, abs=1e-6)
    assert h.d_hat.shape == (500, 3) and h.target_du.shape == (500, 2) and h.flags.shape == (500, len(TARGET_FLAGS))
    assert h.flagged_steps == 0 and np.all(h.accepted) and np.max(h.residual) <= 1e-10
    assert h.target_dx[-1] == pytest.approx(of.dx[-1], abs=5e-3)  # the loop settles on the target


def test_reset_forgets_everything_and_the_run_repeats(system, gain_K, mu_runs):
    inner = TargetLQR(gain_K, system.input_set)
    ofc = OffsetFreeMPC.from_system(system, inner)
    first = simulate(system, ofc, NMPC_DX0, 150, plant=mu_runs.plant)
    d_first = ofc.history.d_hat
    again = simulate(system, ofc, NMPC_DX0, 150, plant=mu_runs.plant)  # simulate calls reset()
    assert inner.resets >= 2 and len(ofc.history.d_hat) == 150
    assert np.array_equal(again.dx, first.dx) and np.array_equal(ofc.history.d_hat, d_first)
    assert inner.targets[0].is_zero  # d^ = 0 and the reference target at the first step after reset
    ofc.reset()
    assert ofc.history.d_hat.shape == (0, 3) and ofc.history.accepted.shape == (0,)
    assert not np.any(ofc.observer.update(np.zeros(3)).d)  # the observer starts again: no du_prev, d^ = 0


def test_an_impossible_margin_flags_every_moved_target(system, gain_K):
    margin = TargetMargin(x=(1e-6, 1e-6, 1e-6), u=(1e-3, 1e-3))
    ofc = OffsetFreeMPC.from_system(system, TargetLQR(gain_K, system.input_set), settings=TargetSettings(margin=margin))
    run = simulate(system, ofc, NMPC_DX0, 60, plant=perturbed_plant(system, d_mu=-0.05))
    h = ofc.history
    assert h.flagged_steps >= 55 and np.all(h.flags[~h.accepted, TARGET_FLAGS.index("outside_margin")])
    assert np.all(h.target_dx == 0) and np.all(h.target_du == 0)  # the reference target is kept
    assert sum("target kept: outside_margin" in s for s in run.status) == h.flagged_steps


def test_offset_free_with_a_linear_prediction_model():
    """The Koopman constructor with (A, B) of the linearization at (43) standing in for (A_D, B_D)."""
    koop = reference_system(KOOPMAN_REFERENCE)
    A, B = koop.linearize()
    K = lqr_terminal(A, B, PAPER_Q, PAPER_R, PAPER_KAPPA).K
    design = SimpleNamespace(
        dmdc=SimpleNamespace(A_D=A, B_D=B), system=koop, state_set=koop.state_set, input_set=koop.input_set
    )
    ofc = koopman_offset_free(design, inner=TargetLQR(K, koop.input_set))
    run = simulate(koop, ofc, KOOPMAN_DX0, 500, plant=perturbed_plant(koop, d_mu=-0.05))
    assert not run.terminated and ofc.history.flagged_steps == 0
    assert np.max(_relative_output_error(koop, run.dx)[-50:]) < 0.005


def test_the_wrapper_can_use_the_mpcs_own_prediction_map(system, gain_K, mu_runs):
    ofc = OffsetFreeMPC.from_system(system, TargetLQR(gain_K, system.input_set), step=system.casadi_step)
    run = simulate(system, ofc, NMPC_DX0, 100, plant=mu_runs.plant)
    assert np.allclose(run.dx, mu_runs.offset_free.dx[:101], atol=1e-9)  # rk4: the same map as system.step


def test_wrapper_arguments(system, gain_K):
    A, _ = system.linearize()
    partial = DisturbanceObserver(system.step, design_observer_gain(A, C=np.diag([1.0, 1.0, 2.0])))
    with pytest.raises(ValueError, match="full state"):
        OffsetFreeMPC(TargetLQR(gain_K, system.input_set), partial, SteadyStateTarget.from_system(system))
    ofc = OffsetFreeMPC.from_system(system, TargetLQR(gain_K, system.input_set), tracked=("vy", "gamma"))
    assert ofc.tracked == ("vy", "gamma")
    with pytest.raises(ValueError, match="state deviation"):
        ofc.solve(np.zeros(2))


def test_the_shared_zero_target_cannot_be_changed():
    zero = require_target(None)
    assert zero is require_target(None) and zero.is_zero  # one instance, the paper's problem
    np.testing.assert_array_equal(zero.vector, np.zeros(8))
    for v in (zero.dx, zero.du, zero.d):
        with pytest.raises(ValueError, match="read-only"):
            v[0] = 1.0
    t = Target(dx=np.ones(3))
    assert require_target(t) is t
    with pytest.raises(ValueError, match="Target or None"):
        require_target("zero")
