"""The trim schedule a depth controller reads: the pitch of steady level flight over a grid
of speeds and cavity lengths and, in its "turn" block, the change of that pitch in a steady
level turn over lateral accelerations, solved by the vehicle's trim (`supercav trim
--schedule`) and shipped as JSON in the controller's resources."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..common.errors import ModelInputError

SCHEDULE_FILE = "trim_schedule.json"


@dataclass(frozen=True)
class TurnTable:
    """The steady turn's change of the trim pitch, rad, over (speeds, lengths, lateral
    accelerations); zero change at zero acceleration is implied."""

    speeds: np.ndarray
    lengths: np.ndarray
    accelerations: np.ndarray
    pitch_change: np.ndarray

    @classmethod
    def from_table(cls, table: dict) -> TurnTable:
        speeds = np.asarray(table["speed_m_s"], dtype=float)
        lengths = np.asarray(table["cavity_length_m"], dtype=float)
        accelerations = np.asarray(table["lateral_acceleration_m_s2"], dtype=float)
        change = np.asarray(table["pitch_change_rad"], dtype=float)
        if (change.shape != (speeds.size, lengths.size, accelerations.size)
                or speeds.size < 2 or lengths.size < 2 or accelerations.size < 1
                or np.any(np.diff(speeds) <= 0) or np.any(np.diff(lengths) <= 0)
                or accelerations[0] <= 0.0 or np.any(np.diff(accelerations) <= 0)
                or not np.all(np.isfinite(change))):
            raise ValueError("its turn block is not a table over increasing speeds, lengths "
                             "and positive lateral accelerations")
        return cls(speeds, lengths, accelerations, change)

    def profile(self, speed: float, length: float) -> tuple[np.ndarray, np.ndarray]:
        """(lateral accelerations from 0, m/s^2; pitch changes, rad) at (speed, length),
        bilinear in speed and length (the nearest edge outside the grid)."""
        at = np.empty(self.accelerations.size)
        for k in range(self.accelerations.size):
            along = [np.interp(length, self.lengths, row) for row in self.pitch_change[:, :, k]]
            at[k] = np.interp(speed, self.speeds, along)
        return np.concatenate([[0.0], self.accelerations]), np.concatenate([[0.0], at])


@dataclass(frozen=True)
class TrimSchedule:
    speeds: np.ndarray
    lengths: np.ndarray
    theta: np.ndarray
    """(speeds, lengths) trim pitch, rad"""
    turn: TurnTable | None = None
    """the steady turn's change of the pitch (None: the table has no turn block)"""

    @classmethod
    def load(cls, path: Path | str) -> TrimSchedule:
        try:
            table = json.loads(Path(path).read_text(encoding="utf-8"))
            speeds = np.asarray(table["speed_m_s"], dtype=float)
            lengths = np.asarray(table["cavity_length_m"], dtype=float)
            theta = np.asarray(table["theta_rad"], dtype=float)
            turn = TurnTable.from_table(table["turn"]) if "turn" in table else None
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise ModelInputError(f"trim schedule {path} is unreadable ({exc})") from exc
        if (theta.shape != (speeds.size, lengths.size) or speeds.size < 2 or lengths.size < 2
                or np.any(np.diff(speeds) <= 0) or np.any(np.diff(lengths) <= 0)
                or not np.all(np.isfinite(theta))):
            raise ModelInputError(f"trim schedule {path} is not a table over increasing speeds "
                                  f"and lengths")
        return cls(speeds, lengths, theta, turn)

    def covers(self, speed: float, length: float) -> bool:
        return bool(self.speeds[0] <= speed <= self.speeds[-1]
                    and self.lengths[0] <= length <= self.lengths[-1])

    def pitch(self, speed: float, length: float) -> float:
        """Bilinear interpolation, rad; outside the grid the nearest edge is held (check
        covers() to warn)."""
        if not (math.isfinite(speed) and math.isfinite(length)):
            raise ModelInputError(f"trim schedule asked at speed {speed!r}, length {length!r}")
        along_length = np.array([np.interp(length, self.lengths, row) for row in self.theta])
        return float(np.interp(speed, self.speeds, along_length))


def scheduled_trim_pitch(path: Path | str, speed: float, length: float,
                         ) -> tuple[float, str | None]:
    """(trim pitch, rad; a warning when (speed, length) lie outside the table, whose
    nearest edge is then used) from the schedule file at `path`."""
    schedule = TrimSchedule.load(path)
    warning = None
    if not schedule.covers(speed, length):
        warning = (f"speed {speed:g} m/s, cavity length {length:g} m lie outside the trim "
                   f"schedule ({schedule.speeds[0]:g}-{schedule.speeds[-1]:g} m/s, "
                   f"{schedule.lengths[0]:g}-{schedule.lengths[-1]:g} m): its nearest edge "
                   f"is used")
    return schedule.pitch(speed, length), warning


def scheduled_turn_pitch(path: Path | str, speed: float, length: float,
                         ) -> tuple[np.ndarray, np.ndarray]:
    """(lateral accelerations, m/s^2, from 0; trim pitch there, rad) at (speed, length) from
    the schedule file at `path`: the level trim plus the steady turn's change. A schedule
    without a turn block gives the level trim alone (one point)."""
    schedule = TrimSchedule.load(path)
    level = schedule.pitch(speed, length)
    if schedule.turn is None:
        return np.zeros(1), np.array([level])
    accelerations, change = schedule.turn.profile(speed, length)
    return accelerations, level + change
