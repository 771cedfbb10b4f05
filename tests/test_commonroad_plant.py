"""CommonRoad's STD model as a plant: state layout, RK4, actuator layer, replay, tire fit, steady drift.

The checks compare with the raw ``vehiclemodels`` functions (called here directly, not through drift),
so an error in the adapter shows up as a difference from the package that nobody here wrote.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import vehiclemodels.utils.tire_model as tire_model
from vehiclemodels.init_std import init_std
from vehiclemodels.parameters_vehicle2 import parameters_vehicle2
from vehiclemodels.vehicle_dynamics_std import vehicle_dynamics_std

from drift.control.base import ControlResult
from drift.plants import (
    STDPlant,
    fit_vehicle,
    measured_state,
    std_parameters,
    std_replay,
    std_state,
    std_steady_drift,
)
from drift.plants.actuator import ActuatorLayer
from drift.plants.effects import UNLIMITED_RATE, without_effect
from drift.plants.std import STD_STATES, longitudinal_forces, rear_longitudinal_force, std_rear_tire, std_step
from drift.simulation import simulate
from drift.vehicle.equilibria import find_equilibrium
from drift.vehicle.model import VehicleModel
from drift.vehicle.transformed import TransformedSystem

P = parameters_vehicle2()
REFERENCE = (math.radians(-30.0), 16.0)


@pytest.fixture(scope="module")
def car():
    return fit_vehicle(std_parameters())


@pytest.fixture(scope="module")
def system(car):
    model = VehicleModel(car.params)
    return TransformedSystem.from_equilibrium(model, find_equilibrium(model, *REFERENCE))


@pytest.fixture(scope="module")
def drift_state(system):
    vy, gamma, vx = system.x_ref
    return std_steady_drift(P, math.atan2(vy, vx), gamma, REFERENCE[0], math.hypot(vy, vx), 3.0)


def _rk4_by_hand(x, u, h, n):
    """Classical RK4 on the raw function, written independently of drift.plants."""
    x = list(map(float, x))
    for _ in range(n):
        k1 = vehicle_dynamics_std(list(x), list(u), P)
        k2 = vehicle_dynamics_std([a + h / 2 * b for a, b in zip(x, k1)], list(u), P)
        k3 = vehicle_dynamics_std([a + h / 2 * b for a, b in zip(x, k2)], list(u), P)
        k4 = vehicle_dynamics_std([a + h * b for a, b in zip(x, k3)], list(u), P)
        x = [a + h / 6 * (b1 + 2 * b2 + 2 * b3 + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]
    return np.array(x)


def test_state_layout_is_the_packages():
    # init_std appends the two wheel speeds to the 7 core states: 9 states in commonroad-vehicle-models 3.0.2
    x0 = init_std([0.0, 0.0, 0.05, 20.0, 0.1, 0.2, -0.3], P)
    assert len(x0) == len(STD_STATES) == 9
    x = std_state(measured_state(x0), x0[2], x0[7], x0[8], pose=(0.0, 0.0, 0.1))
    np.testing.assert_allclose(x, x0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(measured_state(x0), [20 * math.sin(-0.3), 0.2, 20 * math.cos(-0.3)], atol=1e-12)


def test_step_is_rk4_on_the_raw_function():
    x0 = np.array(init_std([0.0, 0.0, -0.4, 19.5, 0.0, 0.49, -0.61], P))
    x0[8] *= 1.4  # a spinning rear wheel
    u = [0.2, 3.3]
    # same arithmetic in the same order: equal to rounding
    np.testing.assert_allclose(std_step(x0, u, P, 0.01, 10), _rk4_by_hand(x0, u, 0.001, 10), rtol=1e-13, atol=1e-12)
    # 10 sub-steps are converged: against 80 sub-steps every state differs by < 1e-7 relative (the wheel
    # speeds, the stiffest states, by 4e-8 relative at this point)
    np.testing.assert_allclose(std_step(x0, u, P, 0.01, 10), std_step(x0, u, P, 0.01, 80), rtol=1e-7, atol=1e-9)


def test_step_rejects_bad_arguments():
    x0 = np.zeros(9)
    with pytest.raises(ValueError, match="n_sub"):
        std_step(x0, [0, 0], P, 0.01, 0)
    with pytest.raises(ValueError, match="Ts"):
        std_step(x0, [0, 0], P, 0.0)
    with pytest.raises(ValueError, match="9 components"):
        std_step(np.zeros(7), [0, 0], P)
    with pytest.raises(ValueError, match="effect"):
        without_effect(P, "aero")
    with pytest.raises(ValueError, match="vehicle"):
        std_parameters("parameters_vehicle9")


def test_effects_change_the_parameters_they_name():
    assert without_effect(P, "load_transfer").h_s == 0.0 and P.h_s > 0
    assert without_effect(P, "steering_rate_limit").steering.v_max == UNLIMITED_RATE
    q = without_effect(P, "combined_slip")
    # the combined-slip lateral force equals the pure-slip one once the weights are 1
    f0 = tire_model.formula_lateral(-0.4, 0, 5000.0, q.tire)
    comb = tire_model.formula_lateral_comb(-0.3, -0.4, 0, f0[1], 5000.0, f0[0], q.tire)
    assert comb == pytest.approx(f0[0], rel=1e-12)
    assert STDPlant(effects_off=("wheel_spin",)).n_sub == 100


def test_actuator_respects_the_limits(system):
    layer = ActuatorLayer(system.model, P, drive="direct")
    x = std_state(system.x_ref, -0.2, 50.0, 70.0)
    big = layer.command(x, system.u_ref + np.array([3000.0, 1e5]))
    assert big.rate_limited and big.acceleration_limited
    assert abs(big.u_std[0]) == pytest.approx(P.steering.v_max)
    assert big.u_std[1] == pytest.approx(P.longitudinal.a_max * P.longitudinal.v_switch / x[3])
    # a small change is met exactly: the steering angle at the end of the step is the inverse tire's
    x_ref = std_state(system.x_ref, float(system.model.steering(system.x_ref, system.u_ref)), 50.0, 70.0)
    small = layer.command(x_ref, system.u_ref + np.array([10.0, 0.0]))
    assert not small.rate_limited and not small.acceleration_limited
    assert x_ref[2] + small.u_std[0] * 0.01 == pytest.approx(small.delta_cmd, abs=1e-12)
    assert small.u_realized[0] == pytest.approx(system.u_ref[0] + 10.0, abs=1e-6)
    assert small.u_std[1] == pytest.approx(system.u_ref[1] / P.m)
    with pytest.raises(ValueError, match="finite"):
        layer.command(x_ref, [np.nan, 0.0])


def test_tire_fit_matches_the_pacejka_curve(car):
    # at camber 0 CommonRoad's B_y = p_ky1 / (p_cy1 p_dy1) and D_y = p_dy1 F_z: the fit must find them
    t = P.tire
    for fit in (car.front, car.rear):
        assert fit.B == pytest.approx(-t.p_ky1 / (t.p_cy1 * t.p_dy1), rel=2e-3)
        assert fit.C == pytest.approx(t.p_cy1, rel=2e-3)
        assert fit.mu == pytest.approx(t.p_dy1, rel=2e-3)
        # the Pacejka curvature E_y = -0.0075 is the only term (2) lacks: below 0.1 % of the peak
        assert fit.relative_max_error < 1e-3
    assert car.params.m == P.m and car.params.lf == P.a and car.params.lr == P.b and car.params.Iz == P.I_z


def test_steady_drift_is_a_root_of_the_raw_model(drift_state, system):
    d = drift_state
    rates = vehicle_dynamics_std(list(d.x), [0.0, d.acceleration], P)
    # residual of v, yaw rate, beta (SI/s) and the wheel speeds (rad/s^2)
    assert max(abs(rates[i]) for i in (3, 5, 6, 7, 8)) < 1e-6
    assert d.beta == pytest.approx(math.atan2(system.x_ref[0], system.x_ref[2]), abs=1e-12)
    assert abs(d.beta) > math.radians(20) and d.delta < 0 < d.x[5]  # large sideslip, counter-steer
    # held with its own input the STD stays there for 0.5 s (it is unstable, so not for long)
    xs = std_replay(d.x, np.tile(d.u, (50, 1)), P)
    assert abs(xs[-1, 6] - d.beta) < 1e-5


class _Hold:
    """Applies the reference input plus a fixed offset: a controller with a known answer."""

    def reset(self):
        pass

    def solve(self, dx):
        return ControlResult(du=np.array([20.0, -50.0]), success=True, status="fixed", solve_time=0.0)


def test_closed_loop_replays_to_its_final_state(system, drift_state):
    x0 = std_state(drift_state.state3 + np.array([-0.1, 0.01, -0.1]), drift_state.delta, *drift_state.x[7:9])
    run = simulate(system, _Hold(), x0, 30, plant=STDPlant())
    trace = run.trace
    assert trace.u_std.shape == (30, 2) and trace.x_std.shape == (31, 9) and trace.plant == STDPlant()
    np.testing.assert_allclose(run.dx, measured_state(trace.x_std) - system.x_ref, atol=1e-12)
    # the recorded inputs, rounded to 12 digits as results.json stores them, replay to x_final
    u = np.array([[float(f"{v:.12g}") for v in row] for row in trace.u_std])
    replay = _rk4_by_hand(x0, u[0], 0.001, 10)
    for row in u[1:]:
        replay = _rk4_by_hand(replay, row, 0.001, 10)
    np.testing.assert_allclose(replay, trace.x_std[-1], rtol=0, atol=1e-8)
    assert run.solver_failures == 0 and not run.terminated
    # the controller's input reached the STD through the actuator layer, step by step as recorded
    layer = STDPlant().actuator(system.model)
    for k in (0, 29):
        cmd = layer.command(trace.x_std[k], system.u_ref + run.du[k])
        np.testing.assert_array_equal(cmd.u_std, trace.u_std[k])
        np.testing.assert_array_equal(cmd.u_realized - system.u_ref, run.du_applied[k])
        assert trace.rear_force[k] == std_rear_tire(trace.x_std[k], cmd.u_std[1], P).Fx


def test_closed_loop_rejects_a_far_start(system, drift_state):
    far = std_state(drift_state.state3 + np.array([0.0, 5.0, 0.0]), drift_state.delta, *drift_state.x[7:9])
    with pytest.raises(ValueError, match="dx0"):
        simulate(system, _Hold(), far, 5, plant=STDPlant())
    with pytest.raises(ValueError, match="n_steps"):
        simulate(system, _Hold(), drift_state.x, 0, plant=STDPlant())
    with pytest.raises(ValueError, match="Ts"):
        simulate(system, _Hold(), drift_state.x, 5, plant=dataclasses.replace(STDPlant(), Ts=0.02))
    with pytest.raises(ValueError, match="9 finite"):
        simulate(system, _Hold(), drift_state.x[:7], 5, plant=STDPlant())
    with pytest.raises(ValueError, match="disturbance"):
        simulate(system, _Hold(), drift_state.x, 5, plant=STDPlant(), disturbance=lambda k: np.zeros(3))
    with pytest.raises(ValueError, match="drive"):
        STDPlant(drive="torque")


def test_a_run_that_leaves_the_domain_ends_with_a_finite_record(system, drift_state):
    brake = _Hold()
    brake.solve = lambda dx: ControlResult(du=np.array([0.0, -9000.0]), success=True, status="brake", solve_time=0.0)
    run = simulate(system, brake, drift_state.x, 400, plant=STDPlant(drive="direct"))
    n = len(run.du)
    assert run.terminated.startswith(f"plant left its domain at step {n}: x = [") and run.failed_steps == 1
    assert run.trace.x_std.shape == (n + 1, 9) and len(run.trace.rear_force) == n
    assert np.all(np.isfinite(run.trace.x_std)) and np.all(np.isfinite(run.dx))


def test_rear_tire_matches_the_raw_wheel_equation(drift_state):
    # the raw model's rear wheel: I_y_w domega_r/dt = -R_w F_xr + T_E (rear drive, T_se = 0), so the rear force
    # read off the package's own derivative must equal std_rear_tire's
    x = drift_state.x.copy()
    x[8] *= 1.1
    a = 2.5
    rates = vehicle_dynamics_std(list(x), [0.0, a], P)
    fx_raw = (P.m * P.R_w * a - P.I_y_w * rates[8]) / P.R_w
    assert std_rear_tire(x, a, P).Fx == pytest.approx(fx_raw, rel=1e-12)
    slips = np.linspace(-2.0, 2.0, 41)
    grid = longitudinal_forces(slips, -0.6, 5500.0, P)
    np.testing.assert_allclose(grid, [rear_longitudinal_force(s, -0.6, 5500.0, P) for s in slips], rtol=1e-12)


def _step_response(system, drift_state, drive, force, steps):
    """Apply a constant force command through the actuator layer on the raw STD; the STD's rear force per step."""
    layer = ActuatorLayer(system.model, P, drive=drive)
    x = drift_state.x.copy()
    out = []
    for _ in range(steps):
        cmd = layer.command(x, [system.u_ref[0], force])
        x = _rk4_by_hand(x, list(cmd.u_std), 0.001, 10)
        rates = vehicle_dynamics_std(list(x), [0.0, cmd.u_std[1]], P)  # the force the new wheel speed gives
        out.append((P.m * P.R_w * max(cmd.u_std[1], 0.0) - P.I_y_w * rates[8]) / P.R_w)
    return np.array(out), cmd


@pytest.mark.parametrize("force", [3000.0, 4000.0])
def test_traction_drive_realizes_a_force_step(system, drift_state, force):
    # from the STD drift (rear force 3627 N at slip -0.69), a step of the commanded F_xr: the traction drive
    # gives the rear force within 2 % after 50 ms (5 steps) on the raw STD, the direct drive does not
    traction, cmd = _step_response(system, drift_state, "traction", force, 8)
    assert not cmd.drive_limited
    assert np.all(np.abs(traction[4:] - force) < 0.02 * force)
    direct, _ = _step_response(system, drift_state, "direct", force, 8)
    assert abs(direct[4] - force) > 0.05 * force  # the wheel speed settles in about 150 ms there


def test_traction_drive_cuts_a_command_beyond_the_tire(system, drift_state):
    layer = ActuatorLayer(system.model, P)
    cmd = layer.command(drift_state.x, [system.u_ref[0], 6000.0])
    # beyond the combined-slip tire's largest force within |s| <= 1 the target is that force, at the limit
    assert cmd.drive_limited and cmd.slip_target == pytest.approx(-1.0)
    assert cmd.u_realized[1] < 6000.0
    with pytest.raises(ValueError, match="drive"):
        ActuatorLayer(system.model, P, drive="torque")
