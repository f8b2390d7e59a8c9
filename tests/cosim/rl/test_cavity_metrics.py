"""The cavity settling metrics on synthetic signals (cosim/metrics.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.metrics import (
    cavity_max_dev_after_settling,
    cavity_settling_time,
    compute_metrics,
)

T = np.linspace(0.0, 10.0, 10001)


def growth(tau: float = 0.5, start: float = 1.08, ref: float = 1.8) -> np.ndarray:
    return ref + (start - ref) * np.exp(-T / tau)


def test_settling_time_of_a_first_order_growth():
    # |L - 1.8| = 0.72 exp(-t / 0.5) reaches 0.18 at t = 0.5 ln 4
    assert cavity_settling_time(T, growth(), 1.8) == pytest.approx(0.5 * math.log(4.0),
                                                                  abs=1e-3)


def test_settling_counts_the_last_exit():
    length = np.full(T.shape, 1.8)
    length[T < 0.3] = 1.0
    length[(T > 4.0) & (T < 4.2)] = 2.1  # leaves the band once more: settled after 4.2 s
    assert cavity_settling_time(T, length, 1.8) == pytest.approx(4.2, abs=2e-3)
    assert cavity_settling_time(T, np.full(T.shape, 1.85), 1.8) == 0.0
    never = growth()
    never[-1] = 2.5
    assert math.isnan(cavity_settling_time(T, never, 1.8))
    nan_end = growth()
    nan_end[-5:] = np.nan
    assert math.isnan(cavity_settling_time(T, nan_end, 1.8))
    assert cavity_settling_time(T, growth(), 1.8, band=0.05) == pytest.approx(
        0.5 * math.log(8.0), abs=1e-3)


def test_max_deviation_after_settling():
    length = growth() + 0.05 * np.sin(2 * math.pi * T) * (T > 5.0)
    settle = cavity_settling_time(T, length, 1.8)
    dev = cavity_max_dev_after_settling(T, length, 1.8, settle)
    window = T >= settle
    assert dev == pytest.approx(np.max(np.abs(length[window] - 1.8)))
    # the window opens at the band's edge: the deviation there is just inside 10 %
    assert 0.17 < dev <= 0.18
    late = cavity_max_dev_after_settling(T, length, 1.8, 5.0)
    assert late == pytest.approx(0.05, abs=1e-3)
    # settled before 0.5 s: the window starts at 0.5 s, as for the other cavity metrics
    quick = np.where(T < 0.1, 1.7, 1.8 + 0.01 * (T > 0.2))
    assert cavity_max_dev_after_settling(T, quick, 1.8, 0.1) == pytest.approx(0.01)
    # never settles: everything after 0.5 s
    bad = np.where(T < 9.0, 1.8, 2.5)
    assert cavity_max_dev_after_settling(T, bad, 1.8, math.nan) == pytest.approx(0.7)


def test_compute_metrics_gives_both():
    signals = {"L": growth()}
    m = compute_metrics(T, signals.get, {"cavity_length": "L", "cavity_length_ref": 1.8})
    assert m["cavity_settling_time_s"] == pytest.approx(0.5 * math.log(4.0), abs=1e-3)
    assert m["cavity_length_max_dev_m"] == pytest.approx(0.72 * math.exp(-0.5 * math.log(4.0)
                                                                         / 0.5), abs=1e-3)
    signals = {"L": np.where(T < 9.9, 1.8, 2.5)}
    m = compute_metrics(T, signals.get, {"cavity_length": "L", "cavity_length_ref": 1.8})
    assert m["cavity_settling_time_s"] is None
    assert m["cavity_length_max_dev_m"] == pytest.approx(0.7)
