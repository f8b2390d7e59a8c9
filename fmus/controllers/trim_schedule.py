"""The trim schedule a depth controller reads: the pitch of steady level flight over a grid
of speeds and cavity lengths, solved by the vehicle's trim (`supercav trim --schedule`) and
shipped as JSON in the controller's resources."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..common.errors import ModelInputError

SCHEDULE_FILE = "trim_schedule.json"


@dataclass(frozen=True)
class TrimSchedule:
    speeds: np.ndarray
    lengths: np.ndarray
    theta: np.ndarray
    """(speeds, lengths) trim pitch, rad"""

    @classmethod
    def load(cls, path: Path | str) -> TrimSchedule:
        try:
            table = json.loads(Path(path).read_text(encoding="utf-8"))
            speeds = np.asarray(table["speed_m_s"], dtype=float)
            lengths = np.asarray(table["cavity_length_m"], dtype=float)
            theta = np.asarray(table["theta_rad"], dtype=float)
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise ModelInputError(f"trim schedule {path} is unreadable ({exc})") from exc
        if (theta.shape != (speeds.size, lengths.size) or speeds.size < 2 or lengths.size < 2
                or np.any(np.diff(speeds) <= 0) or np.any(np.diff(lengths) <= 0)
                or not np.all(np.isfinite(theta))):
            raise ModelInputError(f"trim schedule {path} is not a table over increasing speeds "
                                  f"and lengths")
        return cls(speeds, lengths, theta)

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
