"""HeadingADRC FMU: the pitch ADRC's law on the yaw channel, role `heading`.

The yaw channel of this body is the pitch channel turned by 90 degrees: the same cavitator
(the vertical rudder delta_v turns its normal as delta_h does), J_yy = J_zz, so the same
control gain b0 = q S_n Cx x_c / J_yy and the same bandwidths apply (docs/controllers.md).
"""

from __future__ import annotations

from .adrc import AdrcPitch
from .controller_slave import ControllerSlave
from .pitch_adrc_fmu import ADRC_PARAMETERS, ADRC_SIGNALS, adrc_variables
from .roles import HEADING_INPUTS, HEADING_OUTPUTS

HEADING_STEP_KEYWORDS = {"psi_ref": "theta_ref", "psi": "theta", "omega_y": "omega_z"}
"""FMU input -> keyword of the angle controllers' step() (written for pitch)."""


class HeadingADRC(ControllerSlave):
    MODEL_NAME = "HeadingADRC"
    DESCRIPTION = ("ADRC heading controller: tracking differentiator, third-order linear ESO, "
                   "state-error feedback, vertical rudder limits")
    VARIABLES = (*HEADING_INPUTS, *HEADING_OUTPUTS,
                 *adrc_variables("heading", "yaw rate", "yaw acceleration"))
    CONTROLLER = AdrcPitch
    PARAMETERS = {name: name for name in ADRC_PARAMETERS}
    INPUTS = HEADING_STEP_KEYWORDS
    SIGNALS = {"delta_v": "delta_h", **ADRC_SIGNALS}
