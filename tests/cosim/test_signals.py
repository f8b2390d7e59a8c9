"""Command signals: values of every kind at the communication points."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.signals import parse_signal


def make(**table):
    signal, problems = parse_signal("s", {"targets": "a.u", **table})
    assert problems == [] and signal is not None
    return signal


def test_constant_and_boolean_constant():
    assert make(kind="constant", value=1.8).evaluate(np.array([0.0, 5.0])).tolist() == [1.8, 1.8]
    assert make(kind="constant", value=True).value_at(3.0) == 1.0
    assert make(kind="constant", value=1.8).is_constant


def test_step_switches_at_its_time_despite_rounding():
    s = make(kind="step", initial=0.0, final=5.0, time=0.3)
    t = np.arange(6) * 0.1  # 3 * 0.1 = 0.30000000000000004 and 0.3 must agree
    assert s.evaluate(t).tolist() == [0, 0, 0, 5, 5, 5]
    assert s.value_at(0.3) == 5.0 and s.value_at(0.29999) == 0.0


def test_ramp():
    s = make(kind="ramp", initial=1.0, final=3.0, start=1.0, duration=2.0)
    assert s.evaluate(np.array([0.0, 1.0, 2.0, 3.0, 4.0])).tolist() == [1, 1, 2, 3, 3]
    assert make(kind="ramp", final=2.0, duration=0.0, start=1.0).evaluate(
        np.array([0.5, 1.0])).tolist() == [0, 2]


def test_sine_with_frequency_or_omega():
    t = np.linspace(0, 2, 9)
    a = make(kind="sine", offset=70.0, amplitude=5.0, omega=3.0)
    np.testing.assert_allclose(a.evaluate(t), 70 + 5 * np.sin(3 * t))
    b = make(kind="sine", amplitude=0.02, frequency=1.0, phase=math.pi / 2)
    np.testing.assert_allclose(b.evaluate(t), 0.02 * np.cos(2 * math.pi * t), atol=1e-15)


def test_table_linear_and_hold():
    lin = make(kind="table", time=[0.0, 1.0, 1.0, 2.0], value=[0.0, 1.0, 5.0, 7.0])
    np.testing.assert_allclose(lin.evaluate(np.array([-1, 0.5, 0.999, 1.0, 1.5, 3.0])),
                               [0.0, 0.5, 0.999, 5.0, 6.0, 7.0])
    hold = make(kind="table", time=[0.0, 0.05], value=[1.0, 1e9], interpolation="hold")
    assert hold.evaluate(np.array([0.0, 0.04, 0.05, 1.0])).tolist() == [1.0, 1.0, 1e9, 1e9]
    assert hold.evaluate(np.array([0.01 * 5])).tolist() == [1e9]


@pytest.mark.parametrize("table, fragment", [
    ({"kind": "sine", "amplitude": 1.0}, "exactly one of frequency"),
    ({"kind": "table", "time": [0, 1], "value": [0, 1], "interpolation": "cubic"},
     "interpolation must be"),
    ({"kind": "step", "final": "x"}, "final must be a finite number"),
    ({"kind": "step", "final": float("nan")}, "final must be a finite number"),
])
def test_problems(table, fragment):
    signal, problems = parse_signal("s", {"targets": "a.u", **table})
    assert signal is None and any(fragment in p for p in problems)
