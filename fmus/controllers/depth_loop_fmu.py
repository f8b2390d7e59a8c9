"""DepthLoop FMU: the paper's outer depth loop (Eq. 37), role `depth`, with the trim pitch
from the trim schedule in its resources: level flight's, or in a turn (input turn_rate) the
steady turn's (fmus/controllers/depth_turn.py)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pythonfmu.enums import Fmi2Status

from ..common.errors import ModelInputError
from ..common.variables import Var
from .controller_slave import ControllerSlave
from .depth_loop import DepthParams
from .depth_turn import TurnTrimDepthLoop
from .roles import DEPTH_INPUTS, DEPTH_OUTPUTS
from .trim_schedule import SCHEDULE_FILE, scheduled_trim_pitch, scheduled_turn_pitch

_D = DepthParams()


class DepthLoop(ControllerSlave):
    MODEL_NAME = "DepthLoop"
    DESCRIPTION = ("Depth loop: tracking differentiator on the depth command, PID on the depth "
                   "error with the derivative on (command rate - depth rate), trim pitch and "
                   "flight-path feed-forward, pitch command out")
    VARIABLES = (
        *DEPTH_INPUTS,
        *DEPTH_OUTPUTS,
        Var("theta_unlimited", "output", "rad", "pitch command before the limit"),
        Var("td.v1", "output", "m", "smoothed depth command"),
        Var("td.v2", "output", "m/s", "rate of the smoothed depth command"),
        Var("trim_pitch", "output", "rad", "trim pitch added to the command: steady level "
            "flight's, or the steady turn's at turn_rate (0 without the trim feed-forward)"),
        Var("a_td", "parameter", "1/s", "tracking differentiator fast factor", _D.a_td,
            min=1e-6),
        Var("kp", "parameter", "rad/m", "proportional gain", _D.kp, min=0.0),
        Var("ki", "parameter", "rad/(m.s)", "integral gain", _D.ki, min=0.0),
        Var("kd", "parameter", "rad.s/m", "derivative gain on (command rate - depth rate)",
            _D.kd, min=0.0),
        Var("max_pitch", "parameter", "rad", "pitch command limit", _D.max_pitch, min=1e-6),
        Var("speed", "parameter", "m/s", "forward speed for the feed-forwards", _D.speed,
            min=1e-3),
        Var("rate_feedforward", "parameter", "1", "add the pitch that the command rate needs",
            _D.rate_feedforward),
        Var("trim_feedforward", "parameter", "1", "add the trim pitch of the schedule in "
            "resources/ at speed and trim.cavity_length (false: the paper's law)", True),
        Var("trim.cavity_length", "parameter", "m", "cavity length the trim pitch is taken "
            "for (the ventilation's reference)", 1.8, min=1e-3),
    )
    CONTROLLER = TurnTrimDepthLoop
    PARAMETERS = {name: name for name in ("a_td", "kp", "ki", "kd", "max_pitch", "speed",
                                          "rate_feedforward")}
    INPUTS = {"depth_ref": "depth_ref", "depth": "depth", "depth_rate": "depth_rate",
              "turn_rate": "turn_rate"}
    SIGNALS = {"theta_ref": "theta_ref", "theta_unlimited": "theta_unlimited", "td.v1": "v1",
               "td.v2": "v2", "trim_pitch": "trim_pitch"}

    def create_model(self) -> Any:
        self._trim_pitch = self._scheduled_trim() if self.value("trim_feedforward") else 0.0
        self._turn_profile = (self._scheduled_turn() if self.value("trim_feedforward")
                              else ([0.0], [0.0]))
        return super().create_model()

    def controller_arguments(self) -> dict[str, Any]:
        accelerations, pitch = self._turn_profile
        return {**super().controller_arguments(), "trim_pitch": self._trim_pitch,
                "turn_accelerations": accelerations, "turn_trim_pitch": pitch}

    def _scheduled_turn(self) -> tuple[list[float], list[float]]:
        accelerations, pitch = scheduled_turn_pitch(Path(self.resources) / SCHEDULE_FILE,
                                                    float(self.value("speed")),
                                                    float(self.value("trim.cavity_length")))
        pitch[0] = self._trim_pitch  # the level trim, as _scheduled_trim read it
        return accelerations.tolist(), pitch.tolist()

    def _scheduled_trim(self) -> float:
        if not self.resources:
            raise ModelInputError(f"no resources folder: cannot read {SCHEDULE_FILE}")
        pitch, warning = scheduled_trim_pitch(Path(self.resources) / SCHEDULE_FILE,
                                              float(self.value("speed")),
                                              float(self.value("trim.cavity_length")))
        if warning:
            self.log(f"{self.modelName}: {warning}", Fmi2Status.warning)
        return pitch
