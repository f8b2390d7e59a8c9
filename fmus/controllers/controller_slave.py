"""One FMU wrapper for every controller: the role's table in, the controller's step out.

A controller FMU names its numpy controller class, maps its FMU parameters to the
controller's constructor arguments and its inputs to `step()` keywords, and lists which of
`signals()` it publishes. At each do_step the controller is stepped with the communication
step size the importer passes, on the inputs held at the start of the step; its output is
then held over the next step.
"""

from __future__ import annotations

from typing import Any, ClassVar

from ..common.fmu_base import SupercavSlave


class ControllerSlave(SupercavSlave):
    CONTROLLER: ClassVar[type]
    PARAMETERS: ClassVar[dict[str, str]] = {}
    """FMU parameter name -> controller constructor keyword."""
    INPUTS: ClassVar[dict[str, str]] = {}
    """FMU input name -> step() keyword."""
    SIGNALS: ClassVar[dict[str, str]] = {}
    """FMU output name -> key of the controller's signals()."""

    def create_model(self) -> Any:
        kwargs = {kw: self.value(name) for name, kw in self.PARAMETERS.items()}
        controller = self.CONTROLLER(**kwargs)
        self._input_vrs = [(kw, self.vr[name]) for name, kw in self.INPUTS.items()]
        self._output_vrs = [(key, self.vr[name]) for name, key in self.SIGNALS.items()]
        return controller

    def initialize_outputs(self) -> None:
        self._publish()

    def _publish(self) -> None:
        signals = self.model.signals()
        real = self.real
        for key, vr in self._output_vrs:
            real[vr] = signals[key]

    def step(self, time: float, dt: float) -> None:
        real = self.real
        self.model.step(dt, **{kw: float(real[vr]) for kw, vr in self._input_vrs})
        self._publish()
