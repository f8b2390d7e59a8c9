"""One FMU wrapper for every controller: the role's table in, the controller's step out.

A controller FMU names its numpy controller class, maps its FMU parameters to the
controller's constructor arguments and its inputs to `step()` keywords, and lists which of
`signals()` it publishes. At each do_step the controller is stepped with the communication
time the previous output was held (the step size the importer passes, or the time since
the previous step when the step size changes), on the inputs at the start of the step; its
output is then held over the step.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from ..common.fmu_base import SupercavSlave


class ControllerSlave(SupercavSlave):
    CONTROLLER: ClassVar[type]
    PARAMETERS: ClassVar[dict[str, str]] = {}
    """FMU parameter name -> controller constructor keyword."""
    INPUTS: ClassVar[dict[str, str]] = {}
    """FMU input name -> step() keyword."""
    SIGNALS: ClassVar[dict[str, str]] = {}
    """FMU output name -> key of the controller's signals()."""

    def controller_arguments(self) -> dict[str, Any]:
        """The controller's constructor arguments (by default from PARAMETERS)."""
        return {kw: self.value(name) for name, kw in self.PARAMETERS.items()}

    def create_model(self) -> Any:
        controller = self.CONTROLLER(**self.controller_arguments())
        self._input_vrs = [(kw, self.vr[name]) for name, kw in self.INPUTS.items()]
        self._output_vrs = [(key, self.vr[name]) for name, key in self.SIGNALS.items()]
        self._last_step: float | None = None
        return controller

    def initialize_outputs(self) -> None:
        self._publish()

    def _publish(self) -> None:
        signals = self.model.signals()
        real = self.real
        for key, vr in self._output_vrs:
            real[vr] = signals[key]

    def step(self, time: float, dt: float) -> None:
        # The controllers integrate over the time the previous output was held: the time
        # since the previous step, which differs from dt when the step size changes.
        # That is the previous call's step size (exact, where a difference of times would
        # carry round-off into the cached discrete matrices).
        held = dt if self._last_step is None else self._last_step
        real = self.real
        self.model.step(held, **{kw: float(real[vr]) for kw, vr in self._input_vrs})
        self._last_step = dt
        self._publish()

    def get_model_state(self) -> Any:
        state = self.model.get_state()
        state["__last_step"] = np.array(np.nan if self._last_step is None else self._last_step)
        return state

    def set_model_state(self, state: Any) -> None:
        state = dict(state)
        last = float(state.pop("__last_step"))
        self._last_step = None if np.isnan(last) else last
        self.model.set_state(state)
