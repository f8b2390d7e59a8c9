"""get_state / set_state capture all internal state: continuing is bit-identical."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from fmus.common.errors import ModelInputError
from fmus.controllers.adrc import AdrcPitch
from fmus.controllers.depth_loop import DepthLoop
from fmus.controllers.eso import ExtendedStateObserver
from fmus.controllers.pid import PidPitch
from fmus.controllers.speed import SpeedHold
from fmus.controllers.tracking_differentiator import TrackingDifferentiator
from fmus.controllers.ventilation import ConstantVentilation, PiVentilation

DTS = (1e-4, 1e-3, 2e-3, 5e-3)


def _pitch_inputs(rng: np.random.Generator) -> dict[str, float]:
    return {"theta_ref": rng.uniform(-0.5, 0.5), "theta": rng.uniform(-0.3, 0.3),
            "omega_z": rng.uniform(-3.0, 3.0)}


def _depth_inputs(rng: np.random.Generator) -> dict[str, float]:
    return {"depth_ref": rng.uniform(0.0, 60.0), "depth": rng.uniform(0.0, 20.0),
            "depth_rate": rng.uniform(-5.0, 5.0)}


def _vent_inputs(rng: np.random.Generator) -> dict[str, float]:
    return {"depth": rng.uniform(0.0, 20.0), "speed": rng.uniform(55.0, 85.0),
            "cavity_length": rng.uniform(0.5, 3.0), "cavity_length_ref": 1.8}


def _speed_inputs(rng: np.random.Generator) -> dict[str, float]:
    return {"speed": rng.uniform(60.0, 80.0), "speed_command": 70.0,
            "sigma": rng.uniform(0.02, 0.05), "theta": rng.uniform(-0.1, 0.1)}


# Inputs are wild on purpose, so that limits, clamping and back-calculation all engage.
CASES: dict[str, tuple[Callable[[], object], Callable]] = {
    "adrc": (AdrcPitch, _pitch_inputs),
    "adrc_delay": (lambda: AdrcPitch(observer_input_delay=2, max_rate=5.0), _pitch_inputs),
    "pid": (PidPitch, _pitch_inputs),
    "pid_backcalc": (lambda: PidPitch(anti_windup="back_calculation", kd=0.01), _pitch_inputs),
    "depth": (DepthLoop, _depth_inputs),
    "depth_backcalc": (lambda: DepthLoop(anti_windup="back_calculation"), _depth_inputs),
    "vent_pi": (PiVentilation, _vent_inputs),
    "vent_pi_ff": (lambda: PiVentilation(feedforward=True, anti_windup="back_calculation",
                                         max_flow=0.05), _vent_inputs),
    "vent_const": (ConstantVentilation, _vent_inputs),
    "speed": (SpeedHold, _speed_inputs),
    "speed_backcalc": (lambda: SpeedHold(anti_windup="back_calculation", max_thrust=2100.0),
                       _speed_inputs),
}


def _drive(ctrl, inputs: list[tuple[float, dict[str, float]]]) -> list[tuple]:
    trace = []
    for dt, kw in inputs:
        out = ctrl.step(dt, **kw)
        trace.append((out, tuple(ctrl.signals().values())))
    return trace


@pytest.mark.parametrize("case", sorted(CASES))
def test_restored_state_continues_bit_identically(case: str) -> None:
    factory, make_inputs = CASES[case]
    rng = np.random.default_rng(7)
    inputs = [(float(rng.choice(DTS)), make_inputs(rng)) for _ in range(600)]
    ctrl = factory()
    _drive(ctrl, inputs[:300])
    snapshot = ctrl.get_state()
    signals = ctrl.signals()
    reference = _drive(ctrl, inputs[300:])

    fresh = factory()
    fresh.set_state(snapshot)
    # The published outputs too, before any step (an FMU restores them with the state).
    assert fresh.signals() == signals
    assert _drive(fresh, inputs[300:]) == reference
    # Also back into the instance that has moved on.
    ctrl.set_state(snapshot)
    assert _drive(ctrl, inputs[300:]) == reference


@pytest.mark.parametrize("case", sorted(CASES))
def test_state_is_a_copy(case: str) -> None:
    factory, make_inputs = CASES[case]
    rng = np.random.default_rng(3)
    ctrl = factory()
    for _ in range(20):
        ctrl.step(1e-3, **make_inputs(rng))
    state = ctrl.get_state()
    before = {k: v.copy() for k, v in state.items()}
    for v in state.values():
        assert isinstance(v, np.ndarray)
        if v.dtype.kind == "f" and v.size:
            v[...] = 123.0
    assert all(np.array_equal(ctrl.get_state()[k], before[k]) for k in before)


@pytest.mark.parametrize("case", ["adrc", "pid", "depth", "vent_pi", "speed"])
def test_wrong_state_is_rejected(case: str) -> None:
    ctrl = CASES[case][0]()
    state = ctrl.get_state()
    with pytest.raises(ValueError, match="keys"):
        ctrl.set_state({**state, "bogus": np.array(0.0)})
    key = next(iter(state))
    with pytest.raises(ValueError, match="shape"):
        ctrl.set_state({**state, key: np.zeros(7)})


def test_building_blocks_round_trip() -> None:
    for block, step in ((TrackingDifferentiator(a=3.0), lambda b, k: b.step(1e-3, math.sin(k))),
                        (ExtendedStateObserver(), lambda b, k: b.step(1e-3, math.sin(k), 0.01))):
        for k in range(50):
            step(block, k)
        snap = block.get_state()
        ref = [step(block, k) for k in range(50, 80)]
        block.reset()
        block.set_state(snap)
        assert [step(block, k) for k in range(50, 80)] == ref


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("dt", [0.0, -1e-3, math.nan, math.inf])
def test_bad_step_size_raises(case: str, dt: float) -> None:
    factory, make_inputs = CASES[case]
    with pytest.raises(ModelInputError, match="dt"):
        factory().step(dt, **make_inputs(np.random.default_rng(0)))
