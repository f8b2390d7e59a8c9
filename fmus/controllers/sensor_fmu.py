"""Sensor FMU: delay, white noise, bias and quantisation on four real signals, role `sensor`.

Its channels are in m, m/s, rad and rad/s (`roles.SENSOR_UNITS`): put between the vehicle
and its controllers (depth, depth rate, pitch angle, pitch rate) it makes their
measurements imperfect in any FMI tool; with its default parameters it passes the signals
through unchanged. The law is `fmus.controllers.sensor.Sensor`: the inputs are sampled at
the start of each communication step and the measured values held over the step, so a
sensor placed first in a Gauss-Seidel order (before the controllers that read it) adds no
lag of its own.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..common.errors import ModelInputError
from ..common.fmu_base import SupercavSlave
from ..common.variables import Var
from .roles import SENSOR_CHANNELS, SENSOR_INPUTS, SENSOR_OUTPUTS, SENSOR_UNITS
from .sensor import Sensor as SensorLaw
from .sensor import SensorParams


def _per_channel(name: str, unit_of: Any, description: str, **kw: Any) -> tuple[Var, ...]:
    """One parameter per channel, `name[k]`, in that channel's unit (`unit_of(unit)`)."""
    return tuple(Var(f"{name}[{k}]", "parameter", unit_of(unit), description, 0.0, **kw)
                 for k, unit in enumerate(SENSOR_UNITS, start=1))


class Sensor(SupercavSlave):
    MODEL_NAME = "Sensor"
    DESCRIPTION = (f"Measurement imperfections on {SENSOR_CHANNELS} real signals (in "
                   f"{', '.join(SENSOR_UNITS)}): per channel a delay, seeded Gaussian white "
                   "noise, a bias and quantisation")
    VARIABLES = (
        *SENSOR_INPUTS,
        *SENSOR_OUTPUTS,
        *_per_channel("delay", lambda _u: "s", "measurement delay (whole sampling periods: "
                      "the newest sample at or before t - delay)", min=0.0, max=10.0),
        *_per_channel("noise_std", str, "standard deviation of the white noise", min=0.0),
        *_per_channel("bias", str, "constant offset added to the measurement"),
        *_per_channel("quantum", str, "resolution: the output is rounded to a multiple of "
                      "it (0: none)", min=0.0),
        Var("seed", "parameter", "1", "seed of the noise (the same seed, the same noise)", 0,
            min=0, max=2**31 - 1),
    )

    def check_parameters(self) -> None:
        try:
            self._params().check()
        except ValueError as err:
            raise ModelInputError(str(err)) from None

    def _params(self) -> SensorParams:
        return SensorParams(
            channels=SENSOR_CHANNELS,
            delay=self._channels("delay"), noise_std=self._channels("noise_std"),
            bias=self._channels("bias"), quantum=self._channels("quantum"),
            seed=int(self.value("seed")))

    def _channels(self, name: str) -> tuple[float, ...]:
        return tuple(float(self.value(f"{name}[{k}]")) for k in range(1, SENSOR_CHANNELS + 1))

    def create_model(self) -> Any:
        self._u = np.array([self.vr[f"u[{k}]"] for k in range(1, SENSOR_CHANNELS + 1)])
        self._y = np.array([self.vr[f"y[{k}]"] for k in range(1, SENSOR_CHANNELS + 1)])
        law = SensorLaw(self._params())
        # the initial outputs follow the initial inputs (a master reads them in
        # initialisation mode, after setting the inputs)
        law.reset(self.real[self._u])
        return law

    def initialize_outputs(self) -> None:
        self.real[self._y] = self.model.output()

    def internal_step(self) -> float | None:
        return None

    def step(self, time: float, dt: float) -> None:
        self.real[self._y] = self.model.sample(time, np.array(self.real[self._u]))
