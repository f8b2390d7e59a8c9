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
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from ..cavity import correlations
from ..cavity.leakage import reentrant_jet_flow
from ..common import constants as c
from ..common.errors import ModelInputError
from .pid import AntiWindup, check_anti_windup, default_tracking_time, integral_update
from .tracking_differentiator import check_finite, check_state, check_step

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


class ConstantVentilation:
    """Fixed mass flow; the inputs are checked but unused."""

    _name = "ConstantVentilation"

    def __init__(self, mass_flow: float = DEFAULT_CONSTANT_FLOW) -> None:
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

    def get_state(self) -> dict[str, np.ndarray]:
        return {}

    def set_state(self, state: Mapping[str, np.ndarray]) -> None:
        check_state(self._name, state, {})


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


class PiVentilation:
    """mass_flow = clamp(ff + kp e + ki int(e) dt, 0, max_flow), e = L_ref - L.

    A cavity shorter than the reference (e > 0) needs more gas, hence the plus signs.
    """

    _name = "PiVentilation"

    def __init__(self, params: PiVentParams | None = None, **overrides: object) -> None:
        base = params if params is not None else PiVentParams()
        self.params = replace(base, **overrides)
        p = self.params
        self._tracking_time = default_tracking_time(p.kp, p.ki, p.tracking_time)
        self.reset()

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

    @property
    def mass_flow(self) -> float:
        return self._flow

    @property
    def flow_unlimited(self) -> float:
        return self._flow_unlimited

    @property
    def saturated(self) -> bool:
        return self._flow != self._flow_unlimited

    @property
    def integral(self) -> float:
        """The integral term, kg/s."""
        return self._integral

    @property
    def feedforward(self) -> float:
        return self._feedforward

    @property
    def error(self) -> float:
        """cavity_length_ref - cavity_length, m."""
        return self._error

    def signals(self) -> dict[str, float]:
        return {"mass_flow": self._flow, "flow_unlimited": self._flow_unlimited,
                "integral": self._integral, "feedforward": self._feedforward,
                "error": self._error}

    _SCALARS = ("integral", "flow", "flow_unlimited", "feedforward", "error")

    def get_state(self) -> dict[str, np.ndarray]:
        return {k: np.array(getattr(self, "_" + k)) for k in self._SCALARS}

    def set_state(self, state: Mapping[str, np.ndarray]) -> None:
        check_state(self._name, state, {k: () for k in self._SCALARS})
        for k in self._SCALARS:
            setattr(self, "_" + k, float(state[k]))
