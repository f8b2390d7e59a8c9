"""SpeedHold: the design equations, the start at equilibrium, the steady state, the
saturation with anti-windup and the thrust lag, on the numpy law."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmus.common import constants as c
from fmus.common.errors import ModelInputError
from fmus.controllers.speed import (
    DESIGN_SIGMA,
    DESIGN_SPEED,
    SpeedHold,
    SpeedParams,
    cavitator_drag,
    design_gains,
    drag_slope,
)
from fmus.vehicle.forces import cavitator_force

M, G = c.VEHICLE_MASS, c.GRAVITY


def fly(law: SpeedHold, seconds: float, *, dt: float = 1e-3, speed: float = 70.0,
        command: float = 70.0, sigma: float = DESIGN_SIGMA, theta: float = 0.0,
        drag_scale: float = 1.0, mass: float = M) -> tuple[np.ndarray, np.ndarray]:
    """The speed equation m dV/dt = T - D(V, sigma) - m g sin(theta), stepped like the
    co-simulation (the law from the state at the step's start, thrust held over the step);
    returns the speeds and thrusts after each step."""
    v = speed
    speeds, thrusts = [], []
    for _ in range(round(seconds / dt)):
        thrust = law.step(dt, speed=v, speed_command=command, sigma=sigma, theta=theta)
        drag = drag_scale * cavitator_drag(v, sigma)
        v += dt * (thrust - drag - mass * G * math.sin(theta)) / mass
        speeds.append(v)
        thrusts.append(thrust)
    return np.array(speeds), np.array(thrusts)


def test_drag_is_the_vehicles_cavitator_force_at_zero_rudder():
    force = cavitator_force(np.array([70.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]),
                            c.CAVITATOR_CX0 * (1.0 + 0.04), c.RHO_WATER, c.CAVITATOR_AREA)
    assert cavitator_drag(70.0, 0.04) == pytest.approx(-force[0], rel=1e-12)
    assert drag_slope(70.0, 0.04) == pytest.approx(
        (cavitator_drag(70.001, 0.04) - cavitator_drag(69.999, 0.04)) / 0.002, rel=1e-6)


def test_design_gains_give_the_stated_loop():
    d = design_gains()
    tau = SpeedParams().time_constant
    assert d.crossover == pytest.approx(1.0 / (4.0 * tau))
    assert d.kp == pytest.approx(M * d.crossover)
    k_d = drag_slope(DESIGN_SPEED, DESIGN_SIGMA)
    assert d.ki == pytest.approx(d.crossover * k_d)
    assert d.zero == pytest.approx(d.plant_pole) == pytest.approx(k_d / M)

    # the linearised loop, built independently: plant 1/(m s + k_D), PI, thrust lag
    def loop(s: complex) -> complex:
        return (d.kp + d.ki / s) / (M * s + k_d) / (tau * s + 1.0)

    def closed(w: float) -> complex:
        lw = loop(1j * w)
        return lw / (1.0 + lw)

    assert abs(closed(d.bandwidth)) == pytest.approx(1.0 / math.sqrt(2.0), rel=1e-9)
    w = np.linspace(0.01, d.bandwidth, 2000)
    assert np.all(np.abs([closed(x) for x in w[:-1]]) > 1.0 / math.sqrt(2.0))
    # the phase margin at the gain crossover
    freqs = np.linspace(0.1, 20.0, 200001)
    mags = np.abs(loop(1j * freqs))
    w_gc = freqs[np.argmin(np.abs(mags - 1.0))]
    assert math.pi + np.angle(loop(1j * w_gc)) == pytest.approx(d.phase_margin, abs=1e-4)
    # characteristic polynomial s (m s + k_D)(tau s + 1) + kp s + ki: the plant pole
    # (cancelled by the PI zero) and a double pole at -1/(2 tau), critically damped
    poly = np.polyadd(np.polymul([M, k_d, 0.0], [tau, 1.0]), [d.kp, d.ki])
    roots = np.sort(np.roots(poly).real)
    assert roots == pytest.approx([-1.0 / (2.0 * tau)] * 2 + [-k_d / M], rel=1e-4)
    # the numbers the docs state
    assert (d.crossover, d.kp, d.ki) == pytest.approx((5.0, 38.0, 285.9), rel=1e-3)
    assert math.degrees(d.phase_margin) == pytest.approx(76.3, abs=0.1)
    assert d.bandwidth == pytest.approx(6.44, abs=0.01)


def test_design_refuses_bad_numbers():
    with pytest.raises(ModelInputError, match="time_constant"):
        design_gains(time_constant=0.0)
    with pytest.raises(ModelInputError, match="crossover"):
        design_gains(crossover=-1.0)


def test_starts_at_the_equilibrium_of_the_initial_state():
    law = SpeedHold()
    thrust = law.start(speed=70.0, speed_command=70.0, sigma=0.04, theta=0.1)
    steady = cavitator_drag(70.0, 0.04) + M * G * math.sin(0.1)
    assert thrust == pytest.approx(steady, rel=1e-12)
    assert law.command == thrust and law.integral == pytest.approx(0.0, abs=1e-9)
    speeds, thrusts = fly(law, 1.0, sigma=0.04, theta=0.1)
    assert np.abs(speeds - 70.0).max() < 1e-9
    assert np.abs(thrusts - steady).max() < 1e-9


def test_bumpless_start_away_from_the_command_and_without_feedforward():
    # thrust at the equilibrium of the initial speed, command equal to it
    law = SpeedHold(feedforward=False)
    thrust = law.start(speed=65.0, speed_command=70.0, sigma=0.04, theta=0.0)
    assert thrust == pytest.approx(cavitator_drag(65.0, 0.04))
    assert law.command == thrust
    assert law.integral == pytest.approx(thrust - law.params.kp * 5.0)


@pytest.mark.parametrize("feedforward", [True, False])
def test_integral_removes_a_model_error_in_steady_state(feedforward):
    # the plant's drag is 5 % above the model's and the vehicle climbs at 0.1 rad
    law = SpeedHold(feedforward=feedforward)
    law.start(speed=70.0, speed_command=70.0, sigma=0.04, theta=0.0)
    speeds, thrusts = fly(law, 5.0, sigma=0.04, theta=0.1, drag_scale=1.05)
    needed = 1.05 * cavitator_drag(70.0, 0.04) + M * G * math.sin(0.1)
    assert abs(speeds[-1] - 70.0) < 1e-6
    assert thrusts[-1] == pytest.approx(needed, rel=1e-7)


def test_command_step_follows_the_designed_first_order_response():
    # with the feed-forward exact, a small command step is answered by the linear loop
    # T(s) = w_c / (tau s^2 + s + w_c) = (2 p)^2/(s + 2 p)^2, p = 1/(4 tau): reaching
    # 1 - (1 + 2 p t) exp(-2 p t) of the step at time t
    law = SpeedHold(feedforward=False)
    law.start(speed=70.0, speed_command=70.0, sigma=DESIGN_SIGMA, theta=0.0)
    dt = 1e-4
    speeds, _ = fly(law, 0.6, dt=dt, command=70.1)
    t = dt * np.arange(1, speeds.size + 1)
    pole = 1.0 / (2.0 * law.params.time_constant)
    expected = 70.0 + 0.1 * (1.0 - (1.0 + pole * t) * np.exp(-pole * t))
    assert np.abs(speeds - expected).max() < 0.1 * 0.03


def test_thrust_lag_is_exact_for_a_held_command():
    law = SpeedHold(kp=0.0, zero=0.0, feedforward=False)
    law.start(speed=70.0, speed_command=70.0, sigma=0.0, theta=0.0)
    t0 = law.thrust
    # kp = ki = 0 and no feed-forward: the command is the integral's start value t0
    law.step(0.01, speed=70.0, speed_command=70.0, sigma=0.0, theta=0.0)
    assert law.thrust == pytest.approx(t0)
    # a command jump through set_state: the lag answers with exp(-dt / tau)
    state = law.get_state()
    state["command"] = np.array(t0 + 100.0)
    law.set_state(state)
    law.step(0.02, speed=70.0, speed_command=70.0, sigma=0.0, theta=0.0)
    assert law.thrust == pytest.approx(t0 + 100.0 * (1.0 - math.exp(-0.02 / 0.05)), rel=1e-12)


def test_saturation_holds_the_limit_and_the_integral_does_not_wind_up():
    # a limit below the drag: the vehicle slows at full thrust
    law = SpeedHold(max_thrust=1500.0)
    law.start(speed=70.0, speed_command=70.0, sigma=DESIGN_SIGMA, theta=0.0)
    assert law.thrust == 1500.0 and law.command == 1500.0
    integral_at_start = law.integral  # the command starts on the limit (bumpless)
    speeds, thrusts = fly(law, 2.0)
    assert law.saturated and law.command == 1500.0 and law.command_unlimited > 1500.0
    assert thrusts.max() <= 1500.0
    assert speeds[-1] < 69.0
    # clamping: an error pushing further into the limit is not integrated
    assert law.integral == integral_at_start

    wound = SpeedHold(max_thrust=1500.0, anti_windup="none")
    wound.start(speed=70.0, speed_command=70.0, sigma=DESIGN_SIGMA, theta=0.0)
    fly(wound, 2.0)
    assert wound.integral > law.integral + 1000.0  # without anti-windup it runs away


def test_recovery_after_saturation_is_prompt_with_anti_windup():
    # 3 s at a low limit, then the limit is lifted (same state, new law): the clamped loop
    # returns to the command without the overshoot of a wound-up integral
    def run(mode: str) -> float:
        law = SpeedHold(max_thrust=1800.0, anti_windup=mode)
        law.start(speed=70.0, speed_command=70.0, sigma=DESIGN_SIGMA, theta=0.0)
        speeds, _ = fly(law, 3.0)
        free = SpeedHold(anti_windup=mode)
        free.set_state(law.get_state())
        after, _ = fly(free, 3.0, speed=float(speeds[-1]))
        assert abs(after[-1] - 70.0) < 1e-3
        return float(after.max() - 70.0)

    overshoot_clamped, overshoot_none = run("clamping"), run("none")
    assert overshoot_clamped < 0.05
    assert overshoot_none > 5.0 * max(overshoot_clamped, 0.01)


def test_minimum_thrust_no_reverse_thrust():
    law = SpeedHold()
    law.start(speed=90.0, speed_command=50.0, sigma=DESIGN_SIGMA, theta=0.0)
    _, thrusts = fly(law, 0.5, speed=90.0, command=50.0)
    assert thrusts.min() >= 0.0


def test_refuses_bad_inputs_and_parameters():
    law = SpeedHold()
    with pytest.raises(ModelInputError, match="speed"):
        law.step(1e-3, speed=math.nan, speed_command=70.0, sigma=0.0, theta=0.0)
    with pytest.raises(ModelInputError, match="dt"):
        law.step(0.0, speed=70.0, speed_command=70.0, sigma=0.0, theta=0.0)
    with pytest.raises(ModelInputError, match="thrust limits"):
        SpeedParams(min_thrust=10.0, max_thrust=5.0)
    with pytest.raises(ModelInputError, match="time_constant"):
        SpeedParams(time_constant=0.0)


def test_state_round_trip():
    law = SpeedHold()
    law.start(speed=69.0, speed_command=70.0, sigma=0.04, theta=0.05)
    fly(law, 0.1, speed=69.0, sigma=0.04, theta=0.05)
    saved = law.get_state()
    a = law.step(1e-3, speed=69.5, speed_command=70.0, sigma=0.04, theta=0.05)
    other = SpeedHold()
    other.set_state(saved)
    b = other.step(1e-3, speed=69.5, speed_command=70.0, sigma=0.04, theta=0.05)
    assert a == b and law.signals() == other.signals()
    with pytest.raises(ValueError, match="state keys"):
        other.set_state({"thrust": np.array(1.0)})


def test_reset_returns_to_the_state_after_construction():
    law = SpeedHold(max_thrust=2500.0)
    fresh = law.signals()
    law.start(speed=60.0, speed_command=70.0, sigma=0.1, theta=0.2)
    fly(law, 0.2, speed=60.0, sigma=0.1, theta=0.2)
    law.reset()
    assert law.signals() == fresh
