"""Scenarios of the ventilation loop and the flight that runs the cavity model through one.

A `Scenario` is everything that defines an episode: the start of the cavity, the point of
the envelope, the depth rate and the disturbances in speed and ambient pressure. `Flight`
advances `fmus.cavity.model.CavityModel` (the Cavity FMU's code) along it with a given air
mass flow. The training environment (cavity_env.py), the held-out evaluation
(evaluate.py) and the tests all use these two, so the episodes they run are the same
physics (docs/dqn.md, "Scenarios").

Trajectory (ideal depth control, as in the paper's simplified motion): depth
`clip(depth + depth_rate t, 0, 25)` m, the velocity along the flight path with magnitude

    V(t) = speed + speed_amplitude sin(speed_omega t + speed_phase) + speed_step [t >= step_time]

and, when a pressure disturbance is given, the ambient pressure at the cavitator

    p(t) = p_surface + rho g depth(t) + pressure_amplitude sin(pressure_omega t + pressure_phase)
           + pressure_step [t >= step_time]

through the model's ambient-pressure override (Eq. 59's form). The controller is told the
hydrostatic depth of p(t), `depth(t) + (p - p_hydrostatic) / (rho g)`, as in Eq. 59.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Literal

import numpy as np

from fmus.cavity.model import (
    CavityInputs,
    CavityModel,
    CavityParams,
    steady_ventilation_for_length,
)
from fmus.cavity.steady import sigma_for_length, steady_length_for_mass_flow
from fmus.common import constants

Start = Literal["natural", "reference", "length"]
DEPTH_LIMITS = (0.0, 25.0)
"""m: the trajectory levels off here (20 m + 2 m/s x 5 s would reach 30 m)."""
SPEED_LIMITS = (45.0, 95.0)
"""m/s: the disturbed speed is clipped here (the policy's envelope is 55-85 m/s)."""
MIN_START_LENGTH = 1.0
"""m: a natural or drawn start shorter than this starts as the steady 1.0 m cavity instead
(deep and slow the natural cavity is shorter than the 0.8 m body, which ends an FMU run)."""
PULSATION_LIMIT = 2.645
"""sigma_v / sigma_c above which the gas-filled cavity self-oscillates (Paryshev's limit
near 2.645; the model's cavity pulsates from about 2.6, docs/dqn.md)."""


@dataclass(frozen=True)
class Scenario:
    """One episode: start, envelope point, depth rate, disturbances (see module doc)."""

    speed: float = 70.0
    depth: float = 5.0
    depth_rate: float = 0.0
    start: Start = "reference"
    start_length: float = 0.0
    """m, for start = "length": the steady cavity of that length (natural if longer)."""
    speed_amplitude: float = 0.0
    speed_omega: float = 0.0
    speed_phase: float = 0.0
    pressure_amplitude: float = 0.0
    pressure_omega: float = 0.0
    pressure_phase: float = 0.0
    speed_step: float = 0.0
    pressure_step: float = 0.0
    step_time: float = math.inf

    def __post_init__(self) -> None:
        if self.start not in ("natural", "reference", "length"):
            raise ValueError(f"start = {self.start!r} must be natural, reference or length")
        if self.start == "length" and not self.start_length > 0.0:
            raise ValueError(f"start_length = {self.start_length!r} m must be > 0")
        if not self.speed > 0.0:
            raise ValueError(f"speed = {self.speed!r} m/s must be > 0")

    @property
    def pressure_disturbed(self) -> bool:
        return self.pressure_amplitude != 0.0 or self.pressure_step != 0.0

    @property
    def disturbed(self) -> bool:
        return (self.pressure_disturbed or self.speed_amplitude != 0.0
                or self.speed_step != 0.0)

    def depth_at(self, t: float) -> float:
        lo, hi = DEPTH_LIMITS
        return min(max(self.depth + self.depth_rate * t, lo), hi)

    def rate_at(self, t: float) -> float:
        """Depth rate, m/s, 0 once levelled off."""
        d = self.depth + self.depth_rate * t
        lo, hi = DEPTH_LIMITS
        return self.depth_rate if lo < d < hi else 0.0

    def speed_at(self, t: float) -> float:
        v = self.speed + self.speed_amplitude * math.sin(self.speed_omega * t + self.speed_phase)
        if t >= self.step_time:
            v += self.speed_step
        return min(max(v, SPEED_LIMITS[0]), SPEED_LIMITS[1])

    def pressure_offset_at(self, t: float) -> float:
        """Pa above the hydrostatic pressure of depth_at(t)."""
        dp = self.pressure_amplitude * math.sin(self.pressure_omega * t + self.pressure_phase)
        if t >= self.step_time:
            dp += self.pressure_step
        return dp

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def sample_scenario(rng: np.random.Generator, kind: str = "wide") -> Scenario:
    """Draw a scenario. "paper": the paper's training and test episodes (steady 1.8 m start,
    V ~ U(55, 85) m/s, depth ~ U(0, 20) m, rate ~ U(-2, 2) m/s, no disturbance). "wide":
    the same envelope, and starts and disturbances the controller meets (docs/dqn.md):

    - start: natural 30 %, steady at the reference 30 %, a steady cavity of U(1.0, 2.5) m
      40 % (natural where that is shorter than the natural cavity);
    - disturbance: none 25 %, sinusoids 50 % (speed amplitude U(0, 8) m/s, pressure
      amplitude U(0, 30) kPa, each omega U(1, 6) rad/s, Eq. 59's common omega and phase
      half of the time), steps 25 % (speed U(-8, 8) m/s and pressure U(-25, 25) kPa at
      t ~ U(0.5, 4) s).
    Eq. 59 (5 m/s, 20 kPa, 3 rad/s) lies inside the sinusoid ranges.
    """
    speed = float(rng.uniform(55.0, 85.0))
    depth = float(rng.uniform(0.0, 20.0))
    rate = float(rng.uniform(-2.0, 2.0))
    if kind == "paper":
        return Scenario(speed=speed, depth=depth, depth_rate=rate, start="reference")
    if kind != "wide":
        raise ValueError(f"scenario kind {kind!r} must be 'paper' or 'wide'")
    u = rng.random()
    start_length = float(rng.uniform(1.0, 2.5))
    start: Start = "natural" if u < 0.3 else "reference" if u < 0.6 else "length"
    d = rng.random()
    extra: dict[str, float] = {}
    if 0.25 <= d < 0.75:
        omega = float(rng.uniform(1.0, 6.0))
        phase = float(rng.uniform(0.0, 2.0 * math.pi))
        common = rng.random() < 0.5
        extra = dict(speed_amplitude=float(rng.uniform(0.0, 8.0)), speed_omega=omega,
                     speed_phase=phase,
                     pressure_amplitude=float(rng.uniform(0.0, 30e3)),
                     pressure_omega=omega if common else float(rng.uniform(1.0, 6.0)),
                     pressure_phase=phase if common else float(rng.uniform(0.0, 2 * math.pi)))
    elif d >= 0.75:
        extra = dict(speed_step=float(rng.uniform(-8.0, 8.0)),
                     pressure_step=float(rng.uniform(-25e3, 25e3)),
                     step_time=float(rng.uniform(0.5, 4.0)))
    return Scenario(speed=speed, depth=depth, depth_rate=rate, start=start,
                    start_length=start_length if start == "length" else 0.0, **extra)


def step_reward(length: float, length_ref: float, dt: float) -> float:
    """The paper's per-step reward, r = 20 (1 - 10 |L - L_ref| / L_ref) dt."""
    return 20.0 * (1.0 - 10.0 * abs(length - length_ref) / length_ref) * dt


def equivalent_depth(pressure: float, params: CavityParams) -> float:
    """Hydrostatic depth whose ambient pressure is `pressure`, m."""
    return (pressure - params.p_surface) / (params.rho * params.gravity)


class Flight:
    """The cavity model flown through a scenario; inputs refreshed every `input_dt`."""

    def __init__(self, scenario: Scenario, params: CavityParams, *,
                 length_ref: float = constants.CAVITY_LENGTH_REF,
                 input_dt: float = 5e-3) -> None:
        ratio = input_dt / params.dt
        if not (ratio >= 1.0 and abs(ratio - round(ratio)) < 1e-9):
            raise ValueError(f"input_dt = {input_dt!r} s must be a positive integer multiple "
                             f"of the cavity step {params.dt!r} s")
        self.scenario, self.params, self.length_ref = scenario, params, length_ref
        self.input_dt = input_dt
        self.model = CavityModel(params)
        self.inputs = CavityInputs(use_pressure_override=scenario.pressure_disturbed)
        self.time = 0.0
        self.x = 0.0
        self.flow = 0.0
        self.start_flow = 0.0
        self._k = 0  # input intervals flown

    # ------------------------------------------------------------ what the controller sees
    def pressure_at(self, t: float) -> float:
        prm = self.params
        return (prm.p_surface + prm.rho * prm.gravity * self.scenario.depth_at(t)
                + self.scenario.pressure_offset_at(t))

    def sensed_depth(self, t: float | None = None) -> float:
        """The depth the controller is told: the hydrostatic depth of the pressure."""
        t = self.time if t is None else t
        s = self.scenario
        return s.depth_at(t) + s.pressure_offset_at(t) / (self.params.rho * self.params.gravity)

    def speed(self, t: float | None = None) -> float:
        return self.scenario.speed_at(self.time if t is None else t)

    @property
    def length(self) -> float:
        return self.model.length

    # ------------------------------------------------------------------------- running
    def _set_inputs(self, t: float, t_mid: float) -> None:
        s, inp = self.scenario, self.inputs
        speed = s.speed_at(t_mid)
        rate = s.rate_at(t_mid)
        vx = math.sqrt(max(speed * speed - rate * rate, 1e-12))
        inp.cavitator_position = np.array([self.x, -s.depth_at(t), 0.0])
        inp.cavitator_velocity = np.array([vx, -rate, 0.0])
        inp.attitude = np.array([0.0, math.atan2(-rate, vx), 0.0])
        inp.ventilation_mass_flow = self.flow
        if s.pressure_disturbed:
            inp.ambient_pressure_override = self.pressure_at(t_mid)

    def start(self) -> None:
        """Build the initial cavity of the scenario's start at t = 0."""
        s, prm = self.scenario, self.params
        depth, speed = self.sensed_depth(0.0), s.speed_at(0.0)
        if s.start == "reference":
            flow = steady_ventilation_for_length(self.length_ref, depth, speed, prm)
        else:
            natural = steady_length_for_mass_flow(0.0, depth, speed, prm)
            length = natural if s.start == "natural" else s.start_length
            length = max(length, MIN_START_LENGTH)
            flow = 0.0 if length <= natural else steady_ventilation_for_length(
                length, depth, speed, prm)
        self.flow = self.start_flow = flow
        self.time, self.x, self._k = 0.0, 0.0, 0
        self._set_inputs(0.0, 0.0)
        self.model.initialize(self.inputs)

    def advance(self, duration: float, flow: float) -> None:
        """Fly `duration` s (a multiple of input_dt) with the air mass flow held."""
        n = round(duration / self.input_dt)
        if n < 1 or abs(n * self.input_dt - duration) > 1e-9 * duration:
            raise ValueError(f"duration = {duration!r} s is not a multiple of input_dt = "
                             f"{self.input_dt!r} s")
        self.flow = float(flow)
        h = self.input_dt
        s = self.scenario
        steady = s.speed_omega == 0.0 and s.pressure_omega == 0.0
        done = 0
        while done < n:
            t = self._k * h
            run = 1
            if steady:  # merge the intervals whose inputs are the same (no sinusoid)
                key = self._held(t + 0.5 * h)
                while done + run < n and self._held(t + (run + 0.5) * h) == key:
                    run += 1
            self._set_inputs(t, t + 0.5 * h)
            self.model.advance(run * h, self.inputs)
            self.x += float(self.inputs.cavitator_velocity[0]) * run * h
            self._k += run
            done += run
            self.time = self._k * h

    def _held(self, t: float) -> tuple[float, float, float]:
        s = self.scenario
        return (s.speed_at(t), s.rate_at(t), s.pressure_offset_at(t))


# ------------------------------------------------------------------------ feasibility
def feasibility(scenario: Scenario, params: CavityParams, *, duration: float,
                length_ref: float = constants.CAVITY_LENGTH_REF,
                sample_dt: float = 0.05) -> dict[str, Any]:
    """Whether holding `length_ref` is physically possible along the scenario.

    Two conditions, checked at every `sample_dt` over [0, duration]:
    - the steady cavity of `length_ref` is stable: sigma_v / sigma_c < PULSATION_LIMIT,
      with sigma_c the model's steady cavitation number of that length (above it the
      gas-filled cavity self-oscillates, and no flow holds it);
    - the natural cavity (no air) is shorter than `length_ref` (air can only lengthen a
      cavity).
    Returns feasible, max_sigma_ratio, max_natural_length and the reason when infeasible.
    """
    flight = Flight(scenario, params, length_ref=length_ref)
    sigma_c = sigma_for_length(length_ref, params)
    ratios, naturals = [], []
    for t in np.arange(0.0, duration + 1e-9, sample_dt):
        p = flight.pressure_at(float(t))
        v = scenario.speed_at(float(t))
        sigma_v = 2.0 * (p - params.p_vapour) / (params.rho * v * v)
        ratios.append(sigma_v / sigma_c)
        naturals.append(steady_length_for_mass_flow(0.0, equivalent_depth(p, params), v,
                                                    params))
    max_ratio, max_natural = float(max(ratios)), float(max(naturals))
    reasons = []
    if max_ratio >= PULSATION_LIMIT:
        reasons.append(f"sigma_v/sigma_c reaches {max_ratio:.2f} (pulsation)")
    if max_natural >= length_ref:
        reasons.append(f"natural cavity reaches {max_natural:.2f} m (too long)")
    return {"feasible": not reasons, "max_sigma_ratio": max_ratio,
            "max_natural_length": max_natural, "reason": "; ".join(reasons)}
