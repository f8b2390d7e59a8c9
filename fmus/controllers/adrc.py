"""ADRC pitch controller (paper Section 4.1-4.2, Eqs. 29-31 and 35): TD + ESO + SEF.

    TD  (a_TD):      v1 -> theta_ref, v2 = d v1/dt
    ESO (wo, b0):    z1 ~ theta, z2 ~ omega_z, z3 ~ total disturbance f
    SEF:             delta_u = (kp (v1 - z1) + kw (v2 - z2) - z3) / b0
    actuator limits: delta_h = rate- then magnitude-limited delta_u

The limited command, i.e. what the rudder really does, is what the observer is told was
applied. That is the whole anti-windup: z3 then measures the real disturbance instead of
absorbing the part of the command the rudder could not deliver, so nothing accumulates
while the rudder is saturated.

Sign convention (docs/conventions.md): delta_h > 0 gives a nose-up pitch acceleration, so
b0 > 0, and theta, omega_z are positive nose up.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..common.errors import ModelInputError
from .base import Controller, state_view
from .eso import EsoParams, ExtendedStateObserver, one_observer_spelling
from .tracking_differentiator import TdParams, TrackingDifferentiator

DEFAULT_MAX_DEFLECTION = 0.35
"""Rudder magnitude limit, rad (20 deg): keeps the cavitator inside the small-deflection range
of its force model; far above the ~0.05 rad the paper's manoeuvres need."""
DEFAULT_MAX_RATE = 20.0
"""Rudder rate limit, rad/s (~1150 deg/s): a fast electric servo; the closed-loop tests
peak at 2.8 rad/s, so it binds only on harder transients (planing impacts)."""


def check_limits(owner: str, max_deflection: float, max_rate: float) -> None:
    if not (max_deflection > 0.0 and not math.isnan(max_deflection)):
        raise ModelInputError(f"{owner}: max_deflection = {max_deflection!r} must be > 0")
    if not (max_rate > 0.0 and not math.isnan(max_rate)):
        raise ModelInputError(f"{owner}: max_rate = {max_rate!r} must be > 0 (inf: no limit)")


def limit_command(u: float, previous: float, dt: float, max_abs: float, max_rate: float) -> float:
    """Rate limit against the previous output, then clamp the magnitude.

    The previous output is always inside the magnitude limit, so the result satisfies both.
    """
    step = max_rate * dt
    u = min(max(u, previous - step), previous + step)
    return min(max(u, -max_abs), max_abs)


