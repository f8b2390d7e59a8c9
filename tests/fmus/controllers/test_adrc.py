"""ADRC pitch controller in closed loop on a double integrator with b = 1.3 b0 and an
unknown disturbance, sampled at the co-simulation step sizes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmus.common.errors import ModelInputError
from fmus.controllers.adrc import AdrcParams, AdrcPitch, limit_command
from fmus.controllers.eso import ExtendedStateObserver
from fmus.controllers.tracking_differentiator import TrackingDifferentiator

from .test_plants import simulate_pitch, uniform_grid

B0 = 468.7
B_TRUE = 1.3 * B0


def disturbance(t: float, theta: float, omega: float) -> float:
    # Unknown to the controller: a bias, a slow oscillation and a pitch stiffness.
    return -20.0 + 15.0 * math.sin(3.0 * t) - 30.0 * theta


def step_ref(t: float) -> float:
    return 0.1 if t >= 0.2 else 0.0


def sine_ref(t: float) -> float:
    # Paper Fig. 14: a sinusoidal pitch command.
    return 0.1 * math.sin(math.pi * t)


SEQUENTIAL_STEPS = [1e-4, 1e-3, 2e-3, 5e-3, 1e-2, 2e-2]


@pytest.mark.parametrize("dt", SEQUENTIAL_STEPS)
def test_step_command_is_tracked(dt: float) -> None:
    res = simulate_pitch(AdrcPitch(), uniform_grid(dt, 2.0), step_ref, B_TRUE, disturbance)
    late = res["t"] >= 1.2
    # Measured: overshoot 2.2-3.1 mrad, residual 3.3-5.2 mrad (the ESO's lag on the
    # disturbance's rate, about 3 f'/wo / kp), from dt = 1e-4 to 2e-2.
    assert res["theta"].max() - 0.1 < 4e-3
    assert np.max(np.abs(res["theta"][late] - 0.1)) < 6e-3
    assert np.max(np.abs(res["delta"])) < 0.1


@pytest.mark.parametrize("dt", SEQUENTIAL_STEPS)
def test_sine_command_is_tracked(dt: float) -> None:
    res = simulate_pitch(AdrcPitch(), uniform_grid(dt, 3.0), sine_ref, B_TRUE, disturbance)
    late = res["t"] >= 1.0
    # Against the TD output (what the SEF tracks): measured 3.8-4.7 mrad.
    assert np.max(np.abs(res["theta"][late] - res["v1"][late])) < 5e-3
    # Against the raw command the TD's own lag dominates: a^2/(s+a)^2 at pi rad/s
    # lags 35 deg, an error of 0.058 rad on a 0.1 rad sine.
    assert np.max(np.abs(res["theta"][late] - res["ref"][late])) < 0.062


@pytest.mark.parametrize("dt", [1e-3, 5e-3, 1e-2])
def test_jacobi_master_is_handled_by_the_input_delay(dt: float) -> None:
    grid = uniform_grid(dt, 3.0)
    res = simulate_pitch(AdrcPitch(observer_input_delay=1), grid, sine_ref, B_TRUE,
                         disturbance, jacobi=True)
    late = res["t"] >= 1.0
    # Measured 3.9-4.6 mrad.
    assert np.max(np.abs(res["theta"][late] - res["v1"][late])) < 5e-3


def test_jacobi_master_without_the_input_delay_fails_at_coarse_steps() -> None:
    # Why observer_input_delay exists: the ESO is told the wrong input was applied.
    res = simulate_pitch(AdrcPitch(), uniform_grid(1e-2, 3.0), sine_ref, B_TRUE, disturbance,
                         jacobi=True)
    late = res["t"] >= 1.0
    assert np.max(np.abs(res["theta"][late] - res["v1"][late])) > 0.1


def _changing_grid() -> np.ndarray:
    pieces = [np.arange(1000) * 1e-3, 1.0 + np.arange(200) * 5e-3,
              2.0 + np.arange(10000) * 1e-4, 3.0 + np.arange(101) * 1e-2]
    return np.concatenate(pieces)


def test_step_size_change_mid_run() -> None:
    grid = _changing_grid()
    res = simulate_pitch(AdrcPitch(), grid, sine_ref, B_TRUE, disturbance)
    ref_run = simulate_pitch(AdrcPitch(), uniform_grid(1e-3, 4.0), sine_ref, B_TRUE,
                             disturbance)
    after_start = res["t"] >= 0.05
    # No jump in the rudder at the switches: after the first 50 ms (largest change 2.8 mrad
    # per call) measured at most 0.93 mrad per call; the motion stays within 1.2 mrad of
    # the fixed-step run.
    jumps = np.abs(np.diff(res["delta"]))[after_start[1:]]
    assert jumps.max() < 1.5e-3
    theta_fixed = np.interp(res["t"], ref_run["t"], ref_run["theta"])
    assert np.max(np.abs(res["theta"] - theta_fixed)[res["t"] >= 0.5]) < 2e-3
    late = res["t"] >= 1.0
    assert np.max(np.abs(res["theta"][late] - res["v1"][late])) < 5e-3


def test_discrete_matrices_are_cached_per_step_size() -> None:
    ctrl = AdrcPitch()
    for dt in (1e-3, 2e-3, 1e-3):
        ctrl.step(dt, theta_ref=0.1, theta=0.0, omega_z=0.0)
    assert set(ctrl._eso._cache._items) == {1e-3, 2e-3}


class _WindupAdrc:
    """The same ADRC but with the UNLIMITED command fed to the observer (the classic
    mistake): the observer then believes the rudder delivers what it cannot."""

    def __init__(self) -> None:
        p = AdrcParams()
        self.td = TrackingDifferentiator(a=p.a_td)
        self.eso = ExtendedStateObserver(wo=p.wo, b0=p.b0)
        self.p, self.delta, self.unlimited, self.started = p, 0.0, 0.0, False

    def step(self, dt: float, *, theta_ref: float, theta: float, omega_z: float) -> float:
        p = self.p
        if not self.started:
            self.td.reset(theta, omega_z)
            self.eso.reset(theta, omega_z, 0.0)
            self.started = True
        v1, v2 = self.td.step(dt, theta_ref)
        z1, z2, z3 = self.eso.step(dt, theta, self.unlimited)
        self.unlimited = (p.kp * (v1 - z1) + p.kw * (v2 - z2) - z3) / p.b0
        self.delta = limit_command(self.unlimited, self.delta, dt, p.max_deflection,
                                   p.max_rate)
        return self.delta


def _overload(t: float, theta: float, omega: float) -> float:
    # A stiff plant and, for 1.5 s, a moment the 0.35 rad rudder cannot balance
    # (it would need 0.5 b0 / b = 0.385 rad).
    return -200.0 * theta - (0.5 * B0 if 0.5 <= t < 2.0 else 0.0)


def test_saturation_does_not_wind_up() -> None:
    grid = uniform_grid(1e-3, 4.0)
    good = simulate_pitch(AdrcPitch(), grid, lambda t: 0.0, B_TRUE, _overload)
    bad = simulate_pitch(_WindupAdrc(), grid, lambda t: 0.0, B_TRUE, _overload)
    loaded = (good["t"] > 0.6) & (good["t"] < 2.0)
    assert np.mean(np.abs(good["delta"][loaded]) >= 0.35) > 0.5  # really saturated
    after = good["t"] >= 2.0

    def recovery(res) -> float:
        outside = np.nonzero(np.abs(res["theta"][after]) > 5e-3)[0]
        return res["t"][after][outside[-1]] - 2.0

    # Measured: overshoot 0.030 rad and 0.49 s back within 5 mrad, against 0.98 rad and
    # 1.21 s for the observer fed the unlimited command.
    assert good["theta"][after].max() < 0.04
    assert recovery(good) < 0.55
    assert bad["theta"][after].max() > 0.5
    assert recovery(bad) > 2.0 * recovery(good)


def test_rudder_limits_are_respected() -> None:
    ctrl = AdrcPitch(max_deflection=0.03, max_rate=1.0)
    dt = 1e-3
    res = simulate_pitch(ctrl, uniform_grid(dt, 1.0), lambda t: 0.5 if t > 0.1 else 0.0,
                         B_TRUE, disturbance)
    rates = np.abs(np.diff(res["delta"])) / dt
    assert np.max(np.abs(res["delta"])) <= 0.03
    assert np.max(rates) <= 1.0 * (1 + 1e-9)
    # Both limits really bind.
    assert np.any(np.abs(res["delta"]) == 0.03)
    assert np.any(rates > 1.0 * (1 - 1e-9))


def test_positive_error_gives_positive_rudder() -> None:
    # delta_h > 0 pitches the nose up (docs/conventions.md), so b0 > 0.
    ctrl = AdrcPitch()
    assert ctrl.step(1e-3, theta_ref=0.1, theta=0.0, omega_z=0.0) > 0.0
    assert AdrcPitch().step(1e-3, theta_ref=-0.1, theta=0.0, omega_z=0.0) < 0.0


def test_bumpless_start_and_signals() -> None:
    ctrl = AdrcPitch()
    delta = ctrl.step(1e-3, theta_ref=0.2, theta=0.2, omega_z=0.0)
    assert delta == 0.0
    assert ctrl.v1 == 0.2 and ctrl.z1 == 0.2
    sig = ctrl.signals()
    assert set(sig) == {"delta_h", "delta_unlimited", "v1", "v2", "z1", "z2", "z3"}
    assert sig["delta_h"] == ctrl.delta_h == delta


def test_paper_betas_are_accepted() -> None:
    ctrl = AdrcPitch(betas=(450.0, 67500.0, 3375000.0))
    assert ctrl.params.wo == 150.0
    with pytest.raises(ModelInputError, match="bandwidth form"):
        AdrcPitch(betas=(450.0, 67500.0, 1e6))


@pytest.mark.parametrize("name", ["theta_ref", "theta", "omega_z"])
def test_non_finite_input_names_the_variable(name: str) -> None:
    inputs = {"theta_ref": 0.0, "theta": 0.0, "omega_z": 0.0, name: math.nan}
    with pytest.raises(ModelInputError, match=f"{name} = nan"):
        AdrcPitch().step(1e-3, **inputs)


def test_reset_restarts() -> None:
    ctrl = AdrcPitch()
    first = [ctrl.step(1e-3, theta_ref=0.1, theta=0.0, omega_z=0.0) for _ in range(50)]
    ctrl.reset()
    again = [ctrl.step(1e-3, theta_ref=0.1, theta=0.0, omega_z=0.0) for _ in range(50)]
    assert first == again


def test_observer_input_delay_accepts_whole_numbers_only() -> None:
    # FMU parameters may arrive as floats.
    assert AdrcPitch(observer_input_delay=1.0).params.observer_input_delay == 1
    assert AdrcPitch(observer_input_delay=np.int64(2)).params.observer_input_delay == 2
    for bad in (0.5, -1, math.nan):
        with pytest.raises(ModelInputError, match="observer_input_delay"):
            AdrcPitch(observer_input_delay=bad)
