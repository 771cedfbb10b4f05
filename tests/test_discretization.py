"""The readings of the discretization of (15) and its linearization (22): "rk4", "euler", "zoh".

Every expected value is computed here independently of :mod:`drift.vehicle.transformed`: the
continuous Jacobians from CasADi's own ``jacobian`` of the model's rates (6), the exact flow and the
exact ZOH matrices from scipy's DOP853 at tight tolerance.
"""

from __future__ import annotations

import dataclasses
import re

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from drift.errors import DomainError
from drift.scenarios import KOOPMAN_REFERENCE, NMPC_REFERENCE, reference_system
from drift.vehicle.equilibria import find_equilibrium
from drift.vehicle.model import VehicleModel
from drift.vehicle.transformed import DISCRETIZATIONS, TransformedSystem

TIGHT = {"method": "DOP853", "rtol": 1e-13, "atol": 1e-13}
"""DOP853 settings of the reference integrations (its error is far below every tolerance checked here)."""


@pytest.fixture(scope="module", params=[NMPC_REFERENCE, KOOPMAN_REFERENCE], ids=["ref36", "ref43"])
def base(request) -> TransformedSystem:
    return reference_system(request.param)


def _with(system: TransformedSystem, discretization: str, Ts: float | None = None) -> TransformedSystem:
    return dataclasses.replace(system, discretization=discretization, Ts=system.Ts if Ts is None else Ts)


def _continuous_jacobians(system: TransformedSystem) -> tuple[np.ndarray, np.ndarray]:
    """(A_c, B_c) of (14) at the origin, from CasADi's jacobian of the model's rates (6)."""
    F = system.model.casadi_rates()
    x, u = ca.SX.sym("x", 3), ca.SX.sym("u", 2)
    J = ca.Function("J", [x, u], [ca.jacobian(F(x, u), x), ca.jacobian(F(x, u), u)])
    A, B = J(system.x_ref, system.u_ref)
    return np.array(A.full()), np.array(B.full())


def _exact_flow(system: TransformedSystem, dx: np.ndarray, du: np.ndarray, Ts: float | None = None) -> np.ndarray:
    """Deviation state after Ts of (14) with du held, by DOP853 on the model's rates, row by row."""
    Ts = system.Ts if Ts is None else Ts
    out = []
    for a, b in zip(np.atleast_2d(dx), np.atleast_2d(du)):
        u = system.u_ref + b
        sol = solve_ivp(lambda _, x, u=u: system.model.rates(x, u), (0.0, Ts), system.x_ref + a, **TIGHT)
        out.append(sol.y[:, -1] - system.x_ref)
    return np.array(out)


def _samples(rng: np.random.Generator, n: int, box: str = "large") -> tuple[np.ndarray, np.ndarray]:
    """Deviations in the DMDc data box of Section 4.2, or in |dx| <= (5 m/s, 0.5 rad/s, 5 m/s), |du| <= 1400 N."""
    half_x, half_u = (np.array([1.0, 0.1, 2.0]), 200.0) if box == "data" else (np.array([5.0, 0.5, 5.0]), 1400.0)
    return rng.uniform(-1, 1, (n, 3)) * half_x, rng.uniform(-1, 1, (n, 2)) * half_u


def test_default_is_rk4_and_unchanged(base, rng):
    assert (
        base.discretization == "rk4" and TransformedSystem(base.model, base.x_ref, base.u_ref).discretization == "rk4"
    )
    dx, du = _samples(rng, 20)
    # the default map is the RK4 step of (11) shifted by the reference, bit for bit
    expected = base.model.step(base.x_ref + dx, base.u_ref + du, base.Ts) - base.x_ref
    assert np.array_equal(base.step(dx, du), expected)


@pytest.mark.parametrize("value", ["RK4", "exact", "", None, 4])
def test_unknown_discretization_raises_listing_the_choices(base, value):
    message = r"discretization must be one of \('rk4', 'euler', 'zoh'\), got " + re.escape(repr(value))
    with pytest.raises(ValueError, match=message):
        TransformedSystem(base.model, base.x_ref, base.u_ref, discretization=value)


def test_from_equilibrium_passes_the_discretization(model):
    eq = find_equilibrium(model, *NMPC_REFERENCE)
    assert TransformedSystem.from_equilibrium(model, eq, discretization="zoh").discretization == "zoh"


@pytest.mark.parametrize("discretization", DISCRETIZATIONS)
def test_numpy_and_casadi_steps_agree_and_keep_the_origin(base, discretization, rng):
    system = _with(base, discretization)
    dx, du = _samples(rng, 12)
    numpy_step = system.step(dx, du)
    casadi_step = np.array([system.casadi_step(a, b).full().ravel() for a, b in zip(dx, du)])
    # the same arithmetic in two evaluators: differences are round-off of (m/s, rad/s) states ~ 30
    np.testing.assert_allclose(numpy_step, casadi_step, rtol=0, atol=1e-12)
    # (A1): f~(0, 0) = 0 up to the equilibrium residual (< 1e-9 m/s^2) times Ts
    assert np.max(np.abs(system.step(np.zeros(3), np.zeros(2)))) < 1e-10
    # leading axes broadcast as for "rk4": one row against the batch
    np.testing.assert_array_equal(system.step(dx[:1], du[:1])[0], system.step(dx[0], du[0]))
    assert system.step(dx.reshape(3, 4, 3), du.reshape(3, 4, 2)).shape == (3, 4, 3)


