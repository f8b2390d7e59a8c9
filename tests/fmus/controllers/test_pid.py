"""PID pitch controller (paper Eq. 60): sign, gains, limits, anti-windup."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmus.common.errors import ModelInputError
from fmus.controllers.pid import PidPitch

from .test_plants import simulate_pitch, uniform_grid

B0 = 468.7


def damped(t: float, theta: float, omega: float) -> float:
    # The pitch damping the cavitator gives the vehicle, plus an unknown bias moment.
    return -5.0 * omega - 20.0


def test_paper_gains_and_sign() -> None:
    ctrl = PidPitch()
    assert (ctrl.params.kp, ctrl.params.ki, ctrl.params.kd) == (0.35, 0.275, 0.0)
    # Positive error (nose must come up) -> positive (nose-up) rudder, proportional part
    # plus one backward-rectangle integral increment.
    delta = ctrl.step(1e-3, theta_ref=0.01, theta=0.0, omega_z=0.0)
    assert delta == pytest.approx(0.35 * 0.01 + 0.275 * 0.01 * 1e-3, rel=1e-12)
    assert PidPitch().step(1e-3, theta_ref=0.0, theta=0.01, omega_z=0.0) < 0.0


def test_integral_accumulates_error_times_dt() -> None:
    ctrl = PidPitch()
    for _ in range(400):
        ctrl.step(2.5e-3, theta_ref=0.02, theta=0.0, omega_z=0.0)
    assert ctrl.integral == pytest.approx(0.275 * 0.02 * 1.0, rel=1e-12)
    assert ctrl.delta_h == pytest.approx(0.35 * 0.02 + 0.275 * 0.02, rel=1e-12)


def test_rate_gain_damps() -> None:
    # Nose-up rate -> nose-down rudder when kd > 0.
    assert PidPitch(kd=0.02).step(1e-3, theta_ref=0.0, theta=0.0, omega_z=1.0) < 0.0


@pytest.mark.parametrize("dt", [1e-4, 1e-3, 1e-2])
def test_closed_loop_on_a_damped_pitch_plant_removes_the_bias(dt: float) -> None:
    res = simulate_pitch(PidPitch(), uniform_grid(dt, 10.0), lambda t: 0.1 if t >= 0.2 else 0.0,
                         B0, damped)
    # Measured: overshoot 15-32 mrad; |error| 1.0 mrad after 6 s and 0.06 mrad after 9.5 s.
    assert res["theta"].max() - 0.1 < 0.04
    assert np.max(np.abs(res["theta"][res["t"] >= 6.0] - 0.1)) < 1.5e-3
    assert np.max(np.abs(res["theta"][res["t"] >= 9.5] - 0.1)) < 1e-4


def test_pi_alone_is_unstable_on_an_undamped_double_integrator() -> None:
    # The claim in the module doc: s^3 + b kp s + b ki has no s^2 term.
    free = PidPitch(max_deflection=1e9, max_rate=math.inf)
    res = simulate_pitch(free, uniform_grid(1e-3, 5.0), lambda t: 0.01, B0,
                         lambda t, th, w: 0.0)
    early = np.abs(res["theta"][(res["t"] >= 1.0) & (res["t"] < 2.0)] - 0.01).max()
    late = np.abs(res["theta"][res["t"] >= 4.0] - 0.01).max()
    assert late > 1.5 * early
    damped_pid = simulate_pitch(PidPitch(kd=0.02), uniform_grid(1e-3, 5.0), lambda t: 0.01, B0,
                                lambda t, th, w: 0.0)
    assert np.abs(damped_pid["theta"][damped_pid["t"] >= 4.0] - 0.01).max() < 1e-4


def _unreachable(mode: str) -> dict[str, np.ndarray]:
    # A stiff plant the 0.05 rad rudder can hold at most 0.047 rad away from 0: a 0.3 rad
    # command keeps it saturated for 4 s, then the command returns to 0.
    ctrl = PidPitch(anti_windup=mode, max_deflection=0.05)
    ref = lambda t: 0.3 if t < 4.0 else 0.0  # noqa: E731
    res = simulate_pitch(ctrl, uniform_grid(1e-3, 10.0), ref, B0,
                         lambda t, th, w: -20.0 * w - 500.0 * th)
    res["integral_end"] = np.array(ctrl.integral)
    return res


def _recovery(res: dict[str, np.ndarray]) -> float:
    after = res["t"] >= 4.0
    outside = np.nonzero(np.abs(res["theta"][after]) > 5e-3)[0]
    return float(res["t"][after][outside[-1]] - 4.0) if outside.size else 0.0


def test_clamping_recovers_fast_after_long_saturation() -> None:
    good, bad = _unreachable("clamping"), _unreachable("none")
    saturated = (good["t"] > 0.5) & (good["t"] < 4.0)
    assert np.all(np.abs(good["delta"][saturated]) == 0.05)
    # Measured: 0.19 s back within 5 mrad; without anti-windup the rudder is still
    # saturated 6 s later (the integral gathered 0.275 * 0.25 rad * 4 s).
    assert _recovery(good) < 0.3
    assert _recovery(bad) > 5.0
    assert np.all(bad["delta"][(bad["t"] > 4.0) & (bad["t"] < 6.0)] == 0.05)


def test_back_calculation_bounds_the_integral() -> None:
    ctrl = PidPitch(anti_windup="back_calculation", max_deflection=0.05)
    plain = PidPitch(anti_windup="none", max_deflection=0.05)
    dt, n = 1e-3, 20000
    for _ in range(n):
        for c in (ctrl, plain):
            c.step(dt, theta_ref=0.3, theta=0.047, omega_z=0.0)
    e = 0.3 - 0.047
    tt = 0.35 / 0.275  # default tracking time kp/ki
    # Fixed point of I+ = I + ki e dt + (1 - exp(-dt/Tt)) (u_sat - (kp e + I)), the exact
    # discrete form of I' = ki e + (u_sat - u_unlimited)/Tt.
    fixed = 0.05 - 0.35 * e + 0.275 * e * dt / (1.0 - math.exp(-dt / tt))
    assert ctrl.integral == pytest.approx(fixed, rel=1e-6)
    assert plain.integral == pytest.approx(0.275 * e * dt * n, rel=1e-9)


def test_limits_are_the_adrc_defaults_and_are_respected() -> None:
    ctrl = PidPitch()
    assert (ctrl.params.max_deflection, ctrl.params.max_rate) == (0.35, 20.0)
    deltas = [ctrl.step(1e-3, theta_ref=5.0, theta=0.0, omega_z=0.0) for _ in range(100)]
    assert max(deltas) == 0.35
    assert np.max(np.diff([0.0, *deltas])) <= 20.0 * 1e-3 * (1 + 1e-12)


@pytest.mark.parametrize("name", ["theta_ref", "theta", "omega_z"])
def test_non_finite_input_names_the_variable(name: str) -> None:
    inputs = {"theta_ref": 0.0, "theta": 0.0, "omega_z": 0.0, name: -math.inf}
    with pytest.raises(ModelInputError, match=f"{name} = -inf"):
        PidPitch().step(1e-3, **inputs)


def test_bad_parameters_raise() -> None:
    with pytest.raises(ModelInputError, match="anti_windup"):
        PidPitch(anti_windup="sometimes")
    with pytest.raises(ModelInputError, match="kp"):
        PidPitch(kp=-1.0)
