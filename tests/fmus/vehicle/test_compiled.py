"""The compiled RK4 (csrc/rk4.c) against the Python kernel: equal bit for bit.

Two VehicleModels, one per code path, get the same station inputs (a cavity wall that
the afterbody touches on and off, so that the planing forms come and go) and are compared
after every advance: state, every output, with np.array_equal (no tolerance)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmus.common import blas, native
from fmus.common.errors import ModelValidityError
from fmus.vehicle.model import KERNEL_NAME, KERNEL_SOURCES, VehicleModel
from fmus.vehicle.params import VehicleInputs, VehicleParams

from ..bits import assert_bits_equal

pytestmark = pytest.mark.skipif(
    native.library(KERNEL_NAME, KERNEL_SOURCES) is None or blas.numpy_gemv() is None,
    reason=f"compiled vehicle kernel unavailable: {native.reason(KERNEL_NAME)}")


def _pair(**params: object) -> tuple[VehicleModel, VehicleModel]:
    prm = VehicleParams(**params)
    ref, fast = VehicleModel(prm, kernels="numpy"), VehicleModel(prm, kernels="compiled")
    assert (ref.kernels, fast.kernels) == ("numpy", "compiled")
    return ref, fast


def _inputs(model: VehicleModel, t: float, touch: float = 0.008,
            delta_h: float = 0.0) -> VehicleInputs:
    """A cavity 6 mm wider than the body whose centre line swings across the tail: the
    aft sections are wetted part of the time, from one side and then the other."""
    s = model.station_s
    k = s.size
    aft = np.clip((s - s[0]) / (s[-1] - s[0]), 0.0, 1.0) ** 2
    swing = math.sin(40.0 * t)
    radius = model.body_radius + 0.006 + 0.001 * math.cos(25.0 * t)
    return VehicleInputs(
        delta_h, 0.3 * delta_h, 0.03, radius,
        np.full(k, -0.02 * math.sin(25.0 * t)),
        touch * swing * aft, 0.3 * touch * math.cos(40.0 * t) * aft,
        0.4 * math.cos(40.0 * t) * aft, -0.1 * swing * aft)


def _assert_same(ref: VehicleModel, fast: VehicleModel, where: str) -> None:
    a, b = ref.get_state(), fast.get_state()
    for key in a:
        assert_bits_equal(a[key], b[key], f"in state {key} {where}")
    assert_bits_equal(ref.output_vector(), fast.output_vector(), f"in the outputs {where}")
    oa, ob = ref.outputs(), fast.outputs()
    for key in oa:
        assert_bits_equal(oa[key], ob[key], f"in {key} {where}")


def _run(ref: VehicleModel, fast: VehicleModel, n: int, h: float, **kw: object) -> int:
    ref.initialize(_inputs(ref, 0.0, **kw))
    fast.initialize(_inputs(fast, 0.0, **kw))
    wet = 0
    for i in range(n):
        t = i * h
        dh = 0.02 * math.sin(7.0 * t)
        ref.advance(h, _inputs(ref, t, delta_h=dh, **kw))
        fast.advance(h, _inputs(fast, t, delta_h=dh, **kw))
        _assert_same(ref, fast, f"after advance {i}")
        wet += ref.section_state()[1] > 0
    return wet


@pytest.mark.parametrize("h", [1e-4, 1e-3])
def test_paryshev_water_plane_default(h: float) -> None:
    ref, fast = _pair()
    wet = _run(ref, fast, 150 if h > 1e-4 else 600, h)
    assert wet > 20  # the planing form really was in the loop


@pytest.mark.parametrize("params", [
    {"planing_frame": "station"},
    {"planing_law": "logvinovich"},
    {"thrust_mode": "input"},
    {"body_profile_s": (0.0, 0.3, 1.0), "body_profile_r": (0.004, 0.012, 0.016)},
])
def test_other_laws_frames_thrust_and_a_sloping_body(params: dict) -> None:
    ref, fast = _pair(**params)
    assert _run(ref, fast, 100, 1e-3) > 10


def test_dry_flight() -> None:
    ref, fast = _pair()
    assert _run(ref, fast, 100, 1e-3, touch=0.0) == 0


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # the point
def test_a_run_that_goes_unstable_fails_alike() -> None:
    # past 0.2 s these inputs (a wall swinging at 6 Hz whatever the body does) throw the
    # vehicle about until the integration overflows
    ref, fast = _pair()
    for model in (ref, fast):
        model.initialize(_inputs(model, 0.0))
    failures = []
    for i in range(400):
        t, dh = i * 1e-3, 0.02 * math.sin(7.0 * i * 1e-3)
        outcome = []
        for model in (ref, fast):
            try:
                model.advance(1e-3, _inputs(model, t, delta_h=dh))
            except ModelValidityError as err:
                outcome.append(str(err))
        _assert_same(ref, fast, f"after advance {i}")
        if outcome:
            failures = outcome
            break
    assert len(failures) == 2 and failures[0] == failures[1]
    # (0.2694 s with the sections law, planing_integration="sections")
    assert "blew up at t = 0.2121 s" in failures[0]


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # the point
def test_blow_up_is_reported_alike() -> None:
    ref, fast = _pair()
    messages = []
    for model in (ref, fast):
        model.initialize(_inputs(model, 0.0))
        state = model.get_state()
        state["y"][3] = 1e300  # an absurd speed overflows within the step
        model.set_state(state)
        with pytest.raises(ModelValidityError) as err:
            model.advance(1e-3, _inputs(model, 0.0))
        messages.append(str(err.value))
    assert messages[0] == messages[1]
    _assert_same(ref, fast, "after the blow-up")


def test_without_numpy_blas_the_environment_can_refuse(monkeypatch: pytest.MonkeyPatch) -> None:
    import fmus.vehicle.model as vm

    monkeypatch.setattr(vm.blas, "numpy_blas", lambda: None)
    assert VehicleModel(VehicleParams()).kernels == "numpy"  # auto: the Python kernel
    assert "numpy's BLAS" in native.reason(KERNEL_NAME)
    monkeypatch.setenv(native.MODE_ENV, "compiled")
    with pytest.raises(native.KernelUnavailable, match="numpy's BLAS"):
        VehicleModel(VehicleParams())
