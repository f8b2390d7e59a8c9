"""The compiled slice loop (csrc/slices.c) against the numpy reference: equal bit for bit.

Each case runs two CavityModels, one per code path, through the same inputs and compares
every state array and scalar after every advance bit for bit (no tolerance)."""

from __future__ import annotations

import numpy as np
import pytest

from fmus.cavity import compiled
from fmus.cavity.model import CavityInputs, CavityModel, CavityParams
from fmus.common import native
from fmus.common.errors import ModelInputError, ModelValidityError

from ..bits import assert_bits_equal
from .helpers import inputs

pytestmark = pytest.mark.skipif(
    compiled.library() is None,
    reason=f"compiled cavity kernels unavailable: {native.reason(compiled.NAME)}")


def _pair(**params: object) -> tuple[CavityModel, CavityModel]:
    prm = CavityParams(**params)
    ref, fast = CavityModel(prm, kernels="numpy"), CavityModel(prm, kernels="compiled")
    assert (ref.kernels, fast.kernels) == ("numpy", "compiled")
    return ref, fast


def _assert_same(ref: CavityModel, fast: CavityModel, where: str) -> None:
    a, b = ref.get_state(), fast.get_state()
    assert a.keys() == b.keys()
    for key in a:
        assert_bits_equal(a[key], b[key], f"in {key} {where}")
    assert ref.regime == fast.regime, where


def _run_both(ref: CavityModel, fast: CavityModel, schedule: list[tuple[float, CavityInputs]],
              first: CavityInputs) -> None:
    ref.initialize(first)
    fast.initialize(first)
    _assert_same(ref, fast, "after initialize")
    for i, (duration, inp) in enumerate(schedule):
        ref.advance(duration, inp)
        fast.advance(duration, inp)
        _assert_same(ref, fast, f"after advance {i}")


def _trajectory(n: int, h: float, speed: float = 70.0, depth: float = 5.0,
                mdot=lambda t: 0.04, force=lambda t: (0.0, 0.0, 0.0),
                attitude=lambda t: (0.0, 0.0, 0.0), vy: float = 0.0,
                **kw: object) -> list[tuple[float, CavityInputs]]:
    out = []
    for k in range(n):
        t = k * h
        out.append((h, CavityInputs(
            cavitator_position=np.array([speed * t, -depth + vy * t, 0.001 * t]),
            cavitator_velocity=np.array([speed, vy, 0.001]),
            attitude=np.array(attitude(t)), cavitator_force=np.array(force(t)),
            ventilation_mass_flow=mdot(t), **kw)))
    return out


def test_steady_start_and_ventilated_run_with_side_force_and_attitude() -> None:
    ref, fast = _pair()
    sched = _trajectory(
        300, 1e-3, mdot=lambda t: 0.03 + 0.05 * (t > 0.1),
        force=lambda t: (-900.0, 40.0 * np.sin(30 * t), -25.0),
        attitude=lambda t: (0.01, 0.03 * np.sin(5 * t), -0.02), vy=-0.4)
    _run_both(ref, fast, sched, sched[0][1])


def test_one_internal_step_per_call_and_speed_changes() -> None:
    ref, fast = _pair()
    sched = []
    for k in range(400):
        t = k * 1e-4
        v = 70.0 - 20.0 * (k > 200)
        sched.append((1e-4, inputs(speed=v, mdot=0.05, x=70.0 * t)))
    _run_both(ref, fast, sched, sched[0][1])


def test_growth_from_nothing_with_pressure_override_and_pinch_off() -> None:
    ref, fast = _pair(initial_state="empty")
    p = 2450.0 + 0.06 * 0.5 * 1000.0 * 70.0**2
    sched = _trajectory(
        250, 5e-4, mdot=lambda t: 0.02 * (t < 0.05),
        ambient_pressure_override=p, use_pressure_override=True)
    # an ambient pressure jump makes the cavity shrink and shed its tail
    sched += _trajectory(150, 5e-4, mdot=lambda t: 0.0,
                         ambient_pressure_override=3 * p, use_pressure_override=True)
    _run_both(ref, fast, sched, sched[0][1])


def test_compaction_of_the_store_and_cavitator_leakage_area() -> None:
    # a small store compacts twice in this run
    ref, fast = _pair(max_slices=900, slice_every=2, leakage_area="cavitator")
    sched = _trajectory(600, 1e-3, speed=40.0, depth=30.0, mdot=lambda t: 0.02)
    _run_both(ref, fast, sched, sched[0][1])


