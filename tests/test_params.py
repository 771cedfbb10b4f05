"""VehicleParams: Table 1, the derived tire peak factors, validation."""

from __future__ import annotations

import dataclasses
import math

import pytest

from drift.vehicle.params import PAPER_PARAMS, VehicleParams


def test_peak_factors_are_minus_mu_times_axle_load(params):
    # rel=1e-15 (and 1e-14 below): identities up to the rounding of a product or a sum
    assert params.D_sf == pytest.approx(-params.mu * params.F_zf, rel=1e-15)
    assert params.D_sr == pytest.approx(-params.mu * params.F_zr, rel=1e-15)
    assert params.Fyf_max == pytest.approx(-params.D_sf, rel=1e-15)
    assert params.Fxr_max == pytest.approx(-params.D_sr, rel=1e-15)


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
    assert params.air_factor == pytest.approx(1.8 * 1.206 / 2, rel=1e-15)  # same product, rounding only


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


def test_perturbed_changes_mu_and_both_air_coefficients(params):
    q = params.perturbed(d_mu=-0.05, d_C=0.1)
    # rel=1e-12: each value is one floating-point addition away from the decimal written here
    assert q.mu == pytest.approx(0.70, rel=1e-12)
    assert q.C_x == pytest.approx(0.47, rel=1e-12)
    assert q.C_y == pytest.approx(-0.25, rel=1e-12)
    assert q.D_sf == pytest.approx(-0.70 * params.F_zf, rel=1e-12)  # the tires follow mu
    assert params.mu == 0.75  # the original is untouched
    assert dataclasses.replace(q, mu=params.mu, C_x=params.C_x, C_y=params.C_y) == params


def test_perturbed_rejects_a_non_physical_result(params):
    with pytest.raises(ValueError, match=r"VehicleParams\.mu"):
        params.perturbed(d_mu=-0.75)


def test_derived_values_follow_a_replaced_field():
    # the derived loads and limits are cached per instance; a variant computes its own
    assert PAPER_PARAMS.Fyf_max == PAPER_PARAMS.mu * PAPER_PARAMS.F_zf
    low = dataclasses.replace(PAPER_PARAMS, mu=0.5)
    assert low.Fyf_max == 0.5 * low.F_zf and low.D_sr == -0.5 * low.F_zr
    assert low.Fyf_max < PAPER_PARAMS.Fyf_max and low == dataclasses.replace(PAPER_PARAMS, mu=0.5)
