"""HeadingPID FMU: the paper's pitch PID (Eq. 60) on the yaw channel, role `heading`, the
rival of HeadingADRC with the same interface and the same (pitch) gains, since the two
channels share the rudder gain and the inertia."""

from __future__ import annotations

from .controller_slave import ControllerSlave
from .heading_adrc_fmu import HEADING_STEP_KEYWORDS
from .pid import PidPitch
from .pitch_pid_fmu import PID_PARAMETERS, PID_SIGNALS, pid_variables
from .roles import HEADING_INPUTS, HEADING_OUTPUTS


class HeadingPID(ControllerSlave):
    MODEL_NAME = "HeadingPID"
    DESCRIPTION = "PID heading controller (the paper's Eq. 60 gains) with rudder limits"
    VARIABLES = (*HEADING_INPUTS, *HEADING_OUTPUTS, *pid_variables("omega_y"))
    CONTROLLER = PidPitch
    PARAMETERS = {name: name for name in PID_PARAMETERS}
    INPUTS = HEADING_STEP_KEYWORDS
    SIGNALS = {"delta_v": "delta_h", **PID_SIGNALS}