def test_euler_is_one_explicit_euler_step(base, rng):
    system = _with(base, "euler")
    dx, du = _samples(rng, 10)
    expected = dx + base.Ts * (base.model.rates(base.x_ref + dx, base.u_ref + du))
    np.testing.assert_allclose(system.step(dx, du), expected, rtol=0, atol=1e-13)


def test_euler_jacobians_are_identity_plus_ts_times_the_continuous_ones(base):
    A_c, B_c = _continuous_jacobians(base)
    A, B = _with(base, "euler").linearize()
    # I + Ts A_c, Ts B_c exactly; round-off of entries of size ~1 and ~1e-6 (per N)
    np.testing.assert_allclose(A, np.eye(3) + base.Ts * A_c, rtol=0, atol=1e-14)
    np.testing.assert_allclose(B, base.Ts * B_c, rtol=1e-12, atol=0)
    np.testing.assert_allclose(base.continuous_linearization()[0], A_c, rtol=1e-13, atol=1e-13)


def test_zoh_matrices_equal_a_fine_integration_of_the_linear_system(base):
    A_c, B_c = _continuous_jacobians(base)

    def rhs(_, z):  # d/dt [Phi, Gamma] = A_c [Phi, Gamma] + [0, B_c], Phi(0) = I, Gamma(0) = 0
        M = z.reshape(3, 5)
        return (A_c @ M + np.hstack([np.zeros((3, 3)), B_c])).ravel()

    z0 = np.hstack([np.eye(3), np.zeros((3, 2))]).ravel()
    M = solve_ivp(rhs, (0.0, base.Ts), z0, **TIGHT).y[:, -1].reshape(3, 5)
    A, B = _with(base, "zoh").linearize()
    np.testing.assert_allclose(A, M[:, :3], rtol=0, atol=1e-12)
    np.testing.assert_allclose(B, M[:, 3:], rtol=1e-10, atol=0)
    # and the Jacobian of the sub-stepped nonlinear flow agrees (the origin is an equilibrium)
    A_j, B_j = _with(base, "zoh").linearize(dx=[0.0, 0.0, 1e-300])
    np.testing.assert_allclose(A_j, A, rtol=0, atol=1e-12)
    np.testing.assert_allclose(B_j, B, rtol=1e-9, atol=0)


def test_zoh_map_is_the_exact_flow(base, rng):
    dx, du = _samples(rng, 15, box="data")
    exact = _exact_flow(base, dx, du)
    # over the data box the sub-stepped flow is exact to rounding, while one RK4 step is off by up to ~5e-11
    np.testing.assert_allclose(_with(base, "zoh").step(dx, du), exact, rtol=0, atol=1e-13)
    assert np.max(np.abs(base.step(dx, du) - exact)) > 1e-13  # so the check above can tell the readings apart


def test_zoh_map_is_the_exact_flow_of_a_smooth_model_further_out(base, rng):
    # beyond the data box, a step may cross the corner of the "clip" reading of (4c), where sub-stepping loses
    # the order of RK4 (module docstring); with "none" (no corner, same reference) the flow is matched throughout
    smooth = dataclasses.replace(base, model=VehicleModel(base.model.params, rear_limit="none"))
    dx, du = _samples(rng, 15)
    exact = _exact_flow(smooth, dx, du)
    np.testing.assert_allclose(_with(smooth, "zoh").step(dx, du), exact, rtol=0, atol=1e-11)  # measured 3.5e-13


@pytest.mark.parametrize(("discretization", "order"), [("euler", 2), ("rk4", 5)])
def test_one_step_errors_shrink_with_the_order_of_the_method(base, rng, discretization, order):
    # local error of one step against the exact flow: O(Ts^2) for Euler, O(Ts^5) for RK4
    dx, du = _samples(rng, 6, box="data")
    errors = []
    for Ts in (0.04, 0.02):
        system = _with(base, discretization, Ts)
        errors.append(np.max(np.abs(system.step(dx, du) - _exact_flow(base, dx, du, Ts))))
    slope = np.log2(errors[0] / errors[1])
    assert abs(slope - order) < 0.3, (errors, slope)


def test_the_three_linearizations_agree_to_their_orders(base):
    A_c, _ = _continuous_jacobians(base)
    lam = np.max(np.abs(np.linalg.eigvals(A_c))) * base.Ts  # |lambda| Ts ~ 0.02 here
    (A_r, B_r), (A_e, B_e), (A_z, B_z) = (_with(base, d).linearize() for d in ("rk4", "euler", "zoh"))
    # RK4 of a linear system is the degree-4 Taylor polynomial of expm: error ~ (|lambda| Ts)^5 / 120
    assert np.max(np.abs(A_r - A_z)) < 10 * lam**5
    assert np.max(np.abs(A_e - A_z)) > 0.1 * lam**2  # Euler misses the (A_c Ts)^2 / 2 term
    assert np.max(np.abs(B_r - B_z)) < 1e-6 * np.max(np.abs(B_z))
    assert np.max(np.abs(B_e - B_z)) > 1e-3 * np.max(np.abs(B_z))


def test_zoh_step_leaves_the_domain_with_a_domain_error(base):
    with pytest.raises(DomainError, match="v_x"):
        _with(base, "zoh").step([0.0, 0.0, -base.x_ref[2] - 1.0], [0.0, 0.0])
