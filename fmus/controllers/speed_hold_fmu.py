"""SpeedHold FMU: the propulsion that holds the commanded speed, role `speed`."""

from __future__ import annotations

from typing import Any

from ..common.variables import Var
from .controller_slave import ControllerSlave
from .roles import SPEED_INPUTS, SPEED_OUTPUTS
from .speed import SpeedHold as SpeedController
from .speed import SpeedParams

_D = SpeedParams()
SPEED_STEP_KEYWORDS = {"speed": "speed", "speed_command": "speed_command", "sigma": "sigma",
                       "theta": "theta"}


class SpeedHold(ControllerSlave):
    MODEL_NAME = "SpeedHold"
    DESCRIPTION = ("Propulsion holding the commanded speed: PI on the speed error plus the "
                   "steady thrust D(V_cmd, sigma) + m g sin(theta), limited, through a "
                   "first-order thrust lag; starts at the equilibrium thrust of the initial "
                   "state")
    VARIABLES = (
        *SPEED_INPUTS,
        *SPEED_OUTPUTS,
        Var("thrust_command", "output", "N", "limited thrust command (the lag's input)"),
        Var("thrust_unlimited", "output", "N", "thrust command before the limits"),
        Var("pi.integral", "output", "N", "integral term"),
        Var("pi.feedforward", "output", "N", "feed-forward term"),
        Var("kp", "parameter", "kg/s", "proportional gain, N of thrust per m/s of error",
            _D.kp, min=0.0),
        Var("zero", "parameter", "1/s", "PI zero ki / kp (the integral gain is kp zero)",
            _D.zero, min=0.0),
        Var("time_constant", "parameter", "s", "time constant of the thrust lag",
            _D.time_constant, min=1e-6),
        Var("max_thrust", "parameter", "N", "largest thrust", _D.max_thrust),
        Var("min_thrust", "parameter", "N", "smallest thrust", _D.min_thrust),
        Var("feedforward", "parameter", "1", "add the steady thrust at the commanded speed",
            _D.feedforward),
        Var("mass", "parameter", "kg", "vehicle mass (weight feed-forward)", _D.mass,
            min=1e-9),
        Var("cx0", "parameter", "1", "cavitator drag coefficient at sigma = 0", _D.cx0,
            min=0.0),
        Var("cavitator_diameter", "parameter", "m", "disk cavitator diameter",
            _D.cavitator_diameter, min=1e-9),
        Var("rho", "parameter", "kg/m3", "water density", _D.rho, min=1e-9),
        Var("gravity", "parameter", "m/s2", "gravitational acceleration", _D.gravity, min=0.0),
    )
    CONTROLLER = SpeedController
    PARAMETERS = {name: name for name in ("kp", "zero", "time_constant", "max_thrust",
                                          "min_thrust", "feedforward", "mass", "cx0",
                                          "cavitator_diameter", "rho", "gravity")}
    INPUTS = SPEED_STEP_KEYWORDS
    SIGNALS = {"thrust": "thrust", "thrust_command": "command",
               "thrust_unlimited": "command_unlimited", "pi.integral": "integral",
               "pi.feedforward": "feedforward"}

    def create_model(self) -> Any:
        controller = super().create_model()
        # initial outputs are computed from the inputs set so far (initialisation mode), so
        # the thrust starts at the equilibrium of the vehicle's initial state
        real = self.real
        controller.start(**{kw: float(real[vr]) for kw, vr in self._input_vrs})
        return controller
