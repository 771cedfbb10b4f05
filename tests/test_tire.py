"""Magic Formula tire (2), slip angles (3), friction circle (4c), inverse tire (5)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from drift.vehicle.params import PAPER_PARAMS as P
from drift.vehicle.tire import (
    front_lateral_force,
    front_slip_from_force,
    magic_formula,
    peak_slip_angle,
    rear_lateral_force,
    rear_lateral_force_limit,
    slip_angles,
    steering_from_front_force,
)

PEAK_F = peak_slip_angle(P.B_sf, P.C_sf)
"""Front peak slip angle (rad), about 6.96 deg."""

PAPER_READINGS = ("none", "scale", "clip")
"""The exact readings of the friction circle (4c); the solver-only ``"smooth_clip"`` is an
approximation of ``"clip"`` by design and is tested with the NMPC."""

finite = dict(allow_nan=False, allow_infinity=False)


def test_peak_slip_angle_is_the_maximum_of_the_curve():
    # the analytic peak: |F| is maximal there, equals mu F_zf, and is smaller on both sides
    f = lambda a: abs(float(front_lateral_force(np.array(a), P)))  # noqa: E731
    assert f(PEAK_F) == pytest.approx(P.Fyf_max, rel=1e-12)  # sin(pi/2) = 1 up to rounding
    assert f(PEAK_F * 0.99) < f(PEAK_F) and f(PEAK_F * 1.01) < f(PEAK_F)
    assert np.rad2deg(PEAK_F) == pytest.approx(6.956, abs=1e-3)  # tan(pi/(2 C_sf))/B_sf with Table 1, 3 decimals


def test_magic_formula_is_odd_and_has_the_sign_convention():
    a = np.linspace(-0.5, 0.5, 101)
    F = magic_formula(a, P.B_sf, P.C_sf, P.D_sf)
    np.testing.assert_allclose(F, -F[::-1], rtol=0, atol=1e-9)  # odd up to rounding (|F| <= 7.3e3 N)
    assert np.all(F[a > 0] < 0)  # D < 0: a positive slip angle gives a negative force


@given(st.floats(-0.999 * PEAK_F, 0.999 * PEAK_F, **finite))
def test_inverse_tire_undoes_forward_tire_on_its_branch(alpha):
    # the inverse (5a) loses precision only next to the peak, where dF/dalpha -> 0;
    # measured error below 1e-14 rad up to 0.999 of the peak, 1e-12 rad leaves margin
    back = front_slip_from_force(front_lateral_force(np.array(alpha), P), P)
    assert abs(float(back) - alpha) <= 1e-12


@given(st.floats(-1.0, 1.0, **finite))
def test_forward_tire_undoes_inverse_tire_on_the_full_force_range(fraction):
    F = fraction * P.Fyf_max
    again = front_lateral_force(front_slip_from_force(np.array(F), P), P)
    assert abs(float(again) - F) <= 1e-8  # N; rounding of sin/arcsin on forces of 7.3e3 N is ~1e-12 N


@pytest.mark.parametrize("F", [1.0, 1.0 + 1e-12, 1.5, 10.0, 1e4])
def test_saturation_at_and_past_the_limit_is_the_peak_slip_angle(F):
    for sign in (1.0, -1.0):
        alpha = float(front_slip_from_force(np.array(sign * F * P.Fyf_max), P))
        assert alpha == pytest.approx(-sign * PEAK_F, rel=1e-14, abs=0)  # exact limit, rounding only


def test_saturation_is_continuous():
    at_limit = float(front_slip_from_force(np.array(P.Fyf_max), P))
    gaps = [
        abs(float(front_slip_from_force(np.array(P.Fyf_max * (1 - eps)), P)) - at_limit)
        for eps in 10.0 ** -np.arange(2, 12, 2)
    ]
    assert all(b < a for a, b in zip(gaps, gaps[1:]))  # shrinks as F_yf -> mu F_zf ...
    assert gaps[-1] < 1e-5  # ... to nothing (the gap ~ sqrt(eps), about 2e-6 rad at eps = 1e-10)


@given(
    st.floats(-9.0, 9.0, **finite),
    st.floats(-1.0, 1.0, **finite),
    st.floats(5.0, 40.0, **finite),
    st.floats(-1.0, 1.0, **finite),
)
def test_steering_realizes_the_requested_front_force(vy, r, vx, fraction):
    F = fraction * P.Fyf_max * 0.999
    delta = steering_from_front_force(np.array(vy), np.array(r), np.array(vx), np.array(F), P)
    alpha_f, _ = slip_angles(np.array(vy), np.array(r), np.array(vx), delta, P)
    assert abs(float(front_lateral_force(alpha_f, P)) - F) <= 1e-6  # N, rounding of the round trip


def test_slip_angles_without_yaw_and_steering_equal_the_sideslip_angle():
    vy, vx = np.array([-3.0, 0.0, 2.0]), np.array([20.0, 10.0, 5.0])
    af, ar = slip_angles(vy, np.zeros(3), vx, np.zeros(3), P)
    np.testing.assert_array_equal(af, np.arctan(vy / vx))
    np.testing.assert_array_equal(ar, np.arctan(vy / vx))


def test_steering_shifts_only_the_front_slip_angle():
    af0, ar0 = slip_angles(np.array(1.0), np.array(0.2), np.array(15.0), np.array(0.0), P)
    af1, ar1 = slip_angles(np.array(1.0), np.array(0.2), np.array(15.0), np.array(0.1), P)
    assert float(af0 - af1) == pytest.approx(0.1, abs=1e-15)  # (3a) is linear in delta_f
    assert float(ar1) == float(ar0)


# ----------------------------------------------------------------- rear tire and (4c)
rear_slip = st.floats(-1.0, 1.0, **finite)
drive = st.floats(-1.0, 1.0, **finite)


@given(rear_slip)
def test_readings_agree_without_drive_force(alpha):
    # F_xr = 0: the circle limit is mu F_zr = |D_sr|, which the Magic Formula never exceeds
    values = [float(rear_lateral_force(np.array(alpha), np.array(0.0), P, k)) for k in PAPER_READINGS]
    assert max(values) - min(values) <= 1e-9  # N, rounding only


@given(rear_slip, drive)
def test_clip_equals_magic_formula_while_the_circle_is_inactive(alpha, fraction):
    Fxr = np.array(fraction * P.Fxr_max)
    mf = float(rear_lateral_force(np.array(alpha), Fxr, P, "none"))
    limit = float(rear_lateral_force_limit(Fxr, P))
    clipped = float(rear_lateral_force(np.array(alpha), Fxr, P, "clip"))
    if abs(mf) <= limit:
        assert clipped == mf
    else:
        assert clipped == pytest.approx(np.sign(mf) * limit, rel=1e-15, abs=0)  # exactly on the circle


@given(rear_slip, st.floats(-1.5, 1.5, **finite))
def test_clip_never_leaves_the_friction_circle(alpha, fraction):
    Fxr = fraction * P.Fxr_max
    Fyr = float(rear_lateral_force(np.array(alpha), np.array(Fxr), P, "clip"))
    if abs(Fxr) <= P.Fxr_max:
        # relative 1e-12: the bound is a square root of a difference, rounding only
        assert np.hypot(Fxr, Fyr) <= P.Fxr_max * (1 + 1e-12)
    else:
        assert Fyr == 0.0  # all friction used longitudinally


@given(rear_slip, drive)
def test_scale_is_the_magic_formula_scaled_by_the_circle(alpha, fraction):
    Fxr = fraction * P.Fxr_max
    mf = float(rear_lateral_force(np.array(alpha), np.array(Fxr), P, "none"))
    scaled = float(rear_lateral_force(np.array(alpha), np.array(Fxr), P, "scale"))
    factor = np.sqrt(max(1.0 - fraction**2, 0.0))
    assert scaled == pytest.approx(mf * factor, rel=1e-9, abs=1e-9)  # D enters (2b) linearly; rounding only


@pytest.mark.parametrize("rear_limit", PAPER_READINGS)
def test_no_nan_past_the_longitudinal_limit(rear_limit):
    alpha = np.linspace(-0.5, 0.5, 11)
    for Fxr in (1.0001 * P.Fxr_max, -2 * P.Fxr_max, 1e6):
        Fyr = rear_lateral_force(alpha, np.full_like(alpha, Fxr), P, rear_limit)
        assert np.all(np.isfinite(Fyr))
        if rear_limit != "none":
            np.testing.assert_array_equal(np.abs(Fyr), 0.0)
    assert np.all(rear_lateral_force_limit(np.array([1.0001, 3.0]) * P.Fxr_max, P) == 0.0)


def test_unknown_reading_raises_naming_it():
    with pytest.raises(ValueError, match="'ellipse'"):
        rear_lateral_force(np.array(0.1), np.array(0.0), P, "ellipse")  # type: ignore[arg-type]


def test_tire_functions_accept_casadi_symbols():
    import casadi as ca

    a = ca.SX.sym("a")
    f = ca.Function("f", [a], [front_slip_from_force(front_lateral_force(a, P), P)])
    assert float(f(0.05)) == pytest.approx(0.05, abs=1e-14)  # same formulas as NumPy, rounding only
