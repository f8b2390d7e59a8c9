"""HeadingPID FMU: the paper's pitch PID (Eq. 60) on the yaw channel, role `heading`, the
rival of HeadingADRC with the same interface and the same (pitch) gains, since the two
channels share the rudder gain and the inertia."""

from __future__ import annotations

from ..common.variables import Var
from .controller_slave import ControllerSlave
from .heading_adrc_fmu import HEADING_STEP_KEYWORDS
from .pid import PidParams, PidPitch
from .roles import HEADING_INPUTS, HEADING_OUTPUTS

_D = PidParams()


class HeadingPID(ControllerSlave):
    MODEL_NAME = "HeadingPID"
    DESCRIPTION = "PID heading controller (the paper's Eq. 60 gains) with rudder limits"
    VARIABLES = (
        *HEADING_INPUTS,
        *HEADING_OUTPUTS,
        Var("delta_unlimited", "output", "rad", "rudder command before the limits"),
        Var("pid.integral", "output", "rad", "integral term"),
        Var("kp", "parameter", "1", "proportional gain, rad of rudder per rad of error",
            _D.kp, min=0.0),
        Var("ki", "parameter", "1/s", "integral gain", _D.ki, min=0.0),
        Var("kd", "parameter", "s", "derivative gain on -omega_y", _D.kd, min=0.0),
        Var("max_deflection", "parameter", "rad", "rudder magnitude limit",
            _D.max_deflection, min=1e-6),
        Var("max_rate", "parameter", "rad/s", "rudder rate limit", _D.max_rate, min=1e-6),
    )
    CONTROLLER = PidPitch
    PARAMETERS = {name: name for name in ("kp", "ki", "kd", "max_deflection", "max_rate")}
    INPUTS = HEADING_STEP_KEYWORDS
    SIGNALS = {"delta_v": "delta_h", "delta_unlimited": "delta_unlimited",
               "pid.integral": "integral"}