@dataclass(frozen=True)
class AdrcParams:
    """Parameters of AdrcPitch (SI units; defaults are the paper's Section 5.5 values).

    observer_input_delay: whole steps between the controller computing a command and the
    plant applying it. 0 when the master feeds each output to the plant in the same macro
    step (Gauss-Seidel with the controller after the plant, or a plain sampled loop); 1 for
    a Jacobi master, where every output reaches the plant one macro step later.
    """

    a_td: float = 10.0
    wo: float | None = None
    betas: tuple[float, float, float] | None = None
    b0: float = 468.7
    kp: float = 225.0
    kw: float = 45.0
    max_deflection: float = DEFAULT_MAX_DEFLECTION
    max_rate: float = DEFAULT_MAX_RATE
    delta_initial: float = 0.0
    observer_input_delay: int = 0
    bumpless_start: bool = True

    def __post_init__(self) -> None:
        # Validates wo/betas/b0 and resolves wo.
        object.__setattr__(self, "wo", EsoParams(wo=self.wo, b0=self.b0, betas=self.betas).wo)
        TdParams(a=self.a_td)
        for name in ("kp", "kw"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ModelInputError(f"AdrcParams: {name} = {value!r} must be finite and >= 0")
        check_limits("AdrcParams", self.max_deflection, self.max_rate)
        if not abs(self.delta_initial) <= self.max_deflection:
            raise ModelInputError(
                f"AdrcParams: delta_initial = {self.delta_initial!r} must lie within "
                f"+-max_deflection = {self.max_deflection!r}"
            )
        # FMU parameters may arrive as float or numpy integers: accept any whole number.
        delay = self.observer_input_delay
        if not (isinstance(delay, (int, float, np.integer, np.floating)) and delay >= 0
                and float(delay).is_integer()):
            raise ModelInputError(
                f"AdrcParams: observer_input_delay = {delay!r} must be a whole number >= 0"
            )
        object.__setattr__(self, "observer_input_delay", int(delay))


class AdrcPitch(Controller):
    """Role `pitch`: step(dt, theta_ref=, theta=, omega_z=) -> delta_h [rad].

    dt is the time since the previous call, i.e. how long the previous output was held.
    The first call after reset() starts the TD at (theta, omega_z) and the ESO at
    (theta, omega_z, 0) when bumpless_start, as if the vehicle had been there at the
    previous instant, and then steps normally.
    """

    _name = "AdrcPitch"
    PARAMS = AdrcParams
    FLAGS = ("initialized",)
    PARTS = {"td": ("_td", "v"), "eso": ("_eso", "z")}
    STATE = ("delta_unlimited",)
    params: AdrcParams

    @classmethod
    def _parameters(cls, params: AdrcParams | None, overrides: dict[str, Any]) -> AdrcParams:
        return super()._parameters(params, one_observer_spelling(overrides))

    def _build(self) -> None:
        p = self.params
        self._td = TrackingDifferentiator(a=p.a_td)
        self._eso = ExtendedStateObserver(wo=p.wo, b0=p.b0)

    def reset(self) -> None:
        self._td.reset()
        self._eso.reset()
        self._initialized = False
        # Newest first: _commands[0] is the last output, _commands[d] the one the plant
        # applied over the last interval when the actuation lags d steps.
        self._commands = [self.params.delta_initial] * (self.params.observer_input_delay + 1)
        self._delta_unlimited = self.params.delta_initial

    def step(self, dt: float, *, theta_ref: float, theta: float, omega_z: float) -> float:
        dt, theta_ref, theta, omega_z = self._checked(dt, theta_ref=theta_ref, theta=theta,
                                                      omega_z=omega_z)
        p = self.params
        if not self._initialized:
            if p.bumpless_start:
                self._td.reset(theta, omega_z)
                self._eso.reset(theta, omega_z, 0.0)
            self._initialized = True
        v1, v2 = self._td.step(dt, theta_ref)
        z1, z2, z3 = self._eso.step(dt, theta, self._commands[-1])
        u = (p.kp * (v1 - z1) + p.kw * (v2 - z2) - z3) / p.b0
        self._delta_unlimited = u
        delta = limit_command(u, self._commands[0], dt, p.max_deflection, p.max_rate)
        self._commands = [delta, *self._commands[:-1]]
        return delta

    # Internal signals, read-only.
    @property
    def delta_h(self) -> float:
        return self._commands[0]

    delta_unlimited = state_view("delta_unlimited", "the command before the limits, rad")

    @property
    def saturated(self) -> bool:
        return self._commands[0] != self._delta_unlimited

    @property
    def v1(self) -> float:
        return self._td.v1

    @property
    def v2(self) -> float:
        return self._td.v2

    @property
    def z1(self) -> float:
        return self._eso.z1

    @property
    def z2(self) -> float:
        return self._eso.z2

    @property
    def z3(self) -> float:
        return self._eso.z3

    def signals(self) -> dict[str, float]:
        """Every output signal by name (for an FMU wrapper's output variables)."""
        return {"delta_h": self.delta_h, "delta_unlimited": self.delta_unlimited,
                "v1": self.v1, "v2": self.v2, "z1": self.z1, "z2": self.z2, "z3": self.z3}

    # the commands waiting for the plant: as many as the actuation lags steps, plus one
    def state_shapes(self) -> dict[str, tuple[int, ...]]:
        return {**super().state_shapes(), "commands": (self.params.observer_input_delay + 1,)}

    def get_state(self) -> dict[str, np.ndarray]:
        return {**super().get_state(), "commands": np.array(self._commands)}

    def set_state(self, state: Mapping[str, np.ndarray]) -> None:
        super().set_state(state)
        self._commands = [float(c) for c in np.asarray(state["commands"], dtype=float)]
