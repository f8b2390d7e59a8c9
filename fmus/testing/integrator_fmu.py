"""Test FMU: x' = u with x(0) = x0, exact for an input held over the step."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..common.fmu_base import SupercavSlave
from ..common.variables import Var


class TestIntegrator(SupercavSlave):
    MODEL_NAME = "TestIntegrator"
    DESCRIPTION = "Integrator, for master tests (its state is internal, to test FMU state)"
    VARIABLES = (
        Var("x0", "parameter", "1", "initial value", 0.0),
        Var("u", "input", "1", "rate", 0.0, min=-1e6, max=1e6),
        Var("x", "output", "1", "integral of the input"),
    )

    def create_model(self) -> Any:
        return {"x": np.array(self.real[self.vr["x0"]])}

    def initialize_outputs(self) -> None:
        self.real[self.vr["x"]] = self.model["x"]

    def step(self, time: float, dt: float) -> None:
        self.model["x"] = self.model["x"] + dt * self.real[self.vr["u"]]
        self.real[self.vr["x"]] = self.model["x"]

    def get_model_state(self) -> Any:
        return {"x": self.model["x"].copy()}

    def set_model_state(self, state: Any) -> None:
        self.model = {"x": np.asarray(state["x"], dtype=float)}
