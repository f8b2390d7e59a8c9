"""CavityModel API: input checks, state save/restore, failure modes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmus.cavity.model import (
    CavityInputs,
    CavityModel,
    CavityParams,
    StationGeometry,
    steady_ventilation_for_length,
)
from fmus.common.errors import ModelInputError, ModelValidityError

from .helpers import follow, inputs


def _model(**kw: object) -> tuple[CavityModel, CavityInputs]:
    mdot = steady_ventilation_for_length(1.8, 5.0, 70.0)
    model = CavityModel(CavityParams(**kw))
    inp = inputs(depth=5.0, mdot=mdot)
    model.initialize(inp)
    return model, inp


def test_outputs_after_initialize() -> None:
    model, inp = _model()
    assert model.time == 0.0
    assert model.length == pytest.approx(1.8, rel=1e-4)
    assert model.max_diameter == pytest.approx(0.1739, abs=1e-4)
    assert model.pressure == pytest.approx(model.gas_pressure + 2450.0)
    assert model.gas_mass == pytest.approx(model.gas_pressure * model.volume / (287.05 * 293.0))
    assert model.sigma_v == pytest.approx(0.06024, abs=1e-5)
    assert model.regime == 1
    assert model.n_slices == pytest.approx(1.8 / 0.007, abs=2)
    assert model.injected_mass_total == model.leaked_mass_total == 0.0
    assert not model.collapsed
    assert isinstance(model.station_geometry(inp), StationGeometry)


def test_time_counts_internal_steps() -> None:
    model, inp = _model()
    for _ in range(7):
        model.advance(3e-4, inp)
    assert model.time == pytest.approx(21e-4, rel=1e-12)
    model.advance(0.1, inp)
    assert model.time == pytest.approx(0.1021, rel=1e-12)


def test_state_restore_reproduces_the_trajectory_bit_for_bit() -> None:
    model, inp = _model(initial_state="empty")
    follow(model, inp, 0.3)
    saved = model.get_state()
    manoeuvre = [
        (np.array([72.0, -1.5, 0.3]), np.array([0.01, 0.03, -0.01]),
         np.array([-2100.0, 80.0, -20.0]), 0.02),
        (np.array([71.0, 0.5, 0.0]), np.array([0.0, -0.01, 0.0]),
         np.array([-2000.0, -40.0, 5.0]), 0.0),
    ]

    def fly(m: CavityModel) -> list[tuple[float, ...]]:
        trace = []
        pos = inp.cavitator_position.copy()
        for vel, att, force, mdot in manoeuvre * 3:
            step = CavityInputs(pos.copy(), vel, att, force, mdot)
            m.advance(0.05, step)
            pos = pos + vel * 0.05
            g = m.station_geometry(CavityInputs(pos.copy(), vel, att, force, mdot))
            trace.append((m.length, m.pressure, m.gas_mass, m.volume, m.leaked_mass_total,
                          float(g.radius.sum()), float(g.offset_y.sum()),
                          float(g.axis_velocity_z.sum()), float(g.radius_rate.sum())))
        return trace

    first = fly(model)
    end_state = model.get_state()
    model.set_state(saved)
    assert fly(model) == first
    other = CavityModel(CavityParams(initial_state="empty"))
    other.set_state(saved)
    assert fly(other) == first
    final = other.get_state()
    assert final.keys() == end_state.keys()
    for key in final:
        np.testing.assert_array_equal(final[key], end_state[key])


def test_get_state_returns_copies() -> None:
    model, inp = _model()
    state = model.get_state()
    for value in state.values():
        value[...] = 0
    assert model.length == pytest.approx(1.8, rel=1e-4)
    follow(model, inp, 0.01)
    assert model.length == pytest.approx(1.8, rel=1e-3)


@pytest.mark.parametrize(
    "field,value,pattern",
    [
        ("cavitator_position", np.array([0.0, np.nan, 0.0]), r"cavitator_position\[1\] = nan"),
        ("cavitator_velocity", np.array([np.inf, 0.0, 0.0]), r"cavitator_velocity\[0\] = inf"),
        ("cavitator_velocity", np.array([0.0, 1.0, 0.0]), r"cavitator_velocity\[0\] = 0 m/s.*> 0"),
        ("cavitator_velocity", np.array([-5.0, 0.0, 0.0]), r"cavitator_velocity\[0\] = -5 m/s"),
        ("attitude", np.array([0.0, 0.0, np.nan]), r"attitude\[2\] = nan"),
        ("cavitator_force", np.array([1.0, 2.0]), r"cavitator_force has 2 components"),
        ("ventilation_mass_flow", -0.001, r"ventilation_mass_flow = -0.001 kg/s.*>= 0"),
        ("ventilation_mass_flow", float("nan"), r"ventilation_mass_flow = nan"),
    ],
)
def test_bad_inputs_are_named(field: str, value: object, pattern: str) -> None:
    model, inp = _model()
    setattr(inp, field, value)
    with pytest.raises(ModelInputError, match=pattern):
        model.advance(1e-4, inp)
    with pytest.raises(ModelInputError, match=pattern):
        CavityModel().initialize(inp)


def test_ambient_pressure_at_or_below_vapour_pressure_is_rejected() -> None:
    model, inp = _model()
    inp.use_pressure_override = True
    inp.ambient_pressure_override = 2000.0
    with pytest.raises(ModelInputError, match=r"ambient_pressure_override = 2000 Pa.*vapour"):
        model.advance(1e-4, inp)
    inp.ambient_pressure_override = -5.0
    with pytest.raises(ModelInputError, match=r"ambient_pressure_override = -5 Pa"):
        model.advance(1e-4, inp)
    inp.use_pressure_override = False
    inp.cavitator_position = np.array([0.0, 10.5, 0.0])  # far above the surface
    with pytest.raises(ModelInputError, match=r"depth -10.5 m = -2005 Pa.*vapour"):
        model.advance(1e-4, inp)


@pytest.mark.parametrize("duration", [0.0, -1e-4, 1.5e-4, 1e-4 * (1 + 1e-6), float("nan"), "x"])
def test_duration_must_be_a_positive_multiple_of_dt(duration: object) -> None:
    model, inp = _model()
    with pytest.raises(ModelInputError, match=r"duration = .*(dt = 0.0001|not a number)"):
        model.advance(duration, inp)  # type: ignore[arg-type]


def test_duration_tolerance_accepts_rounding() -> None:
    model, inp = _model()
    model.advance(0.1 + 1e-13, inp)
    model.advance(3 * 0.1e-3, inp)
    assert model.time == pytest.approx(0.1003)


def test_advance_before_initialize_and_bad_params() -> None:
    with pytest.raises(ModelInputError, match="initialize"):
        CavityModel().advance(1e-4, inputs())
    with pytest.raises(ModelInputError, match=r"leakage_area = 'mid'"):
        CavityParams(leakage_area="mid")
    with pytest.raises(ModelInputError, match=r"dt = -0.001"):
        CavityParams(dt=-1e-3)
    with pytest.raises(ModelInputError, match=r"slice_every = 0"):
        CavityParams(slice_every=0)


def test_blow_up_raises_validity_error() -> None:
    model, inp = _model()
    state = model.get_state()
    state["slices.state"][0, 5] = np.nan
    model.set_state(state)
    with pytest.raises(ModelValidityError, match="blew up"):
        model.advance(1e-4, inp)


def test_slice_store_overflow_raises_validity_error() -> None:
    model = CavityModel(CavityParams(max_slices=100, initial_state="empty"))
    inp = inputs(depth=5.0)  # needs 155 slices
    model.initialize(inp)
    with pytest.raises(ModelValidityError, match="max_slices = 100"):
        follow(model, inp, 0.05)
    with pytest.raises(ModelInputError, match="after a ModelValidityError"):
        model.advance(1e-4, inp)
    with pytest.raises(ModelValidityError, match="max_slices = 100"):
        CavityModel(CavityParams(max_slices=100)).initialize(inp)


def test_collapse_is_flagged_not_raised_and_stays_finite() -> None:
    # Dive from 5 m to 30 m with a fixed ventilation (the paper's Fig. 16 situation).
    model, inp = _model()
    inp.cavitator_velocity = np.array([70.0, -10.0, 0.0])
    lengths = []
    for _ in range(25):
        follow(model, inp, 0.1)
        lengths.append(model.length)
        for value in (model.length, model.pressure, model.volume, model.gas_mass):
            assert math.isfinite(value)
    assert model.collapsed
    assert lengths[-1] < 0.8 < lengths[0]


def test_slice_every_changes_little() -> None:
    fine, _ = _model()
    coarse, _ = _model(slice_every=4)
    assert coarse.length == pytest.approx(fine.length, rel=1e-3)
    assert coarse.n_slices == pytest.approx(fine.n_slices / 4, abs=1)


@pytest.mark.parametrize("kernels", ["numpy", "auto"])
def test_advance_packed_writes_the_outputs_into_shared_arrays(kernels: str) -> None:
    from fmus.cavity.model import OUTPUTS

    mdot = steady_ventilation_for_length(1.8, 5.0, 70.0)
    model = CavityModel(CavityParams(), kernels=kernels)
    inp = inputs(depth=5.0, mdot=mdot, attitude=np.array([0.0, 0.01, 0.0]))
    model.initialize(inp)
    storage = np.zeros(3 + len(OUTPUTS) + model.geometry.size)  # an FMU's Real storage
    outputs = storage[3:3 + len(OUTPUTS)]
    geometry = storage[3 + len(OUTPUTS):].reshape(model.geometry.shape)
    model.share_outputs(outputs)
    model.share_geometry(geometry)
    model.packed_inputs[:] = (0.0, -5.0, 0.0, 70.0, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.0,
                              mdot, np.nan)
    assert not model.advance_packed(10)
    assert outputs.tolist() == [getattr(model, name) for name in OUTPUTS]
    block = np.zeros_like(geometry)
    inside = model.station_geometry_into(np.array([70.0, 0.0, 0.0]),
                                         np.array([0.0, 0.01, 0.0]), block)
    assert inside.all()
    np.testing.assert_array_equal(geometry, block)
    with pytest.raises(ValueError, match="C-contiguous"):
        model.share_geometry(np.zeros((model.geometry.shape[1], 6)).T)
    with pytest.raises(ValueError, match="outputs"):
        model.share_outputs(np.zeros(len(OUTPUTS) + 1))
