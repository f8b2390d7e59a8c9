"""Ventilation controllers, role `ventilation`:
step(dt, depth=, speed=, cavity_length=, cavity_length_ref=) -> air mass flow [kg/s].

ConstantVentilation holds a fixed flow (the paper's Section 5.6 run). PiVentilation is a
classical PI on the cavity-length error, optionally added to a steady-state feed-forward
from the leakage balance, clamped to [0, max_flow] with anti-windup.

Feed-forward (docs/physics.md §3-4): the flow that holds a steady cavity of the
reference length. Savchenko's disk law gives the cavitation number sigma_c of that length,
hence the cavity pressure p_c = p_inf - sigma_c q and the diameter Dc = Dn sqrt(Cx/sigma_c);
the re-entrant-jet leakage Q = gamma V S (sigma_v/sigma_c - 1) at cavity conditions must be
replaced by mdot = (p_c - p_v) Q / (R T). The required flow spans 0.5 g/s (0 m) to 145 g/s
(20 m) at 70 m/s, a factor of 300 that no fixed PI gain covers well; the feed-forward takes
the schedule and leaves the PI the model error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from ..cavity import correlations
from ..cavity.leakage import reentrant_jet_flow
from ..common import constants as c
from ..common.errors import ModelInputError
from .base import Controller, check_finite, check_step, saturation_view, state_view
from .pid import AntiWindup, check_anti_windup, default_tracking_time, integral_update

LeakageArea = Literal["mid_section", "cavitator"]

DEFAULT_CONSTANT_FLOW = 0.0005
"""kg/s: holds about 1.8 m at the launch depth (0 m, 70 m/s, S_c leakage law), so a dive
with it fixed shows the paper's Fig. 16 shrinkage. Calibrate against the Cavity FMU."""
DEFAULT_MAX_FLOW = 0.2
"""kg/s: above the ~145 g/s that 1.8 m needs at 20 m and 70 m/s (the deepest DQN start)."""


def _check_inputs(owner: str, depth: float, speed: float, cavity_length: float,
                  cavity_length_ref: float) -> tuple[float, float, float, float]:
    values = (check_finite(owner, "depth", depth), check_finite(owner, "speed", speed),
              check_finite(owner, "cavity_length", cavity_length),
              check_finite(owner, "cavity_length_ref", cavity_length_ref))
    if values[2] < 0.0:
        raise ModelInputError(f"{owner}: input cavity_length = {cavity_length!r} m must be >= 0")
    return values


def steady_ventilation_flow(depth: float, speed: float, cavity_length: float,
                            gamma: float = c.LEAKAGE_GAMMA,
                            area: LeakageArea = "mid_section") -> float:
    """Air mass flow, kg/s, that holds a steady cavity of `cavity_length` (see module doc).

    Returns 0 where the natural cavity is already that long (sigma_v <= sigma_c).
    """
    if not (speed > 0.0 and cavity_length > 0.0):
        raise ModelInputError(
            f"steady_ventilation_flow: speed = {speed!r} m/s and cavity_length = "
            f"{cavity_length!r} m must be > 0"
        )
    # the design estimate uses Savchenko's correlation and the cavity model's leakage law
    # (fmus.cavity: one source for each equation), not the plant's own slice law
    dn = c.CAVITATOR_DIAMETER
    sigma_c = correlations.sigma_for_savchenko_length(cavity_length, dn)
    p_inf = c.ambient_pressure(depth)
    sigma_v = correlations.cavitation_number(p_inf, c.P_VAPOUR, speed)
    if sigma_v <= sigma_c:
        return 0.0
    if area == "mid_section":
        dc = correlations.savchenko_diameter(sigma_c, dn)
        s_ref = 0.25 * math.pi * dc * dc
    elif area == "cavitator":
        s_ref = c.CAVITATOR_AREA
    else:
        raise ModelInputError(f"steady_ventilation_flow: area = {area!r} must be "
                              "'mid_section' or 'cavitator'")
    leakage = reentrant_jet_flow(speed, s_ref, sigma_v, sigma_c, gamma)
    p_gas = correlations.cavity_pressure(sigma_c, p_inf, speed) - c.P_VAPOUR
    return max(p_gas, 0.0) * leakage / (c.R_AIR * c.T_GAS)


