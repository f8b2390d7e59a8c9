"""The full 6-DOF loop: a dive and a 20 degree turn with ADRC pitch and heading."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from cosim.master import simulate
from cosim.system import load_system
from fmus.vehicle.trim import TrimCondition, solve_trim


def test_turn_dive_adrc_turns_without_losing_depth_cavity_or_roll(fmu_dir: Path) -> None:
    # the 1 ms step keeps the controllers' sampling (docs/master.md), a tenth of the steps
    result = simulate(load_system("turn-dive-adrc", fmu_dir=fmu_dir, step=1e-3),
                      progress=False)
    assert result.ok, result.status_line()
    m = result.metrics()
    assert m["heading_overshoot_deg"] <= 2.0
    assert m["heading_settling_time_s"] <= 4.0
    assert m["roll_max_abs_deg"] <= 5.0
    # with the turn's trim pitch the depth loop neither overshoots nor pays back an
    # integral after the turn (without it: 0.028 m of overshoot, 0.026 m of steady error)
    assert m["depth_overshoot_m"] <= 0.01
    assert m["depth_steady_state_error_m"] <= 0.02
    assert m["depth_settling_time_s"] <= 6.0
    t = result.time
    length = result["cavity.cavity.length"][t >= 0.5]
    assert np.max(np.abs(length - 1.8)) <= 0.18
    # it did turn to port: nose left, path toward negative launch z
    assert result["vehicle.position.z"][-1] < -50.0
    # in the turn's steady part (the planned rate at its 1 g limit) the depth loop adds the
    # trim pitch of the steady turn, the solver's, and the vehicle flies near it
    rate = result["guidance.psi_rate_ref"]
    steady = np.abs(rate - rate.max()) < 1e-9
    assert np.count_nonzero(steady) > 1000
    turn = solve_trim(TrimCondition(70.0, 5.0, 1.8, turn_rate=float(rate.max())))
    trim_pitch = result["depth.trim_pitch"][steady]
    np.testing.assert_allclose(trim_pitch, turn.theta, atol=3e-4)
    assert math.isclose(result["depth.trim_pitch"][-1], solve_trim(
        TrimCondition(70.0, 5.0, 1.8)).theta, abs_tol=1e-5)
    pitch = result["vehicle.attitude.theta"][steady & (t > 4.5)]
    assert float(np.mean(pitch)) == pytest.approx(turn.theta, abs=3e-3)
