"""Outer depth loop (paper Eq. 37): TD on the depth command and PID to a pitch command.

In the paper's launch frame (y up):  theta_c = Kp (y1 - y) + Ki int(y1 - y) dt + Kd (y2 - v_y).
With depth d = -y (positive down, docs/conventions.md) and e = v1 - depth this becomes

    theta_ref = theta_trim + theta_ff - (Kp e + Ki int(e) dt + Kd (v2 - depth_rate))

(going deeper, e > 0, needs the nose down, theta_ref < 0), with v1, v2 the TD output and
rate for the depth command, theta_trim the pitch of steady level flight (the angle of
attack at which the cavitator and the planing afterbody carry the weight: trim_pitch, 0 in
the paper's literal law; the FMU takes it from the trim schedule, docs/controllers.md) and,
by default, the flight-path feed-forward

    theta_ff = -asin(v2 / V)

which is the pitch that makes the flight-path angle's depth rate -V sin(gamma) equal the
TD's rate v2 (pitch = flight-path angle + angle of attack, so the two terms add). Without it
(rate_feedforward=False: the paper's literal law) the error during the transition builds an
integral that must be paid back by an overshoot; on the ideal pitch model that is 7.5 cm
for a 5 m step, decaying over ~10 s (the slow closed-loop pole at -0.1 1/s): likely the
paper's "steady error about 0.05 m", though it reports no overshoot. With the feed-forward
the transition error is zero on that model, so the PID only corrects what the real pitch
loop and speed changes leave.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..common.errors import ModelInputError
from .base import Controller, saturation_view, state_view
from .pid import AntiWindup, check_anti_windup, default_tracking_time, integral_update
from .tracking_differentiator import TdParams, TrackingDifferentiator

DEFAULT_A_TD = 1.15
"""TD fast factor for the depth command, 1/s. The paper gives no value; 1.15 puts the 5 m
step's 10-90 % rise at ~2.9 s and its 2 % settling at ~5.1 s (paper: ~3 s and ~5 s)."""
DEFAULT_MAX_PITCH = 0.2
"""Pitch command limit, rad (11.5 deg): well above the ~0.04 rad a 5 m manoeuvre needs at
70 m/s, small enough to keep the body's angle to the flow modest in a 1.8 m cavity."""


@dataclass(frozen=True)
class DepthParams:
    """Parameters of DepthLoop (SI units: gains in rad/m, rad/(m s), rad s/m).

    speed: forward speed used by the feed-forward only, m/s (the role has no speed input).
    trim_pitch: pitch of steady level flight added to the command, rad (0: the paper's law).
    """

    a_td: float = DEFAULT_A_TD
    kp: float = 0.0524
    ki: float = 0.0052
    kd: float = 0.0122
    max_pitch: float = DEFAULT_MAX_PITCH
    anti_windup: AntiWindup = "clamping"
    tracking_time: float | None = None
    rate_feedforward: bool = True
    speed: float = 70.0
    bumpless_start: bool = True
    trim_pitch: float = 0.0

    def __post_init__(self) -> None:
        TdParams(a=self.a_td)
        for name in ("kp", "ki", "kd"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ModelInputError(f"DepthParams: {name} = {value!r} must be finite and >= 0")
        if not (self.max_pitch > 0.0 and not math.isnan(self.max_pitch)):
            raise ModelInputError(f"DepthParams: max_pitch = {self.max_pitch!r} must be > 0")
        if not (math.isfinite(self.trim_pitch) and abs(self.trim_pitch) < self.max_pitch):
            raise ModelInputError(f"DepthParams: trim_pitch = {self.trim_pitch!r} rad must be "
                                  f"finite and inside the pitch limit +-{self.max_pitch}")
        if not (math.isfinite(self.speed) and self.speed > 0.0):
            raise ModelInputError(f"DepthParams: speed = {self.speed!r} must be finite and > 0")
        check_anti_windup("DepthParams", self.anti_windup, self.tracking_time)


class DepthLoop(Controller):
    """Role `depth`: step(dt, depth_ref=, depth=, depth_rate=) -> theta_ref [rad].

    dt is the time since the previous call. On the first call after reset() the TD starts
    at (depth, depth_rate) when bumpless_start, so the transition begins where the vehicle
    is (a TD started at 0 while the vehicle is elsewhere would command a jump).
    """

    _name = "DepthLoop"
    PARAMS = DepthParams
    FLAGS = ("initialized",)
    PARTS = {"td": ("_td", "v")}
    STATE = ("integral", "theta", "theta_unlimited", "feedforward", "error")
    params: DepthParams

    def _build(self) -> None:
        p = self.params
        self._tracking_time = default_tracking_time(p.kp, p.ki, p.tracking_time)
        self._td = TrackingDifferentiator(a=p.a_td)

    def reset(self) -> None:
        self._td.reset()
        self._initialized = False
        self._integral = 0.0
        # at rest, before its first step, the loop commands steady level flight
        self._theta = self.params.trim_pitch
        self._theta_unlimited = self.params.trim_pitch
        self._feedforward = 0.0
        self._error = 0.0

    def _limit(self, theta: float) -> float:
        m = self.params.max_pitch
        return min(max(theta, -m), m)

    def step(self, dt: float, *, depth_ref: float, depth: float, depth_rate: float) -> float:
        dt, depth_ref, depth, depth_rate = self._checked(dt, depth_ref=depth_ref, depth=depth,
                                                         depth_rate=depth_rate)
        p = self.params
        if not self._initialized:
            if p.bumpless_start:
                self._td.reset(depth, depth_rate)
            self._initialized = True
        v1, v2 = self._td.step(dt, depth_ref)
        e = v1 - depth
        ff = -math.asin(min(max(v2 / p.speed, -1.0), 1.0)) if p.rate_feedforward else 0.0
        rest = p.trim_pitch + ff - p.kp * e - p.kd * (v2 - depth_rate)
        # The integral term enters with a minus sign: its increment is -Ki e dt.
        self._integral, self._theta_unlimited, self._theta = integral_update(
            p.anti_windup, self._integral, -p.ki * e * dt, rest, self._limit, dt,
            self._tracking_time, self._theta - self._theta_unlimited)
        self._feedforward = ff
        self._error = e
        return self._theta

    theta_ref = state_view("theta", "the pitch command, rad")
    theta_unlimited = state_view("theta_unlimited", "the pitch command before the limit, rad")
    saturated = saturation_view("theta", "theta_unlimited")
    integral = state_view("integral", "The integral term -Ki integral(v1 - depth) dt, rad.")
    feedforward = state_view("feedforward", "the flight-path feed-forward, rad")
    error = state_view("error", "v1 - depth, m")

    @property
    def v1(self) -> float:
        return self._td.v1

    @property
    def v2(self) -> float:
        return self._td.v2

    def signals(self) -> dict[str, float]:
        return {"theta_ref": self._theta, "theta_unlimited": self._theta_unlimited,
                "v1": self.v1, "v2": self.v2, "integral": self._integral,
                "feedforward": self._feedforward, "error": self._error,
                "trim_pitch": self.params.trim_pitch}
