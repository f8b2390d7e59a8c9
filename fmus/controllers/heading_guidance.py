"""Heading guidance, role `guidance`: step(dt, heading_command=, psi=) -> psi_ref [rad].

A heading command (a step, say) turns into a yaw reference that the vehicle can fly: the
time-optimal profile under a turn-rate limit and a turn-acceleration limit, so that the
heading loop is never asked for more than the body can give.

Design from the model. In a level turn at speed V and turn rate r the lateral acceleration
is V r, and the force for it comes from the cavitator's side force and the planing of the
afterbody against the cavity wall, the same two sources that carry the weight in level
flight (docs/vehicle.md, trim). The default limit is one g of lateral acceleration, as much
as the vehicle already carries vertically at trim:

    r_max = a_lat / V          (0.14 rad/s = 8.0 deg/s at 70 m/s, a_lat = 9.81 m/s^2)
    r_dot_max = r_max / t_turn (t_turn = 0.5 s: the rate builds in half a second, slow
                                against the yaw loop's 15 rad/s bandwidth)

so a 20 deg turn takes 0.349/0.14 + 0.5 = 3.0 s. The profile, with e = command - psi_ref:
the wanted rate is sign(e) min(r_max, v_brake(|e|), |e| / dt), v_brake the largest rate
from which braking at r_dot_max in steps of dt still stops at the command (the discrete
form of sqrt(2 r_dot_max |e|)), and the rate moves toward it by at most r_dot_max dt per
step; a step that would pass the command ends on it (the rate then drops to zero from
under two steps' worth of acceleration). The reference starts at the measured
heading (bumpless) and at rest.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..common import constants as c
from ..common.errors import ModelInputError
from .tracking_differentiator import check_finite, check_state, check_step


@dataclass(frozen=True)
class GuidanceParams:
    """max_lateral_acceleration, m/s^2; speed, m/s (of the design); turn_time, s."""

    max_lateral_acceleration: float = c.GRAVITY
    speed: float = c.SPEED_NOMINAL
    turn_time: float = 0.5

    def __post_init__(self) -> None:
        for name in ("max_lateral_acceleration", "speed", "turn_time"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ModelInputError(f"GuidanceParams: {name} = {value!r} must be finite "
                                      f"and > 0")

    @property
    def max_rate(self) -> float:
        """Turn-rate limit, rad/s."""
        return self.max_lateral_acceleration / self.speed

    @property
    def max_acceleration(self) -> float:
        """Turn-acceleration limit, rad/s^2."""
        return self.max_rate / self.turn_time


class HeadingGuidanceLaw:
    """See the module docstring."""

    _name = "HeadingGuidanceLaw"

    def __init__(self, params: GuidanceParams | None = None, **overrides: Any) -> None:
        base = params if params is not None else GuidanceParams()
        self.params = replace(base, **overrides)
        self.reset()

    def reset(self) -> None:
        self._psi_ref = 0.0
        self._rate = 0.0
        self._initialized = False

    def step(self, dt: float, *, heading_command: float, psi: float) -> float:
        dt = check_step(self._name, dt)
        command = check_finite(self._name, "heading_command", heading_command)
        psi = check_finite(self._name, "psi", psi)
        p = self.params
        if not self._initialized:
            self._psi_ref, self._rate, self._initialized = psi, 0.0, True
        e = command - self._psi_ref
        a_max = p.max_acceleration
        step = a_max * dt
        # the largest rate n a dt from which braking by a dt per step stops within |e|:
        # a dt^2 n (n + 1) / 2 <= |e|
        braking = step * (math.sqrt(0.25 + 2.0 * abs(e) / (step * dt)) - 0.5)
        wanted = math.copysign(min(p.max_rate, braking, abs(e) / dt), e)
        self._rate += min(max(wanted - self._rate, -step), step)
        ahead = self._psi_ref + self._rate * dt
        if (command - ahead) * e < 0.0:  # would pass the command: stop on it
            ahead, self._rate = command, 0.0
        self._psi_ref = ahead
        return self._psi_ref

    @property
    def psi_ref(self) -> float:
        return self._psi_ref

    @property
    def rate(self) -> float:
        return self._rate

    def signals(self) -> dict[str, float]:
        return {"psi_ref": self._psi_ref, "psi_rate_ref": self._rate}

    def get_state(self) -> dict[str, np.ndarray]:
        return {"initialized": np.array(self._initialized), "psi_ref": np.array(self._psi_ref),
                "rate": np.array(self._rate)}

    def set_state(self, state: Mapping[str, np.ndarray]) -> None:
        check_state(self._name, state, {"initialized": (), "psi_ref": (), "rate": ()})
        self._initialized = bool(state["initialized"])
        self._psi_ref = float(state["psi_ref"])
        self._rate = float(state["rate"])
