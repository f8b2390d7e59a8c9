"""Propulsion that holds the commanded speed, role `speed`:
step(dt, speed=, speed_command=, sigma=, theta=) -> axial thrust [N].

Plant (the vehicle's axial equation, thrust along the body axis through the centre of mass):

    m dV/dt = T - D(V, sigma) - m g sin(theta),   D = Cx (rho/2) V^2 S_n,  Cx = cx0 (1 + sigma)

Linearised about the commanded speed V0 (sigma and theta held):

    m d(dV)/dt = dT - k_D dV,   k_D = dD/dV = Cx rho V0 S_n = 2 D(V0) / V0,   a = k_D / m

so the speed is a first-order lag with pole -a (7.5 1/s at 70 m/s, sigma = 0.035). The
thrust itself follows its command through a first-order lag of time constant tau (the
propulsion's response) after a saturation to [min_thrust, max_thrust].

Law:  T_c = sat(T_ff + kp e + ki int(e) dt),  e = V_cmd - V,
      T_ff = D(V_cmd, sigma) + m g sin(theta)  (the model's steady thrust at the command),
      tau dT/dt = T_c - T.

Design (`design_gains`): the PI zero -ki/kp is put on the plant pole -a, so the loop is
L(s) = w_c / (s (tau s + 1)) with w_c = kp / m: ki = kp a = w_c k_D. The crossover w_c is
the largest that keeps the closed loop tau s^2 + s + w_c critically damped,
w_c = 1 / (4 tau) (5 rad/s for tau = 50 ms; both poles at -1/(2 tau)). The feed-forward
supplies the steady drag and the weight's axial component as soon as sigma, theta or the
command change, so the integral only carries the model's residual (the rudder's share of
the drag, the difference between |v| and the axial velocity) and a dive does not wait for
the integral time 1/a; a step of the command, which the feed-forward passes straight on,
is answered faster than the designed loop and overshoots (ramp a changing command).
Anti-windup: the integral update of pid.integral_update
(clamping by default), on the saturated command.

Start (`start`): the thrust starts at the equilibrium of the initial state,
D(V0, sigma0) + m g sin(theta0) limited, and the integral so that the command equals that
thrust (a bumpless start): a vehicle launched at the commanded speed starts at rest in the
loop. Discrete form: at each step the lag advances over the time its command was held
(exactly, exp(-dt/tau)), then the command is computed from the inputs at the step's start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..cavity import correlations
from ..common import constants as c
from ..common.errors import ModelInputError
from ..vehicle.forces import cavitator_drag_coefficient
from .base import Controller, saturation_view, state_view
from .pid import AntiWindup, check_anti_windup, default_tracking_time, integral_update

DESIGN_SPEED = c.SPEED_NOMINAL
"""m/s: the commanded speed of every scenario, the design's linearisation point."""
DESIGN_SIGMA = correlations.sigma_for_savchenko_length(c.CAVITY_LENGTH_REF,
                                                      c.CAVITATOR_DIAMETER)
"""Cavitation number of the 1.8 m cavity the scenarios hold (Savchenko's length law),
0.0353."""
DEFAULT_TIME_CONSTANT = 0.05
"""s: thrust response of the propulsion (an assumption: the paper is silent)."""
DEFAULT_MAX_THRUST = 3000.0
"""N: 1.5 times the steady drag at the design point (2.0 kN), 130 m/s^2 of margin."""
DEFAULT_MIN_THRUST = 0.0
"""N: the propulsion pushes only (no reverse thrust)."""


def cavitator_drag(speed: float, sigma: float, cx0: float = c.CAVITATOR_CX0,
                   cavitator_diameter: float = c.CAVITATOR_DIAMETER,
                   rho: float = c.RHO_WATER) -> float:
    """Axial drag of the disk at zero rudder, Cx (rho/2) V^2 S_n, N."""
    area = 0.25 * math.pi * cavitator_diameter * cavitator_diameter
    return cavitator_drag_coefficient(cx0, sigma) * 0.5 * rho * speed * speed * area


def drag_slope(speed: float, sigma: float, cx0: float = c.CAVITATOR_CX0,
               cavitator_diameter: float = c.CAVITATOR_DIAMETER,
               rho: float = c.RHO_WATER) -> float:
    """k_D = dD/dV = 2 D / V, N per m/s: the speed loop's natural damping."""
    return 2.0 * cavitator_drag(speed, sigma, cx0, cavitator_diameter, rho) / speed


