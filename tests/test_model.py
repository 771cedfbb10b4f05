"""The vehicle model (1), (6) and its RK4 discretization (11)."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from conftest import random_inputs, random_states
from drift.vehicle.model import SAMPLE_TIME, DomainError, VehicleModel, rk4_step
from drift.vehicle.params import PAPER_PARAMS

N_RANDOM = 200
PAPER_READINGS = ("none", "scale", "clip")
"""Exact readings of the friction circle (4c) (``"smooth_clip"`` is a solver-only approximation)."""
ALL_MODELS = [VehicleModel(PAPER_PARAMS, rear_limit=k) for k in PAPER_READINGS]

TABLE1 = dict(
    m=1833.0, Iz=3065.0, lf=1.4, lr=1.65, mu=0.75, g=9.81, B_sf=11.16, B_sr=11.37, C_sf=1.68, C_sr=1.75,
    A_air=1.8, rho=1.206, C_y=-0.35, C_x=0.37,
)  # fmt: skip
"""Table 1 as printed (SI units), typed here again so that the reference model below shares nothing with drift."""


def paper_car_rates(x: np.ndarray, delta, Fxr, reading: str = "clip") -> np.ndarray:
    """Eq. (1) with the tires (2), the slip angles (3) and a reading of (4c), typed from the paper's text.

    An independent reference for :meth:`VehicleModel.car_rates`: the static axle loads come from the force and
    moment balance of the car at rest (F_zf + F_zr = m g, F_zf l_f = F_zr l_r), the peak factors are
    D = -mu F_z (Section 2.1), and the three readings of (4c) are those of the ``drift.vehicle.tire`` docstring.
    x (..., 3) = [v_y, gamma, v_x] (m/s, rad/s, m/s), delta (rad), F_xr (N); returns (..., 3).
    """
    t = TABLE1
    vy, r, vx = x[..., 0], x[..., 1], x[..., 2]
    Fzf = t["m"] * t["g"] * t["lr"] / (t["lf"] + t["lr"])
    Fzr = t["m"] * t["g"] - Fzf
    alpha_f = np.arctan((vy + t["lf"] * r) / vx) - delta  # (3a)
    alpha_r = np.arctan((vy - t["lr"] * r) / vx)  # (3b)
    Fyf = -t["mu"] * Fzf * np.sin(t["C_sf"] * np.arctan(t["B_sf"] * alpha_f))  # (2a)
    Fyr = -t["mu"] * Fzr * np.sin(t["C_sr"] * np.arctan(t["B_sr"] * alpha_r))  # (2b)
    circle = np.sqrt(np.maximum((t["mu"] * Fzr) ** 2 - Fxr**2, 0.0))  # (4c): what friction leaves for F_yr
    if reading == "clip":
        Fyr = np.clip(Fyr, -circle, circle)
    elif reading == "scale":
        Fyr = Fyr * circle / (t["mu"] * Fzr)
    air = t["A_air"] * t["rho"] / 2 * (vx**2 + vy**2)  # A_air rho / 2 v^2, v^2 = v_x^2 + v_y^2
    dvy = (Fyf * np.cos(delta) + Fyr - t["C_y"] * air) / t["m"] - vx * r
    dr = (Fyf * t["lf"] * np.cos(delta) - Fyr * t["lr"]) / t["Iz"]
    dvx = (Fxr - Fyf * np.sin(delta) - t["C_x"] * air) / t["m"] + vy * r
    return np.stack([dvy, dr, dvx], axis=-1)


def paper_steering(x: np.ndarray, Fyf) -> np.ndarray:
    """Steering angle delta_f (rad) giving the front force F_yf (N) below its limit, eq. (5), typed from the paper."""
    t = TABLE1
    Fzf = t["m"] * t["g"] * t["lr"] / (t["lf"] + t["lr"])
    alpha_f = np.tan(np.arcsin(-Fyf / (t["mu"] * Fzf)) / t["C_sf"]) / t["B_sf"]  # (5a), |F_yf| < mu F_zf
    return np.arctan((x[..., 0] + t["lf"] * x[..., 1]) / x[..., 2]) - alpha_f  # (5b)


@pytest.mark.parametrize("reading", PAPER_READINGS)
def test_model_equals_equation_1_typed_from_the_paper(reading, rng):
    # Two implementations of the same equations that share no code: only rounding separates them (rates
    # O(10) m/s^2 and rad/s^2, forces O(1e4) N): atol 1e-9.  A swapped l_f/l_r, a sign of an air term, a cos for
    # a sin or a wrong reading of (4c) would show up as errors of 1e-3 or more.
    m = VehicleModel(PAPER_PARAMS, rear_limit=reading)
    x, u = random_states(rng, N_RANDOM), random_inputs(rng, N_RANDOM)
    delta = rng.uniform(-0.3, 0.3, N_RANDOM)
    ref = paper_car_rates(x, delta, u[:, 1], reading)
    np.testing.assert_allclose(m.car_rates(x, delta, u[:, 1]), ref, rtol=1e-12, atol=1e-9)
    # the controlled system (6): u = [F_yf, F_xr], the steering angle from the inverse tire (5)
    ref6 = paper_car_rates(x, paper_steering(x, u[:, 0]), u[:, 1], reading)
    np.testing.assert_allclose(m.rates(x, u), ref6, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("m", ALL_MODELS, ids=PAPER_READINGS)
def test_vectorized_equals_scalar_calls(m, rng):
    x, u = random_states(rng, N_RANDOM), random_inputs(rng, N_RANDOM)
    delta = rng.uniform(-0.3, 0.3, N_RANDOM)
    batch = m.rates(x, u)
    car = m.car_rates(x, delta, u[:, 1])
    for i in range(N_RANDOM):
        np.testing.assert_array_equal(batch[i], m.rates(x[i], u[i]))  # same operations, bit for bit
        np.testing.assert_array_equal(car[i], m.car_rates(x[i], delta[i], u[i, 1]))
    grid = m.rates(x[:20].reshape(4, 5, 3), u[:20].reshape(4, 5, 2))
    assert grid.shape == (4, 5, 3)
    np.testing.assert_array_equal(grid.reshape(20, 3), batch[:20])


@pytest.mark.parametrize("m", ALL_MODELS, ids=PAPER_READINGS)
def test_numpy_and_casadi_forms_agree(m, rng):
    x, u = random_states(rng, N_RANDOM), random_inputs(rng, N_RANDOM)
    w = np.column_stack([rng.uniform(-0.3, 0.3, N_RANDOM), u[:, 1]])
    F, Fcar, f = m.casadi_rates(), m.casadi_car_rates(), m.casadi_step(SAMPLE_TIME)
    # Same formulas evaluated by two back-ends: differences are rounding only. Rates are
    # O(10) m/s^2, so atol 1e-9 with rtol 1e-10 is far below any modelling difference.
    np.testing.assert_allclose(np.array(F(x.T, u.T)).T, m.rates(x, u), rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(np.array(Fcar(x.T, w.T)).T, m.car_rates(x, w[:, 0], w[:, 1]), rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(np.array(f(x.T, u.T)).T, m.step(x, u), rtol=1e-12, atol=1e-11)


@pytest.mark.parametrize("m", ALL_MODELS, ids=PAPER_READINGS)
def test_force_form_equals_car_form_with_the_inverse_steering(m, rng):
    # on the invertible branch, system (6) is the car (1) steered by (5b)
    x, u = random_states(rng, N_RANDOM), random_inputs(rng, N_RANDOM)
    delta = m.steering(x, u)
    np.testing.assert_allclose(m.front_force(x, delta), u[:, 0], rtol=0, atol=1e-7)  # N, round trip of (2a)/(5a)
    np.testing.assert_allclose(m.car_rates(x, delta, u[:, 1]), m.rates(x, u), rtol=0, atol=1e-9)


def _mirror(z: np.ndarray) -> np.ndarray:
    return z * np.array([-1.0, -1.0, 1.0])


@pytest.mark.parametrize("rear_limit", PAPER_READINGS)
def test_mirror_symmetry_without_lateral_air_resistance(rear_limit, rng):
    m = VehicleModel(dataclasses.replace(PAPER_PARAMS, C_y=0.0), rear_limit=rear_limit)
    x, u = random_states(rng, N_RANDOM), random_inputs(rng, N_RANDOM)
    delta = rng.uniform(-0.3, 0.3, N_RANDOM)
    # F(-v_y, -gamma, v_x; -delta, F_xr) = (-, -, +) F(v_y, gamma, v_x; delta, F_xr); exact up to rounding
    np.testing.assert_allclose(
        m.car_rates(_mirror(x), -delta, u[:, 1]), _mirror(m.car_rates(x, delta, u[:, 1])), rtol=1e-12, atol=1e-12
    )
    mirrored_u = u * np.array([-1.0, 1.0])
    np.testing.assert_allclose(m.rates(_mirror(x), mirrored_u), _mirror(m.rates(x, u)), rtol=1e-12, atol=1e-12)


def test_lateral_air_resistance_breaks_the_mirror_symmetry(model, rng):
    # the control for the test above: with C_y = -0.35 the lateral equation is not odd
    x, u = random_states(rng, 10), random_inputs(rng, 10)
    diff = model.rates(_mirror(x), u * np.array([-1.0, 1.0])) - _mirror(model.rates(x, u))
    expected = -2 * PAPER_PARAMS.C_y * PAPER_PARAMS.air_factor * (x[:, 0] ** 2 + x[:, 2] ** 2) / PAPER_PARAMS.m
    np.testing.assert_allclose(diff[:, 0], expected, rtol=1e-9)  # the air term is the only even term of dv_y
    np.testing.assert_allclose(diff[:, 1:], 0.0, atol=1e-9)


@pytest.mark.parametrize("Ts, n_steps", [(1e-3, 1), (SAMPLE_TIME, 1), (SAMPLE_TIME, 50)])
def test_rk4_matches_an_accurate_ode_solution(model, Ts, n_steps):
    x0, u = np.array([-6.3, 0.5, 18.0]), np.array([5000.0, 1500.0])
    x, xc = x0.copy(), x0.copy()
    for _ in range(n_steps):
        x = model.step(x, u, Ts)
        xc = rk4_step(lambda z, _: model.car_rates(z, -0.1, 1500.0), xc, None, Ts)
    ref = solve_ivp(lambda t, z: model.rates(z, u), (0, Ts * n_steps), x0, method="DOP853", rtol=1e-12, atol=1e-12)
    refc = solve_ivp(
        lambda t, z: model.car_rates(z, -0.1, 1500.0), (0, Ts * n_steps), x0, method="DOP853", rtol=1e-12, atol=1e-12
    )
    # RK4 is 4th order: measured error 4e-10 after 50 steps of 10 ms; 1e-7 leaves margin on other
    # platforms, while a wrong stage weight (order <= 2) gives errors of order Ts^2 |x''| ~ 1e-4
    assert np.max(np.abs(x - ref.y[:, -1])) < 1e-7
    assert np.max(np.abs(xc - refc.y[:, -1])) < 1e-7


def test_rk4_step_is_exact_for_a_cubic():
    # x' = 3 t^2 written autonomously as (x, t)' = (3 t^2, 1): RK4 integrates cubics exactly
    rhs = lambda z, _: np.array([3 * z[1] ** 2, 1.0])  # noqa: E731
    z = rk4_step(rhs, np.array([0.0, 0.0]), None, 0.5)
    assert z[0] == pytest.approx(0.125, abs=1e-15)


@pytest.mark.parametrize("vx", [0.0, -1.0, -20.0])
def test_non_positive_longitudinal_velocity_raises(model, vx):
    with pytest.raises(DomainError, match=rf"v_x = {vx:.6g} m/s"):
        model.rates(np.array([0.0, 0.0, vx]), np.array([0.0, 0.0]))
    with pytest.raises(DomainError, match="v_x"):
        model.car_rates(np.array([[1.0, 0.0, 20.0], [0.0, 0.0, vx]]), 0.0, 0.0)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_states_and_inputs_raise(model, bad):
    with pytest.raises(DomainError, match="not finite"):
        model.rates(np.array([bad, 0.0, 20.0]), np.array([0.0, 0.0]))
    with pytest.raises(DomainError, match="not finite"):
        model.rates(np.array([0.0, 0.0, 20.0]), np.array([bad, 0.0]))
    with pytest.raises(DomainError, match="delta_f"):
        model.car_rates(np.array([0.0, 0.0, 20.0]), bad, 0.0)
    with pytest.raises(DomainError, match="F_xr"):
        model.car_rates(np.array([0.0, 0.0, 20.0]), 0.0, bad)


def test_domain_error_is_a_value_error():
    assert issubclass(DomainError, ValueError)


def test_wrong_shapes_raise(model):
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        model.rates(np.array([0.0, 20.0]), np.array([0.0, 0.0]))
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        model.rates(np.array([0.0, 0.0, 20.0]), np.array([0.0, 0.0, 0.0]))
    with pytest.raises(ValueError, match=r"shape \(4, 2\)"):
        model.car_rates(np.zeros((4, 2)), 0.0, 0.0)


@pytest.mark.parametrize("Ts", [0.0, -0.01])
def test_non_positive_sampling_time_raises(model, Ts):
    with pytest.raises(ValueError, match="Ts"):
        model.step(np.array([0.0, 0.0, 20.0]), np.zeros(2), Ts)


def test_model_construction_is_validated_and_hashable():
    with pytest.raises(ValueError, match="'ellipse'"):
        VehicleModel(PAPER_PARAMS, rear_limit="ellipse")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="VehicleParams"):
        VehicleModel({"m": 1833.0})  # type: ignore[arg-type]
    a, b = VehicleModel(PAPER_PARAMS, rear_limit="clip"), VehicleModel(PAPER_PARAMS, rear_limit="clip")
    assert a == b and hash(a) == hash(b)
    assert a != VehicleModel(PAPER_PARAMS, rear_limit="none")


def test_casadi_step_is_a_casadi_function(model):
    f = model.casadi_step()
    assert isinstance(f, ca.Function) and f.n_in() == 2 and f.size1_out(0) == 3


@pytest.mark.parametrize("rear_limit", ["none", "scale", "clip", "smooth_clip"])
def test_single_state_step_equals_the_vectorized_step(rear_limit, rng):
    """The plant's one-state step (Python floats) is the same RK4 of (1) as the NumPy form on a batch."""
    m = VehicleModel(PAPER_PARAMS, rear_limit=rear_limit)
    x = random_states(rng, 50)
    u = random_inputs(rng, 50)
    batch = m.step(x, u)
    one = np.array([m.step(xi, ui) for xi, ui in zip(x, u, strict=True)])
    np.testing.assert_allclose(one, batch, rtol=1e-12, atol=1e-12)
    f = m.casadi_step()
    np.testing.assert_allclose(one[0], np.asarray(f(x[0], u[0])).ravel(), rtol=1e-10, atol=1e-10)


def test_single_state_step_raises_in_its_stages(model):
    # v_x so small that an RK4 stage crosses zero under full braking: a DomainError, never a NaN
    with pytest.raises(DomainError, match="v_x"):
        model.step(np.array([0.0, 0.0, 1e-3]), np.array([0.0, -model.params.Fxr_max]), 1.0)
    with pytest.raises(DomainError, match="not finite"):
        model.step(np.array([0.0, 0.0, 20.0]), np.array([np.nan, 0.0]))
    with pytest.raises(DomainError, match="v_x"):
        model.step(np.array([0.0, 0.0, -1.0]), np.array([0.0, 0.0]))
