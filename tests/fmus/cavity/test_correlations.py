"""Steady correlations: docs/physics.md §12, checks 1, 2 and 5, plus the table of
section 3 and the Garabedian link."""

from __future__ import annotations

import math

import pytest

from fmus.cavity import correlations as c
from fmus.common import constants
from fmus.common.errors import ModelInputError

DEPTHS = (0.0, 5.0, 10.0, 20.0)


def sigma_v(depth: float, speed: float = 70.0) -> float:
    return c.cavitation_number(constants.ambient_pressure(depth), constants.P_VAPOUR, speed)


SIGMA_V = (0.04022, 0.06024, 0.08027, 0.12031)
SAVCHENKO_DC = (0.1612, 0.1330, 0.1163, 0.0967)


@pytest.mark.parametrize("depth,expected", list(zip(DEPTHS, SIGMA_V, strict=True)))
def test_check1_vapour_cavitation_number(depth: float, expected: float) -> None:
    assert sigma_v(depth) == pytest.approx(expected, abs=1e-5)


@pytest.mark.parametrize("depth,expected",
                         list(zip(DEPTHS, (1.566, 1.010, 0.732, 0.454), strict=True)))
def test_check2_savchenko_length(depth: float, expected: float) -> None:
    assert c.savchenko_length(sigma_v(depth)) == pytest.approx(expected, abs=1e-3)


@pytest.mark.parametrize("depth,expected", list(zip(DEPTHS, SAVCHENKO_DC, strict=True)))
def test_table_savchenko_diameter(depth: float, expected: float) -> None:
    assert c.savchenko_diameter(sigma_v(depth)) == pytest.approx(expected, abs=1e-4)


@pytest.mark.parametrize(
    "depth,length,diameter",
    list(zip(DEPTHS, (1.607, 1.083, 0.821, 0.558), (0.165, 0.138, 0.121, 0.103), strict=True)),
)
def test_table_icsep_steady_limit(depth: float, length: float, diameter: float) -> None:
    s = sigma_v(depth)
    assert c.icsep_length(s) == pytest.approx(length, abs=1e-3)
    assert c.icsep_diameter(s) == pytest.approx(diameter, abs=1e-3)


def test_check5_sigma_for_18m_and_cavity_pressure() -> None:
    s = c.sigma_for_savchenko_length(1.8)
    assert s == pytest.approx(0.03528, abs=1e-4)
    assert c.savchenko_diameter(s) == pytest.approx(0.172, abs=1e-3)
    p_c = c.cavity_pressure(s, constants.ambient_pressure(5.0), 70.0)
    assert p_c == pytest.approx(63.6e3, abs=0.5e3)
    assert c.savchenko_length(s) == pytest.approx(1.8, rel=1e-12)


def test_check3_closed_form_values() -> None:
    # The numbers of check 3 from the closed form (the integrator is tested in test_slices).
    assert c.icsep_length(0.03) / constants.CAVITATOR_DIAMETER == pytest.approx(61.27, abs=5e-3)
    assert c.icsep_diameter(0.03) / constants.CAVITATOR_DIAMETER == pytest.approx(5.399, abs=5e-4)


def test_zero_closure_is_slightly_longer() -> None:
    ratio = c.icsep_length(0.03, closure="zero") / c.icsep_length(0.03)
    assert ratio == pytest.approx(1.009, abs=5e-4)


def test_garabedian_is_icsep_with_a_squared_ln_inverse_sigma() -> None:
    # A^2 = ln(1/sigma) turns the slice law's slenderness into Garabedian's at small sigma
    # (the residual factor sqrt(Cx / (Cx + sigma)) is 0.6 % at sigma = 0.01).
    s = 0.01
    a = math.sqrt(math.log(1.0 / s))
    slender = c.icsep_length(s, a=a) / c.icsep_diameter(s)
    assert slender == pytest.approx(c.garabedian_length_ratio(s), rel=1e-2)


def test_drag_coefficient_and_initial_rate() -> None:
    assert c.drag_coefficient(0.05) == pytest.approx(0.82 * 1.05)
    rn = constants.CAVITATOR_DIAMETER / 2
    assert c.initial_area_rate(0.82, rn, 70.0) == pytest.approx(math.pi * math.sqrt(0.82) * rn * 70)
    assert c.expansion_coefficient(2.0) == pytest.approx(math.pi)


@pytest.mark.parametrize("func", [c.savchenko_length, c.savchenko_diameter, c.icsep_length])
def test_non_positive_sigma_is_rejected(func) -> None:
    with pytest.raises(ModelInputError, match=r"sigma = -0\.1"):
        func(-0.1)


def test_bad_speed_is_rejected() -> None:
    with pytest.raises(ModelInputError, match=r"speed = 0 m/s.*> 0"):
        c.cavitation_number(1e5, 2450.0, 0.0)
