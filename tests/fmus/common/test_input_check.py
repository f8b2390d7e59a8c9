"""The per-step input check of SupercavSlave: its fast paths decide exactly as the full
check (finite and within the declared range), on the Vehicle's station block (a run of
inputs with equal bounds) and the Cavity's scattered inputs."""

from __future__ import annotations

import math

import pytest

from fmus.cavity.cavity_fmu import Cavity
from fmus.common.errors import ModelInputError
from fmus.vehicle.vehicle_fmu import Vehicle


def _station_radius(slave: Vehicle) -> int:
    return slave.vr["station[3].radius"]


@pytest.mark.parametrize("value", [1e4, -1e4, 9999.99, 0.0])
def test_station_value_within_range_passes(value: float) -> None:
    slave = Vehicle(instance_name="v")
    slave.real[_station_radius(slave)] = value
    slave._check_inputs()  # no error


def test_many_large_station_values_within_range_pass() -> None:
    # their sum of squares is far above the bound's square: the exact test decides
    slave = Vehicle(instance_name="v")
    block = slave.view("station[{}].radius")
    block[:] = 9000.0
    slave._check_inputs()


@pytest.mark.parametrize("value", [1e4 * (1 + 1e-15), 1e4 + 1e-9, -1e4 - 1e-9, 2e4, 1e200,
                                   math.inf, -math.inf, math.nan])
def test_station_value_out_of_range_is_named(value: float) -> None:
    slave = Vehicle(instance_name="v")
    slave._check_inputs()  # the plan is made with the valid starts
    slave.real[_station_radius(slave)] = value
    with pytest.raises(ModelInputError, match=r"input station\[3\]\.radius = .* is outside "
                                              r"its valid range \[-10000, 10000\]"):
        slave._check_inputs()


@pytest.mark.parametrize("value", [0.0, 1e-4, math.nan, math.inf])
def test_scattered_input_out_of_range_is_named(value: float) -> None:
    slave = Cavity(instance_name="c")
    slave._check_inputs()
    slave.real[slave.vr["cavitator.velocity.x"]] = value
    with pytest.raises(ModelInputError, match=r"input cavitator\.velocity\.x = "):
        slave._check_inputs()
    slave.real[slave.vr["cavitator.velocity.x"]] = 70.0
    slave._check_inputs()
