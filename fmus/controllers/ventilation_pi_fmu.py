"""VentilationPI FMU: a classical PI cavity-length controller, the DQN's honest rival."""

from __future__ import annotations

from ..common.variables import Var
from .controller_slave import ControllerSlave
from .roles import VENTILATION_INPUTS, VENTILATION_OUTPUTS
from .ventilation import PiVentilation, PiVentParams
from .ventilation_constant_fmu import VENTILATION_STEP_KEYWORDS

_D = PiVentParams()


class VentilationPI(ControllerSlave):
    MODEL_NAME = "VentilationPI"
    DESCRIPTION = ("PI cavity-length controller with optional steady-state feed-forward, "
                   "clamped to [0, max_flow] with anti-windup")
    VARIABLES = (
        *VENTILATION_INPUTS,
        *VENTILATION_OUTPUTS,
        Var("pi.integral", "output", "kg/s", "integral term"),
        Var("pi.feedforward", "output", "kg/s", "feed-forward term"),
        Var("kp", "parameter", "kg/(s.m)", "proportional gain", _D.kp, min=0.0),
        Var("ki", "parameter", "kg/(s2.m)", "integral gain", _D.ki, min=0.0),
        Var("max_flow", "parameter", "kg/s", "largest mass flow the valve gives", _D.max_flow,
            min=1e-9),
        Var("flow_initial", "parameter", "kg/s", "initial value of the integral term",
            _D.flow_initial, min=0.0),
        Var("feedforward", "parameter", "1", "add the steady flow that holds the reference",
            _D.feedforward),
        Var("feedforward_gain", "parameter", "1", "scale of the feed-forward",
            _D.feedforward_gain, min=0.0),
    )
    CONTROLLER = PiVentilation
    PARAMETERS = {name: name for name in ("kp", "ki", "max_flow", "flow_initial",
                                          "feedforward", "feedforward_gain")}
    INPUTS = VENTILATION_STEP_KEYWORDS
    SIGNALS = {"ventilation.mass_flow": "mass_flow", "pi.integral": "integral",
               "pi.feedforward": "feedforward"}
