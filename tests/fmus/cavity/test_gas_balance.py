"""Cavity gas: mass conservation, leakage laws and regimes, steady ventilation, blow-off,
self-oscillation (docs/physics.md §4)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmus.cavity import correlations as c
from fmus.cavity import leakage as lk
from fmus.cavity import steady
from fmus.cavity.model import CavityModel, CavityParams, steady_ventilation_for_length

from .helpers import follow, inputs

SN = math.pi * 0.0175**2


def _balance_error(model: CavityModel, m0: float) -> float:
    change = model.gas_mass - m0
    booked = model.injected_mass_total - model.leaked_mass_total
    return abs(change - booked) / max(model.injected_mass_total, 1e-30)


def test_mass_conservation_through_start_up_manoeuvre_and_pulsation() -> None:
    model = CavityModel(CavityParams(initial_state="empty"))
    inp = inputs(depth=0.0, mdot=0.15)  # strong start-up: blow-off while the cavity is tiny
    model.initialize(inp)
    follow(model, inp, 0.2)
    assert model.vented_mass_total > 0.0
    inp.cavitator_velocity = np.array([70.0, -2.0, 0.0])  # dive at 2 m/s
    inp.ventilation_mass_flow = 0.05
    follow(model, inp, 0.3)
    inp.cavitator_velocity = np.array([75.0, 0.0, 0.0])
    inp.cavitator_position = np.array([inp.cavitator_position[0], -20.0, 0.0])
    inp.ventilation_mass_flow = 0.145  # sigma_v / sigma_c > 2.7: pulsating, pinching off
    for _ in range(10):
        follow(model, inp, 0.1)
        assert _balance_error(model, 0.0) < 1e-6
    assert model.gas_mass > 0.0
    assert model.leaked_mass_total > model.vented_mass_total > 0.0


def test_mass_conservation_from_steady_start_and_when_ventilation_stops() -> None:
    mdot = steady_ventilation_for_length(1.8, 5.0, 70.0)
    model = CavityModel()
    inp = inputs(depth=5.0, mdot=mdot)
    model.initialize(inp)
    m0 = model.gas_mass
    follow(model, inp, 0.3)
    inp.ventilation_mass_flow = 0.0
    follow(model, inp, 1.0)
    assert _balance_error(model, m0) < 1e-6
    assert model.gas_mass < 0.8 * m0  # leaking down towards the natural cavity
    assert model.length < 1.75


def test_steady_ventilation_holds_the_length() -> None:
    mdot = steady_ventilation_for_length(1.8, 5.0, 70.0)
    model = CavityModel()
    inp = inputs(depth=5.0, mdot=mdot)
    model.initialize(inp)
    assert model.length == pytest.approx(1.8, rel=1e-4)
    assert model.leakage_mass_flow == pytest.approx(mdot, rel=1e-4)
    follow(model, inp, 0.5)
    assert model.length == pytest.approx(1.8, rel=1e-3)
    assert model.regime == lk.REENTRANT_JET
    assert model.sigma_c == pytest.approx(steady.sigma_for_length(1.8, model.params), rel=1e-4)


def test_empty_start_settles_to_the_steady_length() -> None:
    # dt = 1e-3 keeps this fast; the step changes the steady length by < 0.1 %.
    mdot = steady_ventilation_for_length(1.8, 5.0, 70.0)
    model = CavityModel(CavityParams(initial_state="empty", dt=1e-3))
    inp = inputs(depth=5.0, mdot=mdot)
    model.initialize(inp)
    follow(model, inp, 1.5)
    assert 1.5 < model.length < 1.8
    follow(model, inp, 8.5)
    assert model.length == pytest.approx(1.8, rel=3e-3)


# Reference: holding 1.8 m at 70 m/s, gamma 0.015, S_c law, T = 293 K needs about
# 0.5 / 12.5 / 41 / 145 g/s at 0 / 5 / 10 / 20 m.
REFERENCE_G_S = {0.0: 0.5, 5.0: 12.5, 10.0: 41.0, 20.0: 145.0}


@pytest.mark.parametrize("depth", [5.0, 10.0, 20.0])
def test_steady_ventilation_matches_reference_within_10_percent(depth: float) -> None:
    got = 1e3 * steady_ventilation_for_length(1.8, depth, 70.0)
    assert got == pytest.approx(REFERENCE_G_S[depth], rel=0.10)


def test_steady_ventilation_at_the_surface() -> None:
    # At 0 m sigma_v / sigma_c = 1.12, so the leakage (sigma_v / sigma_c - 1) amplifies a
    # 1.6 % difference in sigma_c (slice law vs Savchenko's, which the reference used)
    # eightfold: the model's own relations give 0.39 g/s, 22 % below the reference's 0.5.
    got = 1e3 * steady_ventilation_for_length(1.8, 0.0, 70.0)
    assert got == pytest.approx(0.39, abs=0.01)
    assert got == pytest.approx(0.5, rel=0.25)


@pytest.mark.parametrize("depth", [0.0, 5.0, 10.0, 20.0])
def test_reference_rates_follow_from_savchenko_sigma_and_diameter(depth: float) -> None:
    # The same leakage law fed with Savchenko's sigma_c and D_c reproduces the reference's
    # numbers, so the remaining gap above is only the length law.
    sigma = c.sigma_for_savchenko_length(1.8)
    p_inf = 101000 + 9810 * depth
    q = 0.5 * 1000 * 70**2
    s_c = math.pi * c.savchenko_diameter(sigma) ** 2 / 4
    flow = lk.reentrant_jet_flow(70.0, s_c, (p_inf - 2450) / q, sigma, 0.015)
    mdot = (p_inf - sigma * q - 2450) / (287.05 * 293.0) * flow
    assert 1e3 * mdot == pytest.approx(REFERENCE_G_S[depth], rel=0.02)


def test_cavitator_reference_area_leaks_about_24_times_less() -> None:
    cavity = steady_ventilation_for_length(1.8, 5.0, 70.0)
    cavitator = steady_ventilation_for_length(1.8, 5.0, 70.0,
                                              CavityParams(leakage_area="cavitator"))
    assert cavity / cavitator == pytest.approx(24.7, abs=0.5)


def test_reentrant_jet_law() -> None:
    assert lk.reentrant_jet_flow(70.0, 0.02, 0.06, 0.04, 0.015) == pytest.approx(
        0.015 * 70 * 0.02 * 0.5)
    assert lk.reentrant_jet_flow(70.0, 0.02, 0.06, 0.06, 0.015) == 0.0
    assert lk.reentrant_jet_flow(70.0, 0.02, 0.06, 0.07, 0.015) == 0.0  # never negative


def test_regime_criterion_and_twin_vortex_branch() -> None:
    fr = lk.cavitator_froude(70.0, 0.035, 9.81)
    assert fr == pytest.approx(70 / math.sqrt(9.81 * 0.035))
    assert lk.regime_criterion(0.035, fr) == pytest.approx(0.035**1.5 * fr**2)
    assert lk.regime_criterion(0.03, fr) > 40  # paper envelope: re-entrant jet only
    # A slow cavitator at low sigma_c is in the twin-vortex regime.
    speed, sigma_c, sigma_v = 10.0, 0.02, 0.5
    fr = lk.cavitator_froude(speed, 0.035, 9.81)
    assert lk.regime_criterion(sigma_c, fr) < 1.5
    q, regime = lk.leakage_flow(speed, sigma_v, sigma_c, 0.01, 0.035, 9.81, 0.015, True)
    assert regime == lk.TWIN_VORTEX
    assert q == pytest.approx(0.27 / (sigma_c**4 * fr**4) * speed * 0.035**2)
    q, regime = lk.leakage_flow(speed, sigma_v, sigma_c, 0.01, 0.035, 9.81, 0.015, False)
    assert regime == lk.REENTRANT_JET
    assert q == pytest.approx(lk.reentrant_jet_flow(speed, 0.01, sigma_v, sigma_c, 0.015))
    assert lk.leakage_flow(speed, 0.02, 0.02, 0.01, 0.035, 9.81, 0.015, True) == (0.0, lk.NATURAL)


def test_model_reports_twin_vortex_when_allowed() -> None:
    # At 10 m/s (Fr_n^2 = 291) a cavity at sigma_c < 0.029 is in the twin-vortex regime.
    cases = ((True, lk.TWIN_VORTEX, 0.0197), (False, lk.REENTRANT_JET, 0.0307))
    for allow, expected, sigma in cases:
        model = CavityModel(CavityParams(twin_vortex=allow, dt=1e-3))
        inp = inputs(depth=0.0, speed=10.0, mdot=0.3)
        model.initialize(inp)
        follow(model, inp, 0.3)
        assert model.regime == expected
        assert model.sigma_c == pytest.approx(sigma, abs=1e-4)


def test_blow_off_keeps_sigma_c_above_its_limit() -> None:
    model = CavityModel(CavityParams(initial_state="empty"))
    inp = inputs(depth=0.0, mdot=0.5)
    model.initialize(inp)
    for _ in range(20):
        follow(model, inp, 0.005)
        assert model.sigma_c >= model.params.min_sigma_c * (1 - 1e-9)
        assert math.isfinite(model.pressure) and model.pressure < model.ambient_pressure
    assert model.vented_mass_total > 0.0


@pytest.mark.parametrize("depth,pulsates", [(10.0, False), (20.0, True)])
def test_self_oscillation_beyond_paryshev_limit(depth: float, pulsates: bool) -> None:
    # sigma_v / sigma_c is 2.24 at 10 m and 3.36 at 20 m for a 1.8 m cavity; Paryshev's
    # pulsation limit is near 2.645. A 5 % ventilation kick decays below it, grows above.
    mdot = steady_ventilation_for_length(1.8, depth, 70.0)
    model = CavityModel()
    inp = inputs(depth=depth, mdot=1.05 * mdot)
    model.initialize(inp)
    follow(model, inp, 0.02)
    inp.ventilation_mass_flow = mdot
    lengths = []
    for _ in range(150):
        follow(model, inp, 0.01)
        lengths.append(model.length)
    early, late = np.ptp(lengths[:40]), np.ptp(lengths[-40:])
    if pulsates:
        assert late > 0.05 and late > 5 * early
    else:
        assert late < 0.3 * early and late < 3e-3
