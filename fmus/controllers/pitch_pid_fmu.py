"""PitchPID FMU: the paper's PID pitch controller (Eq. 60) with the ADRC's interface."""

from __future__ import annotations

from ..common.variables import Var
from .controller_slave import ControllerSlave
from .pid import PidParams, PidPitch
from .pitch_adrc_fmu import PITCH_STEP_KEYWORDS
from .roles import PITCH_INPUTS, PITCH_OUTPUTS

_D = PidParams()
PID_PARAMETERS = ("kp", "ki", "kd", "max_deflection", "max_rate")
PID_SIGNALS = {"delta_unlimited": "delta_unlimited", "pid.integral": "integral"}


def pid_variables(rate: str) -> tuple[Var, ...]:
    """The PID's extra outputs and parameters (the same law serves pitch and heading)."""
    return (
        Var("delta_unlimited", "output", "rad", "rudder command before the limits"),
        Var("pid.integral", "output", "rad", "integral term"),
        Var("kp", "parameter", "1", "proportional gain, rad of rudder per rad of error",
            _D.kp, min=0.0),
        Var("ki", "parameter", "1/s", "integral gain", _D.ki, min=0.0),
        Var("kd", "parameter", "s", f"derivative gain on -{rate}", _D.kd, min=0.0),
        Var("max_deflection", "parameter", "rad", "rudder magnitude limit",
            _D.max_deflection, min=1e-6),
        Var("max_rate", "parameter", "rad/s", "rudder rate limit", _D.max_rate, min=1e-6),
    )


class PitchPID(ControllerSlave):
    MODEL_NAME = "PitchPID"
    DESCRIPTION = "PID pitch controller (paper Eq. 60) with rudder limits and anti-windup"
    VARIABLES = (*PITCH_INPUTS, *PITCH_OUTPUTS, *pid_variables("omega_z"))
    CONTROLLER = PidPitch
    PARAMETERS = {name: name for name in PID_PARAMETERS}
    INPUTS = PITCH_STEP_KEYWORDS
    SIGNALS = {"delta_h": "delta_h", **PID_SIGNALS}
