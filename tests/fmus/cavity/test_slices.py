"""The slice integrator and the natural cavity: docs/physics.md §12, checks 3 and 4,
and the trends of the paper's Fig. 10."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmus.cavity import correlations as c
from fmus.cavity.model import CavityModel, CavityParams

from .helpers import follow, inputs, natural_at_sigma

DN = 0.035


def test_check3_constant_dp_length_and_diameter_at_sigma_003() -> None:
    model = natural_at_sigma(0.03)
    cx = 0.82 * 1.03
    assert model.length / DN == pytest.approx(2 * math.sqrt(cx) / 0.03, rel=1e-3)
    assert model.max_diameter / DN == pytest.approx(math.sqrt(1 + cx / 0.03), rel=1e-3)
    assert model.length / DN == pytest.approx(61.27, rel=1e-3)
    assert model.max_diameter / DN == pytest.approx(5.399, rel=1e-3)


@pytest.mark.parametrize("sigma", [0.02, 0.04, 0.06])
def test_check3_constant_dp_over_a_range_of_sigma(sigma: float) -> None:
    model = natural_at_sigma(sigma)
    cx = 0.82 * (1 + sigma)
    assert model.length / DN == pytest.approx(2 * math.sqrt(cx) / sigma, rel=1e-3)
    assert model.max_diameter / DN == pytest.approx(math.sqrt(1 + cx / sigma), rel=1e-3)


def test_check3_holds_for_coarser_slicing_and_zero_closure() -> None:
    assert natural_at_sigma(0.03, slice_every=3).length == pytest.approx(c.icsep_length(0.03),
                                                                         rel=1e-3)
    assert natural_at_sigma(0.03, closure="zero").length == pytest.approx(
        c.icsep_length(0.03, closure="zero"), rel=1e-3)


def test_length_is_interpolated_not_quantised_to_the_slice_spacing() -> None:
    # Slice spacing is 7 mm (0.3 % of the length); the interpolated closure follows sigma
    # continuously to a few 1e-6.
    for sigma in (0.03, 0.03001, 0.03002, 0.03003):
        assert natural_at_sigma(sigma).length == pytest.approx(c.icsep_length(sigma), rel=2e-5)


@pytest.mark.parametrize("sigma", [0.02, 0.025, 0.03, 0.035, 0.04, 0.04022])
def test_check4_slice_model_within_3_percent_of_savchenko(sigma: float) -> None:
    assert natural_at_sigma(sigma).length == pytest.approx(c.savchenko_length(sigma), rel=0.03)


def test_check4_upper_end_is_limited_by_the_closed_form_itself() -> None:
    # Reported deviation, not a widened tolerance: with Cx = Cx0 (1 + sigma) the A = 2 slice
    # law's own closed form exceeds Savchenko by 3.0 % at sigma = 0.042 and 3.7 % at 0.045
    # (reference: "within 3 % for 0.02..0.045, 7 % at 0.06"). The model follows the closed
    # form to 1e-5 there.
    for sigma, gap in ((0.045, 0.0372), (0.06, 0.0716)):
        model = natural_at_sigma(sigma)
        assert model.length == pytest.approx(c.icsep_length(sigma), rel=1e-4)
        assert model.length / c.savchenko_length(sigma) - 1 == pytest.approx(gap, abs=5e-4)


def _natural_length(depth: float, speed: float) -> float:
    model = CavityModel(CavityParams(initial_state="empty"))
    inp = inputs(depth=depth, speed=speed)
    model.initialize(inp)
    follow(model, inp, 0.06)
    return model.length


def test_fig10_natural_length_falls_with_depth_and_rises_with_speed() -> None:
    by_depth = [_natural_length(d, 70.0) for d in (0.0, 5.0, 10.0, 20.0)]
    by_speed = [_natural_length(5.0, v) for v in (55.0, 70.0, 85.0)]
    assert np.all(np.diff(by_depth) < 0)
    assert np.all(np.diff(by_speed) > 0)
    for d, length in zip((0.0, 5.0, 10.0, 20.0), by_depth, strict=True):
        sigma = (1000 * 9.81 * d + 101000 - 2450) / (0.5 * 1000 * 70**2)
        assert length == pytest.approx(c.icsep_length(sigma), rel=1e-3)


def test_natural_cavity_without_gas() -> None:
    model = CavityModel()
    inp = inputs(depth=5.0)
    model.initialize(inp)
    follow(model, inp, 0.05)
    assert model.gas_mass == 0.0
    assert model.pressure == 2450.0
    assert model.gas_pressure == 0.0
    assert model.regime == 0
    assert model.leakage_volume_flow == 0.0 and model.leakage_mass_flow == 0.0
    assert model.sigma_c == pytest.approx(model.sigma_v)
    assert model.length == pytest.approx(c.icsep_length(model.sigma_v), rel=1e-4)


def test_steady_initial_state_equals_grown_natural_cavity() -> None:
    steady = CavityModel()
    steady.initialize(inputs(depth=5.0))
    grown = CavityModel(CavityParams(initial_state="empty"))
    inp = inputs(depth=5.0)
    grown.initialize(inp)
    follow(grown, inp, 0.06)
    assert steady.length == pytest.approx(grown.length, rel=1e-6)
    assert steady.max_diameter == pytest.approx(grown.max_diameter, rel=1e-6)
    assert steady.volume == pytest.approx(grown.volume, rel=1e-4)
    assert steady.time == 0.0
    assert steady.n_slices == pytest.approx(1.0834 / 0.007, abs=2)


def test_volume_matches_the_closed_form_profile() -> None:
    model = natural_at_sigma(0.03)
    q = 0.5 * 1000 * 70**2
    sn = math.pi * (DN / 2) ** 2
    rate = math.pi * math.sqrt(0.82 * 1.03) * DN / 2 * 70
    acc = math.pi * 0.03 * q / 1000
    tau = 2 * rate / acc
    exact = 70 * (sn * tau + rate * tau**2 / 2 - acc * tau**3 / 6)
    assert model.volume == pytest.approx(exact, rel=1e-4)
