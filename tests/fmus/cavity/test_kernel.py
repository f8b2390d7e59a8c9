"""The compiled kernel (csrc/cavity.c) against the numpy reference, to stated tolerances.

STEP_RTOL, one call from the same state: the kernel does the reference's arithmetic with a
few operations in another order (one reciprocal for the drift's divisions, the volume
ahead summed as it goes) and the C library's sin, cos, sqrt and pow, which may differ from
Python's in the last bit. One call therefore differs by a few units in the last place
(measured here: at most 4e-16 relative to each quantity's scale, over every case below);
1e-10 leaves room for other compilers and C libraries (a fused multiply-add, another
libm) and still fails for any wrong term, which shows at 1e-6 or more.

RUN_RTOL, a whole run from the same start: the rounding differences of each step propagate
through the gas balance and the slices; the cavity is a stable system here, so they stay
at rounding level (measured here: the length, pressure and station radius histories of
3000 steps are identical). 1e-8 leaves room for other platforms while a wrong equation,
which changes the length by 1e-4 or more within 0.3 s, still fails.
"""

from __future__ import annotations

import numpy as np
import pytest

from fmus.cavity import compiled
from fmus.cavity.model import CavityInputs, CavityModel, CavityParams
from fmus.common import native
from fmus.common.errors import ModelInputError, ModelValidityError

from .helpers import inputs

pytestmark = pytest.mark.skipif(
    compiled.library() is None,
    reason=f"compiled cavity kernel unavailable: {native.reason(compiled.NAME)}")

STEP_RTOL = 1e-10
RUN_RTOL = 1e-8


def _pair(**params: object) -> tuple[CavityModel, CavityModel]:
    prm = CavityParams(**params)
    ref, fast = CavityModel(prm, kernels="numpy"), CavityModel(prm, kernels="compiled")
    assert (ref.kernels, fast.kernels) == ("numpy", "compiled")
    return ref, fast


def _close(a: np.ndarray, b: np.ndarray, rtol: float, what: str,
           scales: tuple[float, ...] | None = None) -> None:
    """Equal to rtol relative to the scale of each row, its largest magnitude or the one
    given (integers: exactly)."""
    if a.dtype.kind in "iub":
        np.testing.assert_array_equal(a, b, err_msg=what)
        return
    rows_a, rows_b = np.atleast_2d(a), np.atleast_2d(b)
    for i, (x, y) in enumerate(zip(rows_a, rows_b, strict=True)):
        scale = float(np.max(np.abs(x), initial=0.0)) if scales is None else scales[i]
        np.testing.assert_allclose(y, x, rtol=rtol, atol=rtol * scale + 1e-300,
                                   err_msg=f"{what} row {i}")


def _assert_close(ref: CavityModel, fast: CavityModel, rtol: float, where: str) -> None:
    a, b = ref.get_state(), fast.get_state()
    assert a.keys() == b.keys()
    for key in a:
        _close(a[key], b[key], rtol, f"{key} {where}")
    assert ref.regime == fast.regime, where
    _close(ref.geometry, fast.geometry, rtol, f"geometry {where}", _geometry_scales(ref))


def _geometry_scales(model: CavityModel) -> tuple[float, ...]:
    """The scales of the geometry rows: lengths against the cavity's largest radius,
    velocities against the speed (the axis velocity is a small difference of terms of
    that size)."""
    radius, speed = 0.5 * model.max_diameter, float(np.linalg.norm(model.packed_inputs[3:6]))
    return (radius, speed, radius, radius, speed, speed)


def _trajectory(n: int, h: float, speed: float = 70.0, depth: float = 5.0,
                mdot=lambda t: 0.04, force=lambda t: (0.0, 0.0, 0.0),
                attitude=lambda t: (0.0, 0.0, 0.0), vy: float = 0.0, t0: float = 0.0,
                **kw: object) -> list[tuple[float, CavityInputs]]:
    out = []
    for k in range(n):
        t = t0 + k * h
        out.append((h, CavityInputs(
            cavitator_position=np.array([speed * t, -depth + vy * t, 0.001 * t]),
            cavitator_velocity=np.array([speed, vy, 0.001]),
            attitude=np.array(attitude(t)), cavitator_force=np.array(force(t)),
            ventilation_mass_flow=mdot(t), **kw)))
    return out


def _step_by_step(ref: CavityModel, fast: CavityModel,
                  schedule: list[tuple[float, CavityInputs]]) -> None:
    """Each advance from the reference's state on both paths: one call's difference."""
    first = schedule[0][1]
    ref.initialize(first)
    fast.initialize(first)
    _assert_close(ref, fast, STEP_RTOL, "after initialize")
    for i, (duration, inp) in enumerate(schedule):
        fast.set_state(ref.get_state())
        for model in (ref, fast):
            model.advance(duration, inp)
            model.station_geometry_into(inp.cavitator_velocity, inp.attitude, model.geometry)
        _assert_close(ref, fast, STEP_RTOL, f"after advance {i}")


