"""Copies and pickles of the models run on like the original, on either code path."""

from __future__ import annotations

import copy
import math
import pickle

import numpy as np
import pytest

from fmus.cavity.model import CavityModel
from fmus.vehicle.model import VehicleModel
from fmus.vehicle.params import VehicleInputs, VehicleParams

from ..bits import assert_bits_equal
from ..cavity.helpers import follow, inputs

COPIES = {"deepcopy": copy.deepcopy, "copy": copy.copy,
          "pickle": lambda m: pickle.loads(pickle.dumps(m))}
PATHS = ["numpy", "auto"]  # auto: compiled where the kernels can be had


def _same_state(a: dict, b: dict, where: str) -> None:
    assert a.keys() == b.keys()
    for key in a:
        assert_bits_equal(a[key], b[key], f"in {key} {where}")


@pytest.mark.parametrize("kernels", PATHS)
@pytest.mark.parametrize("how", list(COPIES))
def test_a_cavity_copy_runs_on_alone(kernels: str, how: str) -> None:
    model = CavityModel(kernels=kernels)
    inp = inputs(mdot=0.05)
    model.initialize(inp)
    follow(model, inp, 2e-3)
    twin = COPIES[how](model)
    assert twin.kernels == model.kernels
    assert not np.shares_memory(twin._store.state, model._store.state)
    for model_ in (model, twin):  # the same inputs from here on
        step = inputs(mdot=0.05, x=float(inp.cavitator_position[0]))
        for _ in range(5):
            follow(model_, step, 1e-3)
    _same_state(model.get_state(), twin.get_state(), f"after a {how} ({kernels})")


def _vehicle_inputs(p: VehicleParams, t: float) -> VehicleInputs:
    st = np.asarray(p.station_s)
    k = st.size
    return VehicleInputs(
        0.01, -0.005, 0.035, 0.082 - 0.01 * (st - 0.3) + 0.001 * math.sin(40 * t),
        -0.02 * np.ones(k), 0.02 + 0.04 * (st - 0.3) + 0.002 * math.cos(30 * t),
        0.003 * np.sin(5 * st), 0.1 * np.ones(k), -0.05 * np.ones(k))


@pytest.mark.parametrize("kernels", PATHS)
@pytest.mark.parametrize("how", list(COPIES))
def test_a_vehicle_copy_runs_on_alone(kernels: str, how: str) -> None:
    model = VehicleModel(VehicleParams(), kernels=kernels)
    model.initialize(_vehicle_inputs(model.params, 0.0))
    for _ in range(3):
        model.advance(1e-3, _vehicle_inputs(model.params, model.time))
    twin = COPIES[how](model)
    assert twin.kernels == model.kernels
    for m in (model, twin):
        for _ in range(5):
            m.advance(1e-3, _vehicle_inputs(m.params, m.time))
    _same_state(model.get_state(), twin.get_state(), f"after a {how} ({kernels})")
    assert_bits_equal(model.output_vector(), twin.output_vector(), f"outputs ({how})")
