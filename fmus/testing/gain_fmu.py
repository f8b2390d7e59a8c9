"""Test FMU: y = k u, updated at each step from the input held over it."""

from __future__ import annotations

from ..common.fmu_base import SupercavSlave
from ..common.variables import Var


class TestGain(SupercavSlave):
    MODEL_NAME = "TestGain"
    DESCRIPTION = "Static gain, for master tests"
    VARIABLES = (
        Var("k", "parameter", "1", "gain", 2.0),
        Var("u", "input", "1", "input", 0.0, min=-1e6, max=1e6),
        Var("y", "output", "1", "k times the input"),
    )

    def initialize_outputs(self) -> None:
        self.step(0.0, 0.0)

    def step(self, time: float, dt: float) -> None:
        r, vr = self.real, self.vr
        r[vr["y"]] = r[vr["k"]] * r[vr["u"]]
