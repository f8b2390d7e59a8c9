"""The full 6-DOF loop: a dive and a 20 degree turn with ADRC pitch and heading."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cosim.master import simulate
from cosim.system import load_system


def test_turn_dive_adrc_turns_without_losing_depth_cavity_or_roll(fmu_dir: Path) -> None:
    result = simulate(load_system("turn-dive-adrc", fmu_dir=fmu_dir), progress=False)
    assert result.ok, result.status_line()
    m = result.metrics()
    assert m["heading_overshoot_deg"] <= 2.0
    assert m["heading_settling_time_s"] <= 4.0
    assert m["roll_max_abs_deg"] <= 5.0
    assert m["depth_overshoot_m"] <= 0.1
    t = result.time
    length = result["cavity.cavity.length"][t >= 0.5]
    assert np.max(np.abs(length - 1.8)) <= 0.18
    # it did turn to port: nose left, path toward negative launch z
    assert result["vehicle.position.z"][-1] < -50.0
