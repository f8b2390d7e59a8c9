"""speed_max_dev_m_s: the largest |V - V_command| after the start transient, on synthetic
signals."""

from __future__ import annotations

import numpy as np
import pytest

from cosim.metrics import ROLES, compute_metrics


def _metrics(t, signals, roles):
    return compute_metrics(t, signals.get, roles)


def test_largest_deviation_after_the_transient():
    t = np.linspace(0.0, 10.0, 1001)
    speed = 70.0 + 0.2 * np.sin(t)
    speed[t < 0.5] = 60.0  # the start transient is excluded
    speed[t == 3.0] = 70.7  # one sample off by 0.7 m/s counts
    command = np.full_like(t, 70.0)
    out = _metrics(t, {"vehicle.speed": speed, "speed.speed_command": command},
                   {"speed": "vehicle.speed", "speed_ref": "speed.speed_command"})
    assert out["speed_max_dev_m_s"] == pytest.approx(0.7)


def test_command_as_a_number_and_a_varying_command():
    t = np.linspace(0.0, 4.0, 401)
    command = np.where(t < 2.0, 70.0, 72.0)
    speed = command - 0.1
    speed[t >= 2.0] -= 0.3  # lags the new command by 0.4 m/s
    roles = {"speed": "v", "speed_ref": "v_ref"}
    out = _metrics(t, {"v": speed, "v_ref": command}, roles)
    assert out["speed_max_dev_m_s"] == pytest.approx(0.4)
    out = _metrics(t, {"v": speed}, {"speed": "v", "speed_ref": 69.0})
    assert out["speed_max_dev_m_s"] == pytest.approx(72.0 - 0.4 - 69.0)


def test_omitted_without_both_roles_and_declared():
    t = np.linspace(0.0, 1.0, 11)
    assert "speed_max_dev_m_s" not in _metrics(t, {"v": t}, {"speed": "v"})
    assert "speed_max_dev_m_s" not in _metrics(t, {}, {"speed": "v", "speed_ref": 70.0})
    assert {"speed", "speed_ref"} <= set(ROLES)
