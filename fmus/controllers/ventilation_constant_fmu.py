"""VentilationConstant FMU: a fixed mass flow of air (the paper's Section 5.6 baseline)."""

from __future__ import annotations

from ..common.variables import Var
from .controller_slave import ControllerSlave
from .roles import VENTILATION_INPUTS, VENTILATION_OUTPUTS
from .ventilation import DEFAULT_CONSTANT_FLOW, ConstantVentilation

VENTILATION_STEP_KEYWORDS = {"depth": "depth", "speed": "speed",
                             "cavity.length": "cavity_length",
                             "cavity.length_ref": "cavity_length_ref"}


class VentilationConstant(ControllerSlave):
    MODEL_NAME = "VentilationConstant"
    DESCRIPTION = "Constant ventilation: a fixed mass flow of air whatever the cavity does"
    VARIABLES = (
        *VENTILATION_INPUTS,
        *VENTILATION_OUTPUTS,
        Var("mass_flow", "parameter", "kg/s", "the fixed mass flow of injected air",
            DEFAULT_CONSTANT_FLOW, min=0.0, max=10.0),
    )
    CONTROLLER = ConstantVentilation
    PARAMETERS = {"mass_flow": "mass_flow"}
    INPUTS = VENTILATION_STEP_KEYWORDS
    SIGNALS = {"ventilation.mass_flow": "mass_flow"}