class ConstantVentilation(Controller):
    """Fixed mass flow; the inputs are checked but unused. No state."""

    _name = "ConstantVentilation"

    def __init__(self, mass_flow: float = DEFAULT_CONSTANT_FLOW) -> None:
        # one number, not a parameter dataclass
        if not (math.isfinite(mass_flow) and mass_flow >= 0.0):
            raise ModelInputError(f"{self._name}: mass_flow = {mass_flow!r} must be >= 0")
        self.mass_flow = float(mass_flow)

    def reset(self) -> None:
        """Nothing to reset: the controller has no state."""

    def step(self, dt: float, *, depth: float, speed: float, cavity_length: float,
             cavity_length_ref: float) -> float:
        check_step(self._name, dt)
        _check_inputs(self._name, depth, speed, cavity_length, cavity_length_ref)
        return self.mass_flow

    def signals(self) -> dict[str, float]:
        return {"mass_flow": self.mass_flow}


@dataclass(frozen=True)
class PiVentParams:
    """Parameters of PiVentilation. Gains in kg/s per m and kg/s per (m s); flow_initial:
    starting value of the integral term, kg/s (e.g. the flow that held the cavity before)."""

    kp: float = 0.02
    ki: float = 0.05
    max_flow: float = DEFAULT_MAX_FLOW
    anti_windup: AntiWindup = "clamping"
    tracking_time: float | None = None
    feedforward: bool = False
    feedforward_gain: float = 1.0
    leakage_gamma: float = c.LEAKAGE_GAMMA
    leakage_area: LeakageArea = "mid_section"
    flow_initial: float = 0.0

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "feedforward_gain", "leakage_gamma", "flow_initial"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ModelInputError(f"PiVentParams: {name} = {value!r} must be finite, >= 0")
        if not (math.isfinite(self.max_flow) and self.max_flow > 0.0):
            raise ModelInputError(f"PiVentParams: max_flow = {self.max_flow!r} must be > 0")
        if self.flow_initial > self.max_flow:
            raise ModelInputError(f"PiVentParams: flow_initial = {self.flow_initial!r} must not "
                                  f"exceed max_flow = {self.max_flow!r}")
        if self.leakage_area not in ("mid_section", "cavitator"):
            raise ModelInputError(f"PiVentParams: leakage_area = {self.leakage_area!r} must be "
                                  "'mid_section' or 'cavitator'")
        check_anti_windup("PiVentParams", self.anti_windup, self.tracking_time)


class PiVentilation(Controller):
    """mass_flow = clamp(ff + kp e + ki int(e) dt, 0, max_flow), e = L_ref - L.

    A cavity shorter than the reference (e > 0) needs more gas, hence the plus signs.
    """

    _name = "PiVentilation"
    PARAMS = PiVentParams
    STATE = ("integral", "flow", "flow_unlimited", "feedforward", "error")
    params: PiVentParams

    def _build(self) -> None:
        p = self.params
        self._tracking_time = default_tracking_time(p.kp, p.ki, p.tracking_time)

    def reset(self) -> None:
        # before the first step the output is the integral's initial value, so that a
        # controller started at a known flow gives that flow from t = 0
        self._integral = self.params.flow_initial
        self._flow_unlimited = self.params.flow_initial
        self._flow = self._limit(self.params.flow_initial)
        self._feedforward = 0.0
        self._error = 0.0

    def _limit(self, flow: float) -> float:
        return min(max(flow, 0.0), self.params.max_flow)

    def step(self, dt: float, *, depth: float, speed: float, cavity_length: float,
             cavity_length_ref: float) -> float:
        dt = check_step(self._name, dt)
        depth, speed, length, length_ref = _check_inputs(
            self._name, depth, speed, cavity_length, cavity_length_ref)
        p = self.params
        ff = 0.0
        if p.feedforward:
            ff = p.feedforward_gain * steady_ventilation_flow(
                depth, speed, length_ref, p.leakage_gamma, p.leakage_area)
        e = length_ref - length
        self._integral, self._flow_unlimited, self._flow = integral_update(
            p.anti_windup, self._integral, p.ki * e * dt, ff + p.kp * e, self._limit, dt,
            self._tracking_time, self._flow - self._flow_unlimited)
        self._feedforward = ff
        self._error = e
        return self._flow

    mass_flow = state_view("flow", "The air mass flow, kg/s.")
    flow_unlimited = state_view("flow_unlimited", "The flow before the limits, kg/s.")
    saturated = saturation_view("flow", "flow_unlimited")
    integral = state_view("integral", "The integral term, kg/s.")
    feedforward = state_view("feedforward", "The steady flow of the reference, kg/s.")
    error = state_view("error", "cavity_length_ref - cavity_length, m.")

    def signals(self) -> dict[str, float]:
        return {"mass_flow": self._flow, "flow_unlimited": self._flow_unlimited,
                "integral": self._integral, "feedforward": self._feedforward,
                "error": self._error}
