"""Test FMU: y = offset + amplitude sin(2 pi f t), evaluated at the end of each step."""

from __future__ import annotations

import math

from ..common.fmu_base import SupercavSlave
from ..common.variables import Var


class TestSource(SupercavSlave):
    MODEL_NAME = "TestSource"
    DESCRIPTION = "Sine source with known output, for master tests"
    VARIABLES = (
        Var("offset", "parameter", "1", "constant part", 0.0),
        Var("amplitude", "parameter", "1", "sine amplitude", 1.0),
        Var("frequency", "parameter", "1/s", "sine frequency", 1.0, min=0.0),
        Var("y", "output", "1", "source output"),
    )

    def initialize_outputs(self) -> None:
        self._y = self.view("y")
        self._write(0.0)

    def _write(self, t: float) -> None:
        p = self.real
        self._y[0] = p[self.vr["offset"]] + p[self.vr["amplitude"]] * math.sin(
            2.0 * math.pi * p[self.vr["frequency"]] * t)

    def step(self, time: float, dt: float) -> None:
        self._write(time + dt)
