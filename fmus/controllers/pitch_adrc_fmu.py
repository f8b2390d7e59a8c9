"""PitchADRC FMU: the paper's ADRC pitch controller (Eqs. 29-31, 36), role `pitch`."""

from __future__ import annotations

from ..common.variables import Var
from .adrc import AdrcParams, AdrcPitch
from .controller_slave import ControllerSlave
from .eso import resolved_bandwidth
from .roles import PITCH_INPUTS, PITCH_OUTPUTS

_D = AdrcParams()
_WO = resolved_bandwidth(_D.wo)
PITCH_STEP_KEYWORDS = {"theta_ref": "theta_ref", "theta": "theta", "omega_z": "omega_z"}
ADRC_PARAMETERS = ("a_td", "wo", "b0", "kp", "kw", "max_deflection", "max_rate")
ADRC_SIGNALS = {"delta_unlimited": "delta_unlimited", "td.v1": "v1", "td.v2": "v2",
                "eso.z1": "z1", "eso.z2": "z2", "eso.z3": "z3"}


def adrc_variables(angle: str, rate: str, acceleration: str) -> tuple[Var, ...]:
    """The ADRC's extra outputs and parameters, worded for the channel it controls (the
    same law serves pitch and heading)."""
    return (
        Var("delta_unlimited", "output", "rad", "rudder command before the limits"),
        Var("td.v1", "output", "rad", f"tracking differentiator: smoothed {angle} command"),
        Var("td.v2", "output", "rad/s", "tracking differentiator: its rate"),
        Var("eso.z1", "output", "rad", f"observer: {angle} estimate"),
        Var("eso.z2", "output", "rad/s", f"observer: {rate} estimate"),
        Var("eso.z3", "output", "rad/s2", "observer: total disturbance estimate"),
        Var("a_td", "parameter", "1/s", "tracking differentiator fast factor", _D.a_td,
            min=1e-6),
        Var("wo", "parameter", "rad/s", "observer bandwidth (betas 3wo, 3wo^2, wo^3)", _WO,
            min=1e-6),
        Var("b0", "parameter", "1/s2", f"control gain estimate: {acceleration} per rudder "
            "radian", _D.b0, min=1e-9),
        Var("kp", "parameter", "1/s2", "state-error feedback gain on the angle", _D.kp, min=0.0),
        Var("kw", "parameter", "1/s", "state-error feedback gain on the rate", _D.kw, min=0.0),
        Var("max_deflection", "parameter", "rad", "rudder magnitude limit",
            _D.max_deflection, min=1e-6),
        Var("max_rate", "parameter", "rad/s", "rudder rate limit", _D.max_rate, min=1e-6),
    )


class PitchADRC(ControllerSlave):
    MODEL_NAME = "PitchADRC"
    DESCRIPTION = ("ADRC pitch controller: tracking differentiator, third-order linear ESO "
                   "(zero-order-hold current observer), state-error feedback, rudder limits")
    VARIABLES = (*PITCH_INPUTS, *PITCH_OUTPUTS,
                 *adrc_variables("pitch angle", "pitch rate", "pitch acceleration"),
                 Var("observer_input_delay", "parameter", "1", "macro steps between command "
                     "and actuation seen by the observer (0 Gauss-Seidel, 1 Jacobi)",
                     _D.observer_input_delay, min=0, max=10))
    CONTROLLER = AdrcPitch
    PARAMETERS = {name: name for name in (*ADRC_PARAMETERS, "observer_input_delay")}
    INPUTS = PITCH_STEP_KEYWORDS
    SIGNALS = {"delta_h": "delta_h", **ADRC_SIGNALS}