CASES = {
    "steady start, ventilation step, side force, attitude, climb": (
        {}, lambda: _trajectory(
            150, 1e-3, mdot=lambda t: 0.03 + 0.05 * (t > 0.05),
            force=lambda t: (-900.0, 40.0 * np.sin(30 * t), -25.0),
            attitude=lambda t: (0.01, 0.03 * np.sin(5 * t), -0.02), vy=-0.4)),
    "one internal step per call, speed change, side drift force": (
        {"drift_force": "side"}, lambda: [
            (1e-4, inputs(speed=70.0 - 20.0 * (k > 150), mdot=0.05, x=70.0 * k * 1e-4,
                          cavitator_force=np.array([-2000.0, 30.0, 10.0]),
                          attitude=np.array([0.0, 0.04, 0.01])))
            for k in range(300)]),
    "growth from nothing, pressure override, pinch-off": (
        {"initial_state": "empty"}, lambda: _trajectory(
            200, 5e-4, mdot=lambda t: 0.02 * (t < 0.05),
            ambient_pressure_override=2450.0 + 0.06 * 0.5 * 1000.0 * 70.0**2,
            use_pressure_override=True) + _trajectory(
            100, 5e-4, mdot=lambda t: 0.0, t0=0.1,
            ambient_pressure_override=3 * (2450.0 + 0.06 * 0.5 * 1000.0 * 70.0**2),
            use_pressure_override=True)),
    "store compaction, cavitator leakage area, zero closure": (
        {"max_slices": 900, "slice_every": 2, "leakage_area": "cavitator", "closure": "zero"},
        lambda: _trajectory(400, 1e-3, speed=40.0, depth=30.0, mdot=lambda t: 0.02)),
    "twin-vortex leakage": (
        {"dt": 1e-3}, lambda: _trajectory(200, 1e-3, speed=10.0, depth=0.0,
                                          mdot=lambda t: 0.3)),
    "blow-off when the ambient pressure drops": (
        {}, lambda: _trajectory(60, 1e-3, mdot=lambda t: 0.2) + _trajectory(
            60, 1e-3, mdot=lambda t: 0.2, t0=0.06,
            ambient_pressure_override=2450.0 + 0.02 * 0.5 * 1000.0 * 70.0**2,
            use_pressure_override=True)),
}


@pytest.mark.parametrize("case", list(CASES))
def test_each_call_matches_the_reference(case: str) -> None:
    params, schedule = CASES[case]
    ref, fast = _pair(**params)
    _step_by_step(ref, fast, schedule())
    if case == "twin-vortex leakage":
        assert ref.regime == 2
    if case.startswith("blow-off"):
        assert ref.vented_mass_total > 0.0


def test_a_whole_run_matches_the_reference() -> None:
    """An FMU-like run at the paper's 1e-4 s exchange: 0.3 s with a ventilation step, a
    wobbling side force and a pitch change; the length and pressure histories agree."""
    ref, fast = _pair(initial_state="empty")
    h = 1e-4
    histories = {}
    for model in (ref, fast):
        first = inputs(mdot=0.05)
        model.initialize(first)
        trace = []
        for k in range(3000):
            t = k * h
            model.packed_inputs[:] = (70.0 * t, -5.0, 0.0, 70.0, 0.0, 0.0,
                                      0.0, 0.03 * (t > 0.15), 0.0,
                                      -2000.0, 20.0 * np.sin(60.0 * t), 5.0,
                                      0.02 + 0.03 * (t > 0.1), np.nan)
            model.advance_packed(1)
            trace.append((model.length, model.pressure, model.geometry[0, 5]))
        histories[model.kernels] = np.array(trace)
    a, b = histories["numpy"], histories["compiled"]
    assert a[-1, 0] > 1.0  # the cavity grew and closed
    for col, what in enumerate(("length", "pressure", "radius at station 6")):
        np.testing.assert_allclose(b[:, col], a[:, col], rtol=RUN_RTOL,
                                   atol=RUN_RTOL * np.abs(a[:, col]).max(), err_msg=what)


@pytest.mark.parametrize("pose", [
    (0.0, 0.0, 0.0), (0.05, 0.04, -0.03), (0.4, -0.1, 0.2), (0.0, 1.3, 0.0)])
def test_station_geometry_matches_the_reference(pose: tuple[float, float, float]) -> None:
    ref, fast = _pair(station_s=(0.0, 0.05, 0.3, 0.31, 0.55, 0.8, 1.5, 2.5, 0.7))
    sched = _trajectory(40, 1e-3, mdot=lambda t: 0.05, force=lambda t: (-2000.0, 50.0, 20.0),
                        attitude=lambda t: (0.0, 0.02, 0.01))
    _step_by_step(ref, fast, sched)
    vel = np.array([69.0, 1.0, -0.5])
    geometry = [m.station_geometry(CavityInputs(m.cavitator_position, vel, np.array(pose)))
                for m in (ref, fast)]
    fields = ("radius", "radius_rate", "offset_y", "offset_z", "axis_velocity_y",
              "axis_velocity_z")
    for field, scale in zip(fields, _geometry_scales(ref), strict=True):
        _close(getattr(geometry[0], field), getattr(geometry[1], field), STEP_RTOL, field,
               (scale,))
    np.testing.assert_array_equal(geometry[0].inside, geometry[1].inside)


