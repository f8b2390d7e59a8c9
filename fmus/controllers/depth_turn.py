"""The depth loop's trim feed-forward in a turn: the trim pitch scheduled on the turn rate.

In a steady level turn at lateral acceleration a = V r the body carries its weight and the
centripetal force m a together, a load leaning toward the turn's centre by atan(a / g). The
tail then planes where that load points, on the lower wall toward the centre, and the
incidence that presses it there leans with it: the trim of the turn (docs/vehicle.md,
"Steady turn") flies with less pitch and as much yaw. At 70 m/s in a 1.8 m cavity a 1 g turn
needs 31.8 mrad of pitch against 44.6 mrad in level flight. A depth loop that adds the level
trim pitch throughout a turn commands 12.8 mrad too much nose-up, which its PID can remove
only by a depth error of about Kp^-1 x 12.8 mrad = 0.24 m and an integral that it must pay
back after the turn.

TurnTrimDepthLoop is DepthLoop with `trim_pitch` taken, at every step, from the trim's own
profile theta_trim(a) at the loop's speed and cavity length (the schedule's turn block,
fmus/controllers/trim_schedule.py), a = speed |turn_rate|, linear between the profile's
points and held beyond its last. The turn rate is an input: the heading guidance's planned
rate (a feed-forward, as the depth command's rate is), so the trim changes as the turn is
asked for, not after the vehicle has answered. With turn_rate = 0 it is DepthLoop exactly.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence

import numpy as np

from ..common.errors import ModelInputError
from .depth_loop import DepthLoop, DepthParams


class TurnTrimDepthLoop(DepthLoop):
    """Role `depth`: step(dt, depth_ref=, depth=, depth_rate=, turn_rate=0) -> theta_ref.

    `turn_accelerations` (m/s^2, increasing from 0) and `turn_trim_pitch` (rad, the first
    the level trim) are the trim's profile; by default one point, the level trim_pitch."""

    _name = "TurnTrimDepthLoop"

    def __init__(self, params: DepthParams | None = None, *,
                 turn_accelerations: Sequence[float] = (0.0,),
                 turn_trim_pitch: Sequence[float] | None = None, **overrides: object) -> None:
        accelerations = np.asarray(turn_accelerations, dtype=float)
        super().__init__(params, **overrides)
        self._level = self.params
        pitch = (np.array([self._level.trim_pitch]) if turn_trim_pitch is None
                 else np.asarray(turn_trim_pitch, dtype=float))
        if (accelerations.ndim != 1 or accelerations.size < 1 or accelerations[0] != 0.0
                or np.any(np.diff(accelerations) <= 0.0) or pitch.shape != accelerations.shape
                or not np.all(np.isfinite(pitch))
                or abs(float(pitch[0]) - self._level.trim_pitch) > 1e-12):
            raise ModelInputError(
                f"{self._name}: the turn's trim profile needs accelerations increasing from 0 "
                f"and as many finite pitches, the first the level trim_pitch "
                f"({self._level.trim_pitch!r}); got {accelerations.tolist()} and "
                f"{pitch.tolist()}")
        if np.any(np.abs(pitch) >= self._level.max_pitch):
            raise ModelInputError(f"{self._name}: a turn trim pitch lies outside the pitch "
                                  f"limit +-{self._level.max_pitch}")
        self._accelerations = accelerations
        self._pitch = pitch

    def reset(self) -> None:
        level = getattr(self, "_level", None)
        if level is not None:
            self.params = level
        super().reset()

    def get_state(self) -> dict[str, np.ndarray]:
        state = dict(super().get_state())
        state["turn_trim_pitch"] = np.array(self.params.trim_pitch)
        return state

    def set_state(self, state: Mapping[str, np.ndarray]) -> None:
        """DepthLoop's state and the trim pitch of the last step (what signals() shows until
        the next step takes the trim for its own turn rate)."""
        rest = dict(state)
        if "turn_trim_pitch" not in rest:
            raise ModelInputError(f"{self._name}: state has no 'turn_trim_pitch'")
        trim = float(np.asarray(rest.pop("turn_trim_pitch")))
        super().set_state(rest)
        self.params = (self._level if trim == self._level.trim_pitch
                       else dataclasses.replace(self._level, trim_pitch=trim))

    def trim_for(self, turn_rate: float) -> float:
        """The trim pitch, rad, of a steady turn at `turn_rate` (rad/s, either side)."""
        a = self._level.speed * abs(turn_rate)
        if a == 0.0:  # level flight: the first point, which is what np.interp gives there
            return float(self._pitch[0])
        return float(np.interp(a, self._accelerations, self._pitch))

    def step(self, dt: float, *, depth_ref: float, depth: float, depth_rate: float,
             turn_rate: float = 0.0) -> float:
        try:
            rate = float(turn_rate)
        except (TypeError, ValueError):
            rate = math.nan
        if not math.isfinite(rate):
            raise ModelInputError(f"{self._name}: turn_rate = {turn_rate!r} is not a finite "
                                  f"number")
        trim = self.trim_for(rate)
        if trim != self.params.trim_pitch:
            self.params = dataclasses.replace(self._level, trim_pitch=trim)
        return super().step(dt, depth_ref=depth_ref, depth=depth, depth_rate=depth_rate)
