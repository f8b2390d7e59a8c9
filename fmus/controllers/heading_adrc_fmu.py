"""HeadingADRC FMU: the pitch ADRC's law on the yaw channel, role `heading`.

The yaw channel of this body is the pitch channel turned by 90 degrees: the same cavitator
(the vertical rudder delta_v turns its normal as delta_h does), J_yy = J_zz, so the same
control gain b0 = q S_n Cx x_c / J_yy and the same bandwidths apply (docs/controllers.md).
"""

from __future__ import annotations

from ..common.variables import Var
from .adrc import AdrcParams, AdrcPitch
from .controller_slave import ControllerSlave
from .roles import HEADING_INPUTS, HEADING_OUTPUTS

_D = AdrcParams()
HEADING_STEP_KEYWORDS = {"psi_ref": "theta_ref", "psi": "theta", "omega_y": "omega_z"}
"""FMU input -> keyword of the angle controllers' step() (written for pitch)."""


class HeadingADRC(ControllerSlave):
    MODEL_NAME = "HeadingADRC"
    DESCRIPTION = ("ADRC heading controller: tracking differentiator, third-order linear ESO, "
                   "state-error feedback, vertical rudder limits")
    VARIABLES = (
        *HEADING_INPUTS,
        *HEADING_OUTPUTS,
        Var("delta_unlimited", "output", "rad", "rudder command before the limits"),
        Var("td.v1", "output", "rad", "tracking differentiator: smoothed heading command"),
        Var("td.v2", "output", "rad/s", "tracking differentiator: its rate"),
        Var("eso.z1", "output", "rad", "observer: heading estimate"),
        Var("eso.z2", "output", "rad/s", "observer: yaw rate estimate"),
        Var("eso.z3", "output", "rad/s2", "observer: total disturbance estimate"),
        Var("a_td", "parameter", "1/s", "tracking differentiator fast factor", _D.a_td,
            min=1e-6),
        Var("wo", "parameter", "rad/s", "observer bandwidth (betas 3wo, 3wo^2, wo^3)", _D.wo,
            min=1e-6),
        Var("b0", "parameter", "1/s2", "control gain estimate: yaw acceleration per rudder "
            "radian", _D.b0, min=1e-9),
        Var("kp", "parameter", "1/s2", "state-error feedback gain on the angle", _D.kp, min=0.0),
        Var("kw", "parameter", "1/s", "state-error feedback gain on the rate", _D.kw, min=0.0),
        Var("max_deflection", "parameter", "rad", "rudder magnitude limit",
            _D.max_deflection, min=1e-6),
        Var("max_rate", "parameter", "rad/s", "rudder rate limit", _D.max_rate, min=1e-6),
    )
    CONTROLLER = AdrcPitch
    PARAMETERS = {name: name for name in ("a_td", "wo", "b0", "kp", "kw", "max_deflection",
                                          "max_rate")}
    INPUTS = HEADING_STEP_KEYWORDS
    SIGNALS = {"delta_v": "delta_h", "delta_unlimited": "delta_unlimited", "td.v1": "v1",
               "td.v2": "v2", "eso.z1": "z1", "eso.z2": "z2", "eso.z3": "z3"}