def test_twin_vortex_leakage() -> None:
    # at 10 m/s near the surface the cavity leaks by the twin-vortex law (test_gas_balance)
    ref, fast = _pair(dt=1e-3)
    sched = _trajectory(300, 1e-3, speed=10.0, depth=0.0, mdot=lambda t: 0.3)
    _run_both(ref, fast, sched, sched[0][1])
    assert ref.regime == 2


def test_blow_off_when_the_ambient_pressure_drops() -> None:
    ref, fast = _pair()
    sched = _trajectory(100, 1e-3, mdot=lambda t: 0.2)
    p_low = 2450.0 + 0.02 * 0.5 * 1000.0 * 70.0**2
    sched += _trajectory(100, 1e-3, mdot=lambda t: 0.2, ambient_pressure_override=p_low,
                         use_pressure_override=True)
    _run_both(ref, fast, sched, sched[0][1])
    assert ref.vented_mass_total > 0.0


def test_store_overflow_fails_the_same_way() -> None:
    ref, fast = _pair(max_slices=200, initial_state="empty")
    sched = _trajectory(400, 1e-3, mdot=lambda t: 0.05)
    ref.initialize(sched[0][1])
    fast.initialize(sched[0][1])
    messages = []
    for model in (ref, fast):
        with pytest.raises(ModelValidityError) as err:
            for duration, inp in sched:
                model.advance(duration, inp)
        messages.append(str(err.value))
    assert messages[0] == messages[1]
    assert "max_slices" in messages[0]


def test_state_restored_into_the_other_path() -> None:
    ref, fast = _pair()
    sched = _trajectory(120, 1e-3, mdot=lambda t: 0.05)
    _run_both(ref, fast, sched[:60], sched[0][1])
    fast.set_state(ref.get_state())
    for duration, inp in sched[60:]:
        ref.advance(duration, inp)
        fast.advance(duration, inp)
    _assert_same(ref, fast, "after the restored run")


def test_numpy_choice_is_honoured_and_a_bad_choice_named() -> None:
    assert CavityModel(kernels="numpy").kernels == "numpy"
    with pytest.raises(ValueError, match="kernels"):
        CavityModel(kernels="fortran")


@pytest.mark.parametrize("marker", [-1, 2])
def test_a_state_with_a_bad_marker_is_refused_on_both_paths(marker: int) -> None:
    # n = n_open + marker must be the stored slices: a marker of -1 with one slice more
    # would once have sent the compiled loop past the end of the store
    ref, fast = _pair()
    sched = _trajectory(20, 1e-3, mdot=lambda t: 0.05)
    _run_both(ref, fast, sched, sched[0][1])
    for model in (ref, fast):
        state = model.get_state()
        lo, n_open, has_marker = state["slices.index"].tolist()
        n = n_open + has_marker
        state["slices.index"] = np.array([lo, n - marker, marker], dtype=np.int64)
        with pytest.raises(ModelInputError, match="cavity state does not fit"):
            model.set_state(state)
    for duration, inp in sched[:3]:  # both still run, on their old state
        ref.advance(duration, inp)
        fast.advance(duration, inp)
    _assert_same(ref, fast, "after the refused states")


def test_the_compiled_loop_refuses_indices_outside_the_store() -> None:
    _, fast = _pair()
    sched = _trajectory(5, 1e-3, mdot=lambda t: 0.05)
    fast.initialize(sched[0][1])
    store = fast._store
    before = store.state.copy()
    store.lo = store.cap - 1  # as if the store's bookkeeping had gone wrong
    with pytest.raises(RuntimeError, match="slice store indices out of range"):
        fast.advance(*sched[1])
    assert np.array_equal(store.state, before, equal_nan=True)  # nothing was written


def test_the_kernels_are_refused_where_numpy_maximum_breaks_ties_otherwise(
        monkeypatch: pytest.MonkeyPatch) -> None:
    assert compiled.numpy_maximum_rule_holds()  # here, slices.c's np_maximum is numpy's
    monkeypatch.setattr(compiled, "numpy_maximum_rule_holds", lambda: False)
    assert CavityModel().kernels == "numpy"
    assert "np.maximum" in native.reason(compiled.NAME)
    with pytest.raises(native.KernelUnavailable, match="np.maximum"):
        CavityModel(kernels="compiled")
