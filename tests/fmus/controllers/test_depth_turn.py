"""The depth loop's trim pitch scheduled on the turn rate (TurnTrimDepthLoop)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmus.common.errors import ModelInputError
from fmus.controllers.depth_loop import DepthLoop
from fmus.controllers.depth_turn import TurnTrimDepthLoop

LEVEL = 0.0446
PROFILE = dict(turn_accelerations=(0.0, 5.0, 10.0), turn_trim_pitch=(LEVEL, 0.0398, 0.0315))
INPUTS = [(5.0, 4.9 + 0.002 * k, 0.05) for k in range(40)]  # unsaturated


def _run(loop, turn_rate: float = 0.0) -> list[float]:
    out = []
    for depth_ref, depth, rate in INPUTS:
        kwargs = {} if isinstance(loop, DepthLoop) and not isinstance(
            loop, TurnTrimDepthLoop) else {"turn_rate": turn_rate}
        out.append(loop.step(1e-3, depth_ref=depth_ref, depth=depth, depth_rate=rate,
                             **kwargs))
    return out


def test_without_a_turn_it_is_the_depth_loop() -> None:
    plain = _run(DepthLoop(trim_pitch=LEVEL))
    turning = _run(TurnTrimDepthLoop(trim_pitch=LEVEL, **PROFILE), turn_rate=0.0)
    assert plain == turning


def test_the_trim_follows_the_turn_on_either_side() -> None:
    loop = TurnTrimDepthLoop(trim_pitch=LEVEL, speed=70.0, **PROFILE)
    assert loop.trim_for(0.0) == LEVEL
    assert loop.trim_for(10.0 / 70.0) == pytest.approx(0.0315)
    assert loop.trim_for(-7.5 / 70.0) == pytest.approx(0.5 * (0.0398 + 0.0315))
    assert loop.trim_for(1.0) == pytest.approx(0.0315)  # held beyond the table


def test_a_turn_lowers_the_command_by_the_trim_change_and_reset_restores_level() -> None:
    level = TurnTrimDepthLoop(trim_pitch=LEVEL, **PROFILE)
    turning = TurnTrimDepthLoop(trim_pitch=LEVEL, **PROFILE)
    a = _run(level, 0.0)
    b = _run(turning, 10.0 / 70.0)
    np.testing.assert_allclose(np.subtract(b, a), 0.0315 - LEVEL, atol=1e-15)
    assert turning.signals()["trim_pitch"] == pytest.approx(0.0315)
    turning.reset()
    assert turning.theta_ref == LEVEL and turning.signals()["trim_pitch"] == LEVEL


def test_bad_profiles_and_inputs_are_refused() -> None:
    with pytest.raises(ModelInputError, match="first the level trim_pitch"):
        TurnTrimDepthLoop(trim_pitch=LEVEL, turn_accelerations=(0.0, 5.0),
                          turn_trim_pitch=(0.0, 0.04))
    with pytest.raises(ModelInputError, match="increasing from 0"):
        TurnTrimDepthLoop(trim_pitch=LEVEL, turn_accelerations=(1.0, 5.0),
                          turn_trim_pitch=(LEVEL, 0.04))
    loop = TurnTrimDepthLoop(trim_pitch=LEVEL, **PROFILE)
    with pytest.raises(ModelInputError, match="turn_rate"):
        loop.step(1e-3, depth_ref=5.0, depth=0.0, depth_rate=0.0, turn_rate=math.nan)


def test_state_restores_the_turn_trim_and_the_run_repeats() -> None:
    loop = TurnTrimDepthLoop(trim_pitch=LEVEL, **PROFILE)
    _run(loop, 10.0 / 70.0)
    state = loop.get_state()
    later = _run(loop, 5.0 / 70.0)
    other = TurnTrimDepthLoop(trim_pitch=LEVEL, **PROFILE)
    other.set_state(state)
    assert other.signals()["trim_pitch"] == pytest.approx(0.0315)
    assert _run(other, 5.0 / 70.0) == later
