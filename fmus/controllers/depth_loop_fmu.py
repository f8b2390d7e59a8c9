"""DepthLoop FMU: the paper's outer depth loop (Eq. 37), role `depth`."""

from __future__ import annotations

from ..common.variables import Var
from .controller_slave import ControllerSlave
from .depth_loop import DepthLoop as DepthController
from .depth_loop import DepthParams
from .roles import DEPTH_INPUTS, DEPTH_OUTPUTS

_D = DepthParams()


class DepthLoop(ControllerSlave):
    MODEL_NAME = "DepthLoop"
    DESCRIPTION = ("Depth loop: tracking differentiator on the depth command, PID on the depth "
                   "error with the derivative on (command rate - depth rate), pitch command out")
    VARIABLES = (
        *DEPTH_INPUTS,
        *DEPTH_OUTPUTS,
        Var("theta_unlimited", "output", "rad", "pitch command before the limit"),
        Var("td.v1", "output", "m", "smoothed depth command"),
        Var("td.v2", "output", "m/s", "rate of the smoothed depth command"),
        Var("a_td", "parameter", "1/s", "tracking differentiator fast factor", _D.a_td,
            min=1e-6),
        Var("kp", "parameter", "rad/m", "proportional gain", _D.kp, min=0.0),
        Var("ki", "parameter", "rad/(m.s)", "integral gain", _D.ki, min=0.0),
        Var("kd", "parameter", "rad.s/m", "derivative gain on (command rate - depth rate)",
            _D.kd, min=0.0),
        Var("max_pitch", "parameter", "rad", "pitch command limit", _D.max_pitch, min=1e-6),
        Var("speed", "parameter", "m/s", "forward speed for the rate feed-forward", _D.speed,
            min=1e-3),
        Var("rate_feedforward", "parameter", "1", "add the pitch that the command rate needs",
            _D.rate_feedforward),
    )
    CONTROLLER = DepthController
    PARAMETERS = {name: name for name in ("a_td", "kp", "ki", "kd", "max_pitch", "speed",
                                          "rate_feedforward")}
    INPUTS = {"depth_ref": "depth_ref", "depth": "depth", "depth_rate": "depth_rate"}
    SIGNALS = {"theta_ref": "theta_ref", "theta_unlimited": "theta_unlimited", "td.v1": "v1",
               "td.v2": "v2"}
