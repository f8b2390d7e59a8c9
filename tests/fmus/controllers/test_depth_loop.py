"""Depth loop (paper Eq. 37) on an ideal pitch model: theta = theta_ref, d' = -V sin(theta)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmus.common.errors import ModelInputError
from fmus.controllers.depth_loop import DepthLoop

V = 70.0


def fly(ctrl: DepthLoop, dt: float, t_end: float, depth_ref: float = 5.0,
        depth0: float = 0.0) -> dict[str, np.ndarray]:
    """theta_ref is held over each step, so d += -V sin(theta) dt is exact."""
    n = int(round(t_end / dt))
    depth, rate = depth0, 0.0
    out = {k: np.empty(n) for k in ("t", "depth", "theta")}
    for k in range(n):
        theta = ctrl.step(dt, depth_ref=depth_ref, depth=depth, depth_rate=rate)
        out["t"][k], out["depth"][k], out["theta"][k] = k * dt, depth, theta
        rate = -V * math.sin(theta)
        depth += rate * dt
    return out


def step_metrics(res: dict[str, np.ndarray], target: float) -> dict[str, float]:
    t, d = res["t"], res["depth"]
    rise = t[np.argmax(d >= 0.9 * target)] - t[np.argmax(d >= 0.1 * target)]
    outside = np.nonzero(np.abs(d - target) > 0.02 * target)[0]
    settle = t[outside[-1] + 1]
    return {"overshoot": d.max() - target, "rise": rise, "settle": settle}


@pytest.mark.parametrize("dt", [1e-3, 1e-2, 5e-2])
def test_5m_step_without_overshoot(dt: float) -> None:
    res = fly(DepthLoop(), dt, 12.0)
    m = step_metrics(res, 5.0)
    # Measured (dt = 1e-3 and 1e-2): overshoot < 0, rise 2.92 s, settling 5.07 s
    # (paper: about 3 s and 5 s, no overshoot).
    assert m["overshoot"] < 0.01
    assert 2.8 < m["rise"] < 3.05
    assert 4.9 < m["settle"] < 5.25
    assert abs(res["depth"][-1] - 5.0) < 1e-3


def test_going_deeper_needs_nose_down() -> None:
    ctrl = DepthLoop()
    ctrl.step(1e-2, depth_ref=5.0, depth=0.0, depth_rate=0.0)
    assert ctrl.step(1e-2, depth_ref=5.0, depth=0.0, depth_rate=0.0) < 0.0
    up = DepthLoop()
    up.step(1e-2, depth_ref=0.0, depth=5.0, depth_rate=0.0)
    assert up.step(1e-2, depth_ref=0.0, depth=5.0, depth_rate=0.0) > 0.0


def test_paper_literal_law_overshoots_and_creeps_back() -> None:
    # Without the flight-path feed-forward the transition error is integrated and paid
    # back as an overshoot with a ~10 s tail (slow pole near -0.1 1/s); measured 7.5 cm,
    # 4.0 cm still at 15 s: the paper's "steady error about 0.05 m".
    res = fly(DepthLoop(rate_feedforward=False), 1e-3, 15.0)
    m = step_metrics(res, 5.0)
    assert 0.06 < m["overshoot"] < 0.09
    assert 0.03 < res["depth"][-1] - 5.0 < 0.05


def test_td_factor_sets_the_speed() -> None:
    slow = step_metrics(fly(DepthLoop(a_td=0.8), 1e-2, 15.0), 5.0)
    fast = step_metrics(fly(DepthLoop(a_td=2.0), 1e-2, 15.0), 5.0)
    # Rise of a critically damped pair is 3.36 / a.
    assert slow["rise"] == pytest.approx(3.36 / 0.8, rel=0.03)
    assert fast["rise"] == pytest.approx(3.36 / 2.0, rel=0.03)


def test_pitch_limit_and_anti_windup() -> None:
    # A 50 m step asks for more than the 0.2 rad limit for about 2.6 s.
    results = {mode: fly(DepthLoop(anti_windup=mode), 1e-3, 30.0, depth_ref=50.0)
               for mode in ("clamping", "back_calculation", "none")}
    for res in results.values():
        assert np.max(np.abs(res["theta"])) <= 0.2
        assert np.mean(res["theta"] == -0.2) > 0.05
    over = {mode: step_metrics(res, 50.0)["overshoot"] for mode, res in results.items()}
    # Measured: 0.098 m (clamping), 0.029 m (back-calculation), 0.94 m (none). What is
    # left with anti-windup is error gathered outside saturation while the vehicle
    # lagged a TD trajectory it could not fly.
    assert over["clamping"] < 0.12
    assert over["back_calculation"] < 0.04
    assert over["none"] > 0.8


def test_bumpless_start_holds_depth() -> None:
    res = fly(DepthLoop(), 1e-2, 2.0, depth_ref=3.0, depth0=3.0)
    assert np.all(res["theta"] == 0.0)
    # Without it the TD starts at 0 and would climb to the surface first.
    cold = fly(DepthLoop(bumpless_start=False), 1e-2, 2.0, depth_ref=3.0, depth0=3.0)
    assert cold["theta"].max() > 0.1


@pytest.mark.parametrize("name", ["depth_ref", "depth", "depth_rate"])
def test_non_finite_input_names_the_variable(name: str) -> None:
    inputs = {"depth_ref": 5.0, "depth": 0.0, "depth_rate": 0.0, name: math.nan}
    with pytest.raises(ModelInputError, match=f"{name} = nan"):
        DepthLoop().step(1e-3, **inputs)


def test_paper_gains_are_the_defaults() -> None:
    p = DepthLoop().params
    assert (p.kp, p.ki, p.kd) == (0.0524, 0.0052, 0.0122)


def test_trim_pitch_is_commanded_at_rest_and_in_steady_flight() -> None:
    """With the trim pitch the loop commands it before its first step and, once the
    vehicle holds the commanded depth, with no integral left to supply it."""
    trim = 0.0446
    ctrl = DepthLoop(trim_pitch=trim)
    assert ctrl.theta_ref == trim
    for _ in range(200):
        theta = ctrl.step(1e-2, depth_ref=5.0, depth=5.0, depth_rate=0.0)
    assert theta == pytest.approx(trim, abs=1e-12)
    assert ctrl.integral == 0.0
    assert ctrl.signals()["trim_pitch"] == trim


def test_trim_pitch_inside_the_pitch_limit() -> None:
    with pytest.raises(ModelInputError, match="trim_pitch"):
        DepthLoop(trim_pitch=0.3)
    with pytest.raises(ModelInputError, match="trim_pitch"):
        DepthLoop(trim_pitch=float("nan"))
