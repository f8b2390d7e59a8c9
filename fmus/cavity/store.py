"""Preallocated storage of the cavity's slices.

Slices live in the columns [lo, hi) of two row-major blocks so that every per-slice
quantity is a contiguous row view. The youngest slice sits at `lo`: a birth writes column
lo - 1, so the vectorised cumulative sum from `lo` runs from the cavitator aft, which is
the order the axis drift needs (volume ahead of each slice). Open slices are
[lo, lo + n_open); when the cavity has closed, one closed slice (the "marker") follows at
lo + n_open and is kept only to interpolate the closure point. When `lo` reaches 1 the
live block is copied to the top of the buffer (amortised O(1) per birth; the compiled
kernel does the same copy itself). The compiled kernel reads and writes these arrays in
place (csrc/cavity.c).
"""

from __future__ import annotations

import numpy as np

from ..common.errors import ModelInputError, ModelValidityError

# Rows of the birth block: set once when a slice is born, never changed.
TB, X, Y, Z, P, V, PINF, PKD, VOD, FY, FZ, CX = range(12)
# pkd = dt^2 k p_inf / rho, two_v_over_dt = 2 V / dt, fy/fz = -F_side / rho (launch frame).
N_BIRTH = 12
BIRTH_NAMES = ("birth_time", "x", "y", "z", "path", "speed", "p_inf", "pkd", "two_v_over_dt",
               "fy_over_rho", "fz_over_rho", "cx")
# Rows of the state block: evolve every step.
S, D, W, HY, HZ, UYD, UZD = range(7)
N_STATE = 7
STATE_NAMES = ("area", "area_step", "gap", "drift_y", "drift_z", "half_drift_step_y",
               "half_drift_step_z")
# area_step = dt dS/dt; half_drift_step = u dt / 2 (trapezoid increments of the drift).


N_WORK = 11
"""Scratch rows of the station lookup (the compiled kernel's; stations.py needs none)."""


class SliceStore:
    """Arrays and indices of the live slices (see module docstring).

    The indices lo, n_open, has_marker live in the int64 array `slots` (the compiled
    kernel reads and writes them there); `slots` may be a view the model owns."""

    def __init__(self, max_slices: int, slots: np.ndarray | None = None) -> None:
        self.max_slices = max_slices
        self.cap = 2 * max_slices + 4  # room to compact without overlap
        self.birth = np.zeros((N_BIRTH, self.cap))
        self.state = np.zeros((N_STATE, self.cap))
        self.work = np.zeros((N_WORK, self.cap))
        self.slots = np.zeros(3, dtype=np.int64) if slots is None else slots
        self.reset()

    @property
    def lo(self) -> int:
        """Column of the youngest slice."""
        return self.slots.item(0)

    @lo.setter
    def lo(self, value: int) -> None:
        self.slots[0] = value

    @property
    def n_open(self) -> int:
        """Number of open slices (columns lo .. lo + n_open - 1)."""
        return self.slots.item(1)

    @n_open.setter
    def n_open(self, value: int) -> None:
        self.slots[1] = value

    @property
    def has_marker(self) -> bool:
        """Whether the closed marker follows the open slices."""
        return bool(self.slots.item(2))

    @has_marker.setter
    def has_marker(self, value: bool) -> None:
        self.slots[2] = int(bool(value))

    def reset(self) -> None:
        self.slots[:] = (self.cap, 0, 0)

    @property
    def hi(self) -> int:
        return self.lo + self.n_open + (1 if self.has_marker else 0)

    def make_room(self) -> None:
        """Guarantee a free column at lo - 1 for a birth (compacting if needed)."""
        if self.n_open + 1 > self.max_slices:
            raise overflow(self.max_slices)
        if self.lo <= 1:
            lo, hi = self.lo, self.hi
            n = hi - lo
            new_lo = self.cap - n
            self.birth[:, new_lo:] = self.birth[:, lo:hi]
            self.state[:, new_lo:] = self.state[:, lo:hi]
            self.lo = new_lo

    def get_state(self) -> dict[str, np.ndarray]:
        lo, hi = self.lo, self.hi
        return {
            "slices.birth": self.birth[:, lo:hi].copy(),
            "slices.state": self.state[:, lo:hi].copy(),
            "slices.index": np.array([lo, self.n_open, int(self.has_marker)], dtype=np.int64),
        }

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        try:
            birth = np.asarray(state["slices.birth"], dtype=float)
            live = np.asarray(state["slices.state"], dtype=float)
            lo, n_open, has_marker = (int(v) for v in np.asarray(state["slices.index"]))
        except (KeyError, ValueError, TypeError) as exc:
            raise ModelInputError(f"cavity state is incomplete or malformed ({exc!r})") from exc
        n = n_open + has_marker
        if (has_marker not in (0, 1) or birth.shape != (N_BIRTH, n)
                or live.shape != (N_STATE, n) or n_open < 0
                or n_open > self.max_slices or not 1 <= lo <= self.cap - n):
            raise ModelInputError(
                f"cavity state does not fit this model (slices {n}, lo {lo}, capacity {self.cap})"
            )
        # Restore at the same columns so compaction happens at the same step as before.
        self.slots[:] = (lo, n_open, has_marker)
        self.birth[:, lo:lo + n] = birth
        self.state[:, lo:lo + n] = live


def overflow(max_slices: int) -> ModelValidityError:
    return ModelValidityError(
        f"the cavity needs more than max_slices = {max_slices} slices "
        "(cavity too long for the slice store: increase CavityParams.max_slices or dt)"
    )
