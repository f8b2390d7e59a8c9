"""PID pitch controller of the paper's comparison (Eq. 60) and the shared anti-windup update.

    e = theta_ref - theta
    delta_h = kp e + ki integral(e) dt - kd omega_z,   kp = 0.35, ki = 0.275, kd = 0

Sign: delta_h > 0 pitches the nose up (docs/conventions.md), so a positive error (the nose
must come up) needs a positive deflection: both gains enter with a plus sign. The rate term
acts on the measured omega_z, not on de/dt, so a command step does not kick the rudder.

Note: on a pure double integrator theta'' = b delta, PI alone is unstable (the closed-loop
polynomial s^3 + b kp s + b ki has no s^2 term). The vehicle is stable with it because the
cavitator force adds pitch damping (its angle of attack grows with omega_z times the arm);
kd > 0 adds that damping explicitly where the plant has none.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from ..common.errors import ModelInputError
from .adrc import DEFAULT_MAX_DEFLECTION, DEFAULT_MAX_RATE, check_limits, limit_command
from .base import Controller, saturation_view, state_view

AntiWindup = Literal["clamping", "back_calculation", "none"]
ANTI_WINDUP_MODES = ("clamping", "back_calculation", "none")


def check_anti_windup(owner: str, mode: str, tracking_time: float | None) -> None:
    if mode not in ANTI_WINDUP_MODES:
        raise ModelInputError(f"{owner}: anti_windup = {mode!r} must be one of {ANTI_WINDUP_MODES}")
    if tracking_time is not None and not (math.isfinite(tracking_time) and tracking_time > 0.0):
        raise ModelInputError(f"{owner}: tracking_time = {tracking_time!r} must be finite and > 0")


def default_tracking_time(kp: float, ki: float, tracking_time: float | None) -> float:
    """The back-calculation time constant: as given, else the integral time kp/ki."""
    if tracking_time is not None:
        return tracking_time
    return kp / ki if kp > 0.0 and ki > 0.0 else 1.0


def integral_update(
    mode: str,
    integral: float,
    increment: float,
    rest: float,
    limit: Callable[[float], float],
    dt: float,
    tracking_time: float,
    last_mismatch: float,
) -> tuple[float, float, float]:
    """One step of an integral term with anti-windup; returns (integral, unlimited, output).

    `integral` is the integral term in output units, `rest` the sum of all other terms, so
    unlimited = rest + integral. Modes:
    - clamping (conditional integration): when the output is limited and the increment
      would push it further into the limit, only the part of the increment that brings the
      output onto the limit is taken;
    - back_calculation: the integral is also driven by last step's (output - unlimited)
      with time constant tracking_time, applied as exp(-dt/Tt) so it is stable at any dt;
    - none: plain integration (winds up; for comparison).
    """
    if mode == "back_calculation":
        integral += increment + (1.0 - math.exp(-dt / tracking_time)) * last_mismatch
    elif mode == "clamping":
        unlimited = rest + integral + increment
        output = limit(unlimited)
        if output == unlimited or (unlimited - output) * increment <= 0.0:
            return integral + increment, unlimited, output
        # The increment pushes further into the limit: take only the part that brings the
        # output onto the limit (none if it is there already), so a saturated loop sits
        # exactly on the limit instead of chattering one increment below it.
        target = output - rest
        if increment > 0.0:
            integral = min(integral + increment, max(integral, target))
        else:
            integral = max(integral + increment, min(integral, target))
    else:
        integral += increment
    unlimited = rest + integral
    return integral, unlimited, limit(unlimited)


@dataclass(frozen=True)
class PidParams:
    """Parameters of PidPitch. tracking_time: back-calculation time constant, s (None:
    kp/ki, the integral time, as usual for a PI; 1 s if ki = 0)."""

    kp: float = 0.35
    ki: float = 0.275
    kd: float = 0.0
    max_deflection: float = DEFAULT_MAX_DEFLECTION
    max_rate: float = DEFAULT_MAX_RATE
    anti_windup: AntiWindup = "clamping"
    tracking_time: float | None = None
    delta_initial: float = 0.0

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ModelInputError(f"PidParams: {name} = {value!r} must be finite and >= 0")
        check_limits("PidParams", self.max_deflection, self.max_rate)
        check_anti_windup("PidParams", self.anti_windup, self.tracking_time)
        if not abs(self.delta_initial) <= self.max_deflection:
            raise ModelInputError(
                f"PidParams: delta_initial = {self.delta_initial!r} must lie within "
                f"+-max_deflection = {self.max_deflection!r}"
            )


class PidPitch(Controller):
    """Role `pitch`: step(dt, theta_ref=, theta=, omega_z=) -> delta_h [rad].

    dt is the time since the previous call; the integral is a backward rectangle (the
    newest error times dt), so the first call already integrates over dt.
    """

    _name = "PidPitch"
    PARAMS = PidParams
    STATE = ("integral", "delta", "delta_unlimited", "error")
    params: PidParams

    def _build(self) -> None:
        p = self.params
        self._tracking_time = default_tracking_time(p.kp, p.ki, p.tracking_time)

    def reset(self) -> None:
        self._integral = 0.0
        self._delta = self.params.delta_initial
        self._delta_unlimited = self.params.delta_initial
        self._error = 0.0

    def step(self, dt: float, *, theta_ref: float, theta: float, omega_z: float) -> float:
        dt, theta_ref, theta, omega_z = self._checked(dt, theta_ref=theta_ref, theta=theta,
                                                      omega_z=omega_z)
        p = self.params
        e = theta_ref - theta
        previous = self._delta

        def limit(u: float) -> float:
            return limit_command(u, previous, dt, p.max_deflection, p.max_rate)

        self._integral, self._delta_unlimited, self._delta = integral_update(
            p.anti_windup, self._integral, p.ki * e * dt, p.kp * e - p.kd * omega_z, limit, dt,
            self._tracking_time, self._delta - self._delta_unlimited)
        self._error = e
        return self._delta

    delta_h = state_view("delta", "the rudder command, rad")
    delta_unlimited = state_view("delta_unlimited", "the command before the limits, rad")
    saturated = saturation_view("delta", "delta_unlimited")
    integral = state_view("integral", "The integral term ki * integral(e) dt, rad.")
    error = state_view("error", "theta_ref - theta, rad")

    def signals(self) -> dict[str, float]:
        return {"delta_h": self._delta, "delta_unlimited": self._delta_unlimited,
                "integral": self._integral, "error": self._error}