def crossover_for(time_constant: float) -> float:
    """w_c = 1 / (4 tau), rad/s: the largest crossover with a critically damped closed loop."""
    return 0.25 / time_constant


@dataclass(frozen=True)
class SpeedDesign:
    """The gains and what they give on the linearised loop L = w_c / (s (tau s + 1))."""

    kp: float
    """N per m/s"""
    ki: float
    """N per (m/s . s)"""
    zero: float
    """ki / kp = a, 1/s: the PI zero, on the plant pole"""
    crossover: float
    """w_c = kp / m, rad/s"""
    plant_pole: float
    """a = k_D / m, 1/s"""
    phase_margin: float
    """rad, at the crossover of |L| = 1 (with the lag)"""
    bandwidth: float
    """rad/s, where |T| = |L / (1 + L)| = 1/sqrt(2)"""


def design_gains(mass: float = c.VEHICLE_MASS, speed: float = DESIGN_SPEED,
                 sigma: float = DESIGN_SIGMA, time_constant: float = DEFAULT_TIME_CONSTANT,
                 crossover: float | None = None, cx0: float = c.CAVITATOR_CX0,
                 cavitator_diameter: float = c.CAVITATOR_DIAMETER,
                 rho: float = c.RHO_WATER) -> SpeedDesign:
    """PI gains from the linearised speed dynamics (module doc): kp = m w_c, ki = w_c k_D.

    `crossover` None: w_c = 1 / (4 tau).
    """
    for name, value in (("mass", mass), ("speed", speed), ("time_constant", time_constant)):
        if not (math.isfinite(value) and value > 0.0):
            raise ModelInputError(f"design_gains: {name} = {value!r} must be finite and > 0")
    wc = crossover_for(time_constant) if crossover is None else float(crossover)
    if not (math.isfinite(wc) and wc > 0.0):
        raise ModelInputError(f"design_gains: crossover = {crossover!r} must be finite, > 0")
    k_d = drag_slope(speed, sigma, cx0, cavitator_diameter, rho)
    tau = time_constant
    # |L(jw)| = 1: w^2 (1 + w^2 tau^2) = w_c^2, a quadratic in w^2
    w_gc = math.sqrt((math.sqrt(1.0 + 4.0 * tau * tau * wc * wc) - 1.0) / (2.0 * tau * tau))
    phase_margin = 0.5 * math.pi - math.atan(w_gc * tau)
    # T = w_c / (tau s^2 + s + w_c): |T(jw)|^2 = 1/2 is a quadratic in w^2
    b = 1.0 - 2.0 * tau * wc
    w2 = (-b + math.sqrt(b * b + 4.0 * tau * tau * wc * wc)) / (2.0 * tau * tau)
    pole = k_d / mass
    return SpeedDesign(kp=mass * wc, ki=wc * k_d, zero=pole, crossover=wc, plant_pole=pole,
                       phase_margin=phase_margin, bandwidth=math.sqrt(w2))


_DESIGN = design_gains()


