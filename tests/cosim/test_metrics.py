"""Metric functions on synthetic responses with known figures."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.metrics import (
    compute_metrics,
    max_abs_deviation,
    mean_abs_error,
    overshoot,
    peak_magnitude,
    rise_time,
    settling_time,
    step_metrics,
)

TAU = 0.4
T = np.linspace(0.0, 10.0, 100_001)


def first_order(t, final=5.0, tau=TAU):
    return final * (1.0 - np.exp(-t / tau))


def second_order(t, zeta=0.3, wn=4.0, final=1.0):
    wd = wn * math.sqrt(1 - zeta**2)
    phi = math.acos(zeta)
    return final * (1 - np.exp(-zeta * wn * t) * np.sin(wd * t + phi) / math.sqrt(1 - zeta**2))


def test_first_order_step_response():
    y = first_order(T)
    assert rise_time(T, y, 0.0, 5.0) == pytest.approx(TAU * math.log(9.0), rel=1e-6)
    assert settling_time(T, y, 0.0, 5.0) == pytest.approx(TAU * math.log(50.0), abs=2e-4)
    assert overshoot(T, y, 0.0, 5.0) == 0.0


def test_a_step_down_is_measured_the_same_way():
    y = 5.0 - first_order(T)
    assert rise_time(T, y, 5.0, 0.0) == pytest.approx(TAU * math.log(9.0), rel=1e-6)
    assert settling_time(T, y, 5.0, 0.0) == pytest.approx(TAU * math.log(50.0), abs=2e-4)


def test_second_order_overshoot_and_settling():
    zeta, wn = 0.3, 4.0
    y = second_order(T, zeta, wn)
    expected = math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    assert overshoot(T, y, 0.0, 1.0) == pytest.approx(expected, rel=1e-4)
    ts = settling_time(T, y, 0.0, 1.0)
    # the envelope bound 4/(zeta wn) is the classic estimate; the true value is below it
    assert 2.0 < ts < 4.0 / (zeta * wn)
    assert np.all(np.abs(y[T >= ts] - 1.0) <= 0.02)
    assert np.abs(y[T < ts][-1] - 1.0) > 0.02


def test_never_settling_gives_nan():
    y = np.sin(T)
    assert math.isnan(settling_time(T, y, 0.0, 1.0))
    assert math.isnan(rise_time(T, 0.5 * first_order(T) / 5.0, 0.0, 1.0))  # stops at 0.5


def test_steady_state_error_over_the_last_tenth():
    y = np.where(T >= 9.0, 4.9, 0.0)
    assert mean_abs_error(T, y, 5.0) == pytest.approx(0.1)


def test_deviation_and_peak():
    length = 1.8 + np.where(T < 0.5, 1.0, 0.05 * np.sin(T))
    assert max_abs_deviation(T, length, 1.8, 0.5) == pytest.approx(0.05, rel=1e-3)
    assert peak_magnitude(np.array([3.0, 0.0]), np.array([4.0, -1.0])) == 5.0
    assert math.isnan(peak_magnitude())


def test_step_metrics_find_a_delayed_step():
    ref = np.where(T >= 1.0, 5.0, 0.0)
    y = np.where(T >= 1.0, first_order(T - 1.0), 0.0)
    m = step_metrics(T, y, ref)
    assert m["rise_time"] == pytest.approx(TAU * math.log(9.0), rel=1e-4)
    assert m["settling_time"] == pytest.approx(TAU * math.log(50.0), abs=2e-4)


def test_compute_metrics_from_roles_omits_what_is_not_recorded():
    signals = {"vehicle.depth": first_order(T), "depth.depth_ref": np.full(T.shape, 5.0),
               "cavity.cavity.length": np.full(T.shape, 1.85),
               "vehicle.planing.force.y": np.array([0.0] * (T.size - 1) + [30.0]),
               "vehicle.planing.force.z": np.array([0.0] * (T.size - 1) + [40.0])}
    roles = {"depth": "vehicle.depth", "depth_ref": "depth.depth_ref",
             "cavity_length": "cavity.cavity.length", "cavity_length_ref": 1.8,
             "planing_force": ["vehicle.planing.force.y", "vehicle.planing.force.z"],
             "planing_moment": "vehicle.planing.moment.z"}
    m = compute_metrics(T, signals.get, roles)
    assert m["depth_rise_time_s"] == pytest.approx(TAU * math.log(9.0), rel=1e-6)
    assert m["depth_settling_time_s"] == pytest.approx(TAU * math.log(50.0), abs=2e-4)
    assert m["depth_overshoot_m"] == 0.0
    assert m["depth_steady_state_error_m"] == pytest.approx(0.0, abs=1e-9)
    assert m["cavity_length_mean_m"] == pytest.approx(1.85)
    assert m["cavity_length_max_dev_m"] == pytest.approx(0.05)
    assert m["planing_force_peak_N"] == 50.0
    assert "planing_moment_peak_Nm" not in m  # not recorded
    assert m["status"] == "ok"


def test_nan_metrics_become_none():
    m = compute_metrics(T, {"d": np.sin(T), "r": np.full(T.shape, 1.0)}.get,
                        {"depth": "d", "depth_ref": "r"}, status="discard at t=1")
    assert m["depth_settling_time_s"] is None and m["status"] == "discard at t=1"
