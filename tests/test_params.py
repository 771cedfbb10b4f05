"""VehicleParams: Table 1, the derived tire peak factors, validation."""

from __future__ import annotations

import dataclasses
import math

import pytest

from drift.vehicle.params import PAPER_PARAMS, VehicleParams


def test_peak_factors_and_limits_against_table1(params):
    # Table 1 prints D_sf / D_sr = -7295.9 / -6190.4 N (one decimal: +-0.05 N).  The peak factors are
    # negative (the paper's sign convention, (2)) and the friction limits (4a), (4b) are their magnitudes.
    for D, limit, printed in ((params.D_sf, params.Fyf_max, -7295.9), (params.D_sr, params.Fxr_max, -6190.4)):
        assert D < 0 < limit
        assert abs(D - printed) <= 0.05 and abs(limit + printed) <= 0.05


def test_loads_and_limits_of_a_hand_computed_car():
    # m = 1200 kg, g = 10 m/s^2, l_f = 1 m, l_r = 2 m: statics give F_zf = 12000 * 2/3 = 8000 N and
    # F_zr = 4000 N (the axle nearer the centre of mass carries more); with mu = 0.5 the limits are
    # 4000 N and 2000 N.  Exact decimals up to the rounding of a few products (rel 1e-14).
    car = dataclasses.replace(PAPER_PARAMS, m=1200.0, g=10.0, lf=1.0, lr=2.0, mu=0.5)
    assert car.F_zf == pytest.approx(8000.0, rel=1e-14) and car.F_zr == pytest.approx(4000.0, rel=1e-14)
    assert car.Fyf_max == pytest.approx(4000.0, rel=1e-14) and car.Fxr_max == pytest.approx(2000.0, rel=1e-14)
    assert car.D_sf == pytest.approx(-4000.0, rel=1e-14) and car.D_sr == pytest.approx(-2000.0, rel=1e-14)
    assert car.wheelbase == pytest.approx(3.0, rel=1e-15)


def test_axle_loads_split_the_weight(params):
    assert params.F_zf + params.F_zr == pytest.approx(params.m * params.g, rel=1e-14)
    assert params.F_zf * params.lf == pytest.approx(params.F_zr * params.lr, rel=1e-14)  # moment balance


@pytest.mark.parametrize("name, printed", [("D_sf", -7295.9), ("D_sr", -6190.4)])
def test_peak_factors_match_table1_to_printed_precision(params, name, printed):
    # Table 1 prints one decimal: the derived value must round to it (|error| <= 0.05 N).
    # This checks the static axle-load derivation F_z = m g l / (l_f + l_r).
    assert abs(getattr(params, name) - printed) <= 0.05


def test_table1_values_are_the_printed_ones(params):
    printed = dict(
        m=1833,
        Iz=3065,
        lf=1.4,
        lr=1.65,
        mu=0.75,
        g=9.81,
        B_sf=11.16,
        B_sr=11.37,
        C_sf=1.68,
        C_sr=1.75,
        A_air=1.8,
        rho=1.206,
        C_y=-0.35,
        C_x=0.37,
    )
    assert {k: getattr(params, k) for k in printed} == printed


def test_air_factor(params):
    # A_air rho / 2 = 1.8 m^2 * 1.206 kg/m^3 / 2 = 1.0854 kg/m, worked out by hand; e.g. a longitudinal air force
    # C_x A_air rho / 2 v^2 = 0.37 * 1.0854 * 20^2 = 160.6392 N at 20 m/s
    assert params.air_factor == pytest.approx(1.0854, rel=1e-14)
    assert params.C_x * params.air_factor * 20.0**2 == pytest.approx(160.6392, rel=1e-14)


@pytest.mark.parametrize(
    "name, value, error",
    [
        ("m", 0.0, ValueError),
        ("m", -1833.0, ValueError),
        ("Iz", 0.0, ValueError),
        ("lf", -1.4, ValueError),
        ("mu", 0.0, ValueError),
        ("mu", -0.75, ValueError),
        ("mu", math.nan, ValueError),
        ("g", math.inf, ValueError),
        ("rho", math.nan, ValueError),
        ("C_y", math.nan, ValueError),
        ("C_sf", 1.0, ValueError),
        ("C_sf", 2.0, ValueError),
        ("C_sr", 0.5, ValueError),
        ("C_sr", 2.5, ValueError),
        ("m", True, TypeError),
        ("mu", "0.75", TypeError),
        ("lf", None, TypeError),
    ],
)
def test_bad_values_raise_naming_the_field(name, value, error):
    with pytest.raises(error, match=rf"VehicleParams\.{name}\b"):
        dataclasses.replace(PAPER_PARAMS, **{name: value})


def test_air_coefficients_may_be_negative_or_zero():
    p = dataclasses.replace(PAPER_PARAMS, C_x=-0.1, C_y=0.0)
    assert (p.C_x, p.C_y) == (-0.1, 0.0)


def test_frozen_and_hashable(params):
    with pytest.raises(dataclasses.FrozenInstanceError):
        params.mu = 0.7  # type: ignore[misc]
    assert hash(params) == hash(dataclasses.replace(params))
    assert {params: 1}[VehicleParams(**dataclasses.asdict(params))] == 1


def test_derived_values_follow_a_replaced_field():
    # the derived loads and limits are cached per instance; a variant computes its own
    low = dataclasses.replace(PAPER_PARAMS, mu=0.5)
    # the limits are proportional to mu: 0.5 / 0.75 of Table 1's 7295.9 and 6190.4 N (+-0.05 N printed)
    assert abs(low.Fyf_max - 7295.9 * 0.5 / 0.75) <= 0.05 and abs(low.D_sr + 6190.4 * 0.5 / 0.75) <= 0.05
    assert low.F_zf == PAPER_PARAMS.F_zf and low.F_zr == PAPER_PARAMS.F_zr
    assert low == dataclasses.replace(PAPER_PARAMS, mu=0.5)
    # and the loads follow the geometry: moving the centre of mass forward loads the front axle
    forward = dataclasses.replace(PAPER_PARAMS, lf=1.2, lr=1.85)
    assert forward.F_zf > PAPER_PARAMS.F_zf and forward.F_zr < PAPER_PARAMS.F_zr
    assert forward.F_zf + forward.F_zr == pytest.approx(PAPER_PARAMS.m * PAPER_PARAMS.g, rel=1e-14)