@dataclass(frozen=True)
class SpeedParams:
    """Parameters of SpeedHold (SI units). The gains default to `design_gains()`: kp in N
    per m/s, zero = ki / kp in 1/s (so ki = kp zero, N per m)."""

    kp: float = _DESIGN.kp
    zero: float = _DESIGN.zero
    time_constant: float = DEFAULT_TIME_CONSTANT
    max_thrust: float = DEFAULT_MAX_THRUST
    min_thrust: float = DEFAULT_MIN_THRUST
    feedforward: bool = True
    mass: float = c.VEHICLE_MASS
    cx0: float = c.CAVITATOR_CX0
    cavitator_diameter: float = c.CAVITATOR_DIAMETER
    rho: float = c.RHO_WATER
    gravity: float = c.GRAVITY
    anti_windup: AntiWindup = "clamping"
    tracking_time: float | None = None

    def __post_init__(self) -> None:
        for name in ("kp", "zero", "cx0", "gravity"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ModelInputError(f"SpeedParams: {name} = {value!r} must be finite, >= 0")
        for name in ("time_constant", "mass", "cavitator_diameter", "rho"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ModelInputError(f"SpeedParams: {name} = {value!r} must be finite, > 0")
        if not (math.isfinite(self.min_thrust) and math.isfinite(self.max_thrust)
                and self.min_thrust < self.max_thrust):
            raise ModelInputError(f"SpeedParams: thrust limits [{self.min_thrust!r}, "
                                  f"{self.max_thrust!r}] N must be finite with min < max")
        check_anti_windup("SpeedParams", self.anti_windup, self.tracking_time)

    @property
    def ki(self) -> float:
        """Integral gain kp zero, N per m (N per m/s of error and second)."""
        return self.kp * self.zero


class SpeedHold(Controller):
    """Role `speed`: PI with feed-forward on the speed error, saturation, thrust lag."""

    _name = "SpeedHold"
    PARAMS = SpeedParams
    STATE = ("thrust", "command", "command_unlimited", "integral", "feedforward", "error")
    params: SpeedParams

    def _build(self) -> None:
        p = self.params
        self._tracking_time = default_tracking_time(p.kp, p.ki, p.tracking_time)

    def reset(self) -> None:
        """Back to the state after construction: at rest at the design point, level."""
        self.start(speed=DESIGN_SPEED, speed_command=DESIGN_SPEED, sigma=DESIGN_SIGMA,
                   theta=0.0)

    def _limit(self, thrust: float) -> float:
        return min(max(thrust, self.params.min_thrust), self.params.max_thrust)

    def steady_thrust(self, speed: float, sigma: float, theta: float) -> float:
        """The thrust that holds `speed`: D(speed, sigma) + m g sin(theta), N."""
        p = self.params
        return (cavitator_drag(speed, sigma, p.cx0, p.cavitator_diameter, p.rho)
                + p.mass * p.gravity * math.sin(theta))

    def _feedforward_for(self, speed_command: float, sigma: float, theta: float) -> float:
        return self.steady_thrust(speed_command, sigma, theta) if self.params.feedforward \
            else 0.0

    def start(self, *, speed: float, speed_command: float, sigma: float,
              theta: float) -> float:
        """Start at the equilibrium of the initial state (module doc); returns the thrust."""
        speed, speed_command, sigma, theta = self._inputs(
            speed=speed, speed_command=speed_command, sigma=sigma, theta=theta)
        p = self.params
        self._thrust = self._limit(self.steady_thrust(speed, sigma, theta))
        self._error = speed_command - speed
        self._feedforward = self._feedforward_for(speed_command, sigma, theta)
        self._integral = self._thrust - self._feedforward - p.kp * self._error
        self._command = self._thrust
        self._command_unlimited = self._thrust
        return self._thrust

    def step(self, dt: float, *, speed: float, speed_command: float, sigma: float,
             theta: float) -> float:
        dt, speed, speed_command, sigma, theta = self._checked(
            dt, speed=speed, speed_command=speed_command, sigma=sigma, theta=theta)
        p = self.params
        # the thrust over the interval its command was held (exact for a held command)
        self._thrust += (1.0 - math.exp(-dt / p.time_constant)) * (self._command - self._thrust)
        e = speed_command - speed
        ff = self._feedforward_for(speed_command, sigma, theta)
        self._integral, self._command_unlimited, self._command = integral_update(
            p.anti_windup, self._integral, p.ki * e * dt, ff + p.kp * e, self._limit, dt,
            self._tracking_time, self._command - self._command_unlimited)
        self._feedforward = ff
        self._error = e
        return self._thrust

    thrust = state_view("thrust", "The propulsion's thrust now, N (the lag's output).")
    command = state_view("command", "The limited thrust command, N.")
    command_unlimited = state_view("command_unlimited", "The thrust command before the "
                                   "limits, N.")
    saturated = saturation_view("command", "command_unlimited")
    integral = state_view("integral", "The integral term, N.")
    feedforward = state_view("feedforward", "The steady thrust at the command, N.")
    error = state_view("error", "speed_command - speed, m/s.")

    def signals(self) -> dict[str, float]:
        return {"thrust": self._thrust, "command": self._command,
                "command_unlimited": self._command_unlimited, "integral": self._integral,
                "feedforward": self._feedforward, "error": self._error}
