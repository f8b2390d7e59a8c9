"""The controllers' base: parameters with overrides, the declared state, the input checks."""

from __future__ import annotations

import math
from dataclasses import FrozenInstanceError, dataclass

import numpy as np
import pytest

from fmus.common.errors import ModelInputError
from fmus.controllers.adrc import AdrcPitch
from fmus.controllers.base import Controller, saturation_view, state_view
from fmus.controllers.depth_loop import DepthLoop
from fmus.controllers.tracking_differentiator import TrackingDifferentiator


@dataclass(frozen=True)
class _GainParams:
    gain: float = 2.0
    limit: float = 1.0


class _LimitedIntegrator(Controller):
    """A toy controller on the base: a limited integrator of gain * u, with a flag."""

    _name = "LimitedIntegrator"
    PARAMS = _GainParams
    FLAGS = ("stepped",)
    PARTS = {"filter": ("_filter", "v")}
    STATE = ("x", "x_unlimited")

    def _build(self) -> None:
        self._filter = TrackingDifferentiator(a=5.0)

    def reset(self) -> None:
        self._filter.reset()
        self._stepped = False
        self._x = 0.0
        self._x_unlimited = 0.0

    def step(self, dt: float, *, u: float) -> float:
        dt, u = self._checked(dt, u=u)
        v1, _ = self._filter.step(dt, u)
        self._x_unlimited = self._x + self.params.gain * v1 * dt
        self._x = min(max(self._x_unlimited, -self.params.limit), self.params.limit)
        self._stepped = True
        return self._x

    x = state_view("x", "the limited state")
    saturated = saturation_view("x", "x_unlimited")


def test_parameters_default_overridden_and_frozen() -> None:
    assert _LimitedIntegrator().params == _GainParams()
    ctrl = _LimitedIntegrator(_GainParams(gain=3.0), limit=0.5)
    assert ctrl.params == _GainParams(gain=3.0, limit=0.5)
    with pytest.raises(FrozenInstanceError):
        ctrl.params.gain = 1.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        _LimitedIntegrator(bogus=1.0)


def test_declared_state_round_trips_with_its_types() -> None:
    ctrl = _LimitedIntegrator()
    assert ctrl.state_shapes() == {"stepped": (), "filter": (2,), "x": (), "x_unlimited": ()}
    for _ in range(400):
        ctrl.step(1e-2, u=1.0)
    assert ctrl.x == 1.0 and ctrl.saturated
    state = ctrl.get_state()
    assert state["stepped"].dtype == bool and state["filter"].shape == (2,)
    reference = [ctrl.step(1e-2, u=-1.0) for _ in range(30)]
    fresh = _LimitedIntegrator()
    fresh.set_state(state)
    assert fresh.get_state().keys() == state.keys()
    assert all(np.array_equal(fresh.get_state()[k], v) for k, v in state.items())
    assert [fresh.step(1e-2, u=-1.0) for _ in range(30)] == reference


def test_a_state_that_does_not_fit_changes_nothing() -> None:
    ctrl = _LimitedIntegrator()
    ctrl.step(1e-2, u=1.0)
    before = ctrl.get_state()
    for bad in ({**before, "filter": np.zeros(3)}, {**before, "extra": np.array(0.0)},
                {k: v for k, v in before.items() if k != "x"}):
        with pytest.raises(ValueError, match="LimitedIntegrator"):
            ctrl.set_state(bad)
        assert all(np.array_equal(ctrl.get_state()[k], v) for k, v in before.items())


def test_views_are_read_only() -> None:
    ctrl = _LimitedIntegrator()
    with pytest.raises(AttributeError):
        ctrl.x = 3.0  # type: ignore[misc]


@pytest.mark.parametrize(("dt", "u", "named"), [
    (0.0, 1.0, "dt"), (math.nan, 1.0, "dt"), (1e-3, math.inf, "input u = inf"),
])
def test_inputs_are_checked_by_name(dt: float, u: float, named: str) -> None:
    with pytest.raises(ModelInputError, match=f"LimitedIntegrator: .*{named}"):
        _LimitedIntegrator().step(dt, u=u)


def test_the_first_bad_input_is_named() -> None:
    with pytest.raises(ModelInputError, match="input depth = nan"):
        DepthLoop().step(1e-3, depth_ref=1.0, depth=math.nan, depth_rate=math.inf)


def test_observer_delay_sizes_the_command_history() -> None:
    ctrl = AdrcPitch(observer_input_delay=2)
    assert ctrl.state_shapes()["commands"] == (3,)
    with pytest.raises(ValueError, match="commands"):
        ctrl.set_state({**ctrl.get_state(), "commands": np.zeros(1)})