def test_held_position_is_replaced_by_the_flown_one_on_both_paths() -> None:
    ref, fast = _pair()
    for model in (ref, fast):
        model.initialize(inputs(mdot=0.012))
        model.packed_inputs[:] = (0.0, -5.0, 0.0, 70.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                                  -2000.0, 0.0, 0.0, 0.012, np.nan)
        assert not model.advance_packed(10)  # at the start it is where the cavity is
        assert model.advance_packed(10)  # then it lies behind the flown path
    _assert_close(ref, fast, STEP_RTOL, "after the held position")
    assert ref.cavitator_position[0] == pytest.approx(70.0 * 20e-4)


def test_collapse_holds_the_outputs_on_both_paths() -> None:
    ref, fast = _pair()
    for model in (ref, fast):
        model.initialize(inputs(depth=15.0, mdot=0.08))
        model.advance_packed(0)
        model.packed_inputs[12] = 0.0
        while not model.collapsed:
            outputs, geometry = model.outputs.copy(), model.geometry.copy()
            model.packed_inputs[0] = model.cavitator_position[0]
            model.advance_packed(100, hold_when_collapsed=True)
        np.testing.assert_array_equal(model.outputs, outputs)
        np.testing.assert_array_equal(model.geometry, geometry)
    _close(ref.outputs, fast.outputs, 1e-6, "outputs")


def test_store_overflow_fails_the_same_way() -> None:
    ref, fast = _pair(max_slices=200, initial_state="empty")
    sched = _trajectory(400, 1e-3, mdot=lambda t: 0.05)
    messages = []
    for model in (ref, fast):
        model.initialize(sched[0][1])
        with pytest.raises(ModelValidityError) as err:
            for duration, inp in sched:
                model.advance(duration, inp)
        messages.append(str(err.value))
        with pytest.raises(ModelInputError, match="before initialize"):
            model.advance(*sched[0])
    assert messages[0] == messages[1]
    assert "max_slices" in messages[0]


@pytest.mark.parametrize(("index", "value", "words"), [
    (1, np.nan, r"cavitator_position\[1\] = nan"),
    (3, -1.0, r"cavitator_velocity\[0\] = -1 m/s"),
    (12, -0.5, "ventilation_mass_flow = -0.5 kg/s"),
    (13, -1.0, "ambient_pressure_override = -1 Pa"),
    (13, 1000.0, "at or below the vapour pressure"),
])
def test_bad_packed_inputs_are_named_and_change_nothing(index: int, value: float,
                                                        words: str) -> None:
    for model in _pair():
        model.initialize(inputs(mdot=0.012))
        before = model.get_state()
        model.packed_inputs[index] = value
        with pytest.raises(ModelInputError, match=words):
            model.advance_packed(1)
        after = model.get_state()
        for key in before:
            np.testing.assert_array_equal(after[key], before[key])


def test_state_restored_into_the_other_path() -> None:
    ref, fast = _pair()
    sched = _trajectory(60, 1e-3, mdot=lambda t: 0.05)
    ref.initialize(sched[0][1])
    for duration, inp in sched[:30]:
        ref.advance(duration, inp)
    fast.set_state(ref.get_state())
    for duration, inp in sched[30:]:
        ref.advance(duration, inp)
        fast.advance(duration, inp)
    _assert_close(ref, fast, RUN_RTOL, "after the restored run")


def test_numpy_choice_is_honoured_and_a_bad_choice_named() -> None:
    assert CavityModel(kernels="numpy").kernels == "numpy"
    with pytest.raises(ValueError, match="kernels"):
        CavityModel(kernels="fortran")


@pytest.mark.parametrize("marker", [-1, 2])
def test_a_state_with_a_bad_marker_is_refused(marker: int) -> None:
    for model in _pair():
        model.initialize(inputs(mdot=0.012))
        state = model.get_state()
        lo, n_open, has_marker = state["slices.index"].tolist()
        n = n_open + has_marker
        state["slices.index"] = np.array([lo, n - marker, marker], dtype=np.int64)
        with pytest.raises(ModelInputError, match="cavity state does not fit"):
            model.set_state(state)


def test_the_kernel_refuses_indices_outside_the_store() -> None:
    _, fast = _pair()
    fast.initialize(inputs(mdot=0.012))
    store = fast.store
    before = store.state.copy()
    store.lo = store.cap - 1  # as if the store's bookkeeping had gone wrong
    with pytest.raises(RuntimeError, match="slice store indices out of range"):
        fast.advance(1e-4, inputs(mdot=0.012))
    assert np.array_equal(store.state, before, equal_nan=True)  # nothing was written


def test_unordered_slices_are_refused_on_both_paths() -> None:
    for model in _pair():
        model.initialize(inputs(mdot=0.012))
        store = model.store
        store.birth[1, store.lo + 5] = store.birth[1, store.lo] + 1.0  # x out of order
        with pytest.raises(ModelValidityError, match="not ordered in launch x"):
            model.station_geometry(inputs(mdot=0.012))
