"""HeadingGuidance FMU: heading command in, a flyable heading reference out (role
`guidance`)."""

from __future__ import annotations

from ..common.variables import Var
from .controller_slave import ControllerSlave
from .heading_guidance import GuidanceParams, HeadingGuidanceLaw
from .roles import GUIDANCE_INPUTS, GUIDANCE_OUTPUTS

_D = GuidanceParams()


class HeadingGuidance(ControllerSlave):
    MODEL_NAME = "HeadingGuidance"
    DESCRIPTION = ("Heading guidance: the time-optimal heading reference under a turn-rate "
                   "limit (lateral acceleration / speed) and a turn-acceleration limit")
    VARIABLES = (
        *GUIDANCE_INPUTS,
        *GUIDANCE_OUTPUTS,
        Var("psi_rate_ref", "output", "rad/s", "rate of the heading reference"),
        Var("max_lateral_acceleration", "parameter", "m/s2", "lateral acceleration the turn "
            "may ask for", _D.max_lateral_acceleration, min=1e-6),
        Var("speed", "parameter", "m/s", "speed of the design (turn rate = acceleration / "
            "speed)", _D.speed, min=1e-3),
        Var("turn_time", "parameter", "s", "time for the turn rate to build up",
            _D.turn_time, min=1e-6),
    )
    CONTROLLER = HeadingGuidanceLaw
    PARAMETERS = {name: name for name in ("max_lateral_acceleration", "speed", "turn_time")}
    INPUTS = {"heading_command": "heading_command", "psi": "psi"}
    SIGNALS = {"psi_ref": "psi_ref", "psi_rate_ref": "psi_rate_ref"}
