"""VehicleModel: API, input and validity checks, time keeping, state save and restore."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from fmus.common.errors import ModelInputError, ModelValidityError
from fmus.common.fmu_base import decode_state, encode_state
from fmus.vehicle.body import section_centres
from fmus.vehicle.model import OUTPUTS, VehicleModel
from fmus.vehicle.params import STATION_FIELDS, VehicleInputs, VehicleParams


def _planing_inputs(p: VehicleParams, t: float = 0.0, delta_h: float = 0.01) -> VehicleInputs:
    """A cavity that touches the afterbody and changes in time (radius, offsets, drift)."""
    st = np.asarray(p.station_s)
    k = st.size
    return VehicleInputs(
        delta_h, -0.005, 0.035, 0.082 - 0.01 * (st - 0.3) + 0.001 * math.sin(40 * t),
        -0.02 * np.ones(k), 0.02 + 0.04 * (st - 0.3) + 0.002 * math.cos(30 * t),
        0.003 * np.sin(5 * st), 0.1 * np.ones(k), -0.05 * np.ones(k))


def _run(m: VehicleModel, steps: int, macro: float = 1e-3) -> list[np.ndarray]:
    out = []
    for _ in range(steps):
        m.advance(macro, _planing_inputs(m.params, m.time))
        out.append(np.concatenate([m.position, m.velocity_body, m.quaternion, m.omega]))
    return out


def test_defaults_of_the_paper() -> None:
    p = VehicleParams()
    assert (p.mass, p.inertia, p.body_diameter, p.body_length) == (7.599, (1.0, 2.058, 2.058),
                                                                    0.1, 0.8)
    assert (p.cavitator_diameter, p.cx0, p.cg_s, p.dt) == (0.035, 0.82, 0.5, 1e-4)
    assert p.station_s == pytest.approx([0.3 + (i + 0.5) * 0.025 for i in range(20)])
    assert p.section_lengths() == pytest.approx(np.full(20, 0.025))
    m = VehicleModel(p)
    m.initialize()
    assert m.position.tolist() == [0.0, 0.0, 0.0]
    assert m.velocity_body.tolist() == [70.0, 0.0, 0.0]
    assert m.body_radius == pytest.approx(np.full(20, 0.05))
    assert m.speed == 70.0 and m.alpha == 0.0 and m.beta == 0.0
    assert m.cavitator_position == pytest.approx([0.5, 0.0, 0.0])
    assert m.wetted_sections == 0
    outs = m.outputs()
    assert set(OUTPUTS) <= set(outs)


def test_stations_match_the_cavity_default() -> None:
    cavity = pytest.importorskip("fmus.cavity.params")
    assert VehicleParams().station_s == pytest.approx(cavity.CavityParams().station_s,
                                                      abs=1e-15)


def test_body_profile_is_a_parameter() -> None:
    p = VehicleParams()
    ks, kr = p.profile_knots()
    assert kr == pytest.approx([0.0175, 0.05, 0.05])
    p2 = VehicleParams(station_s=(0.15, 0.45), section_length=0.05,
                       body_profile_s=(0.0, 0.8), body_profile_r=(0.0175, 0.05))
    m = VehicleModel(p2)
    assert m.body_radius == pytest.approx([0.0175 + 0.0325 * 0.15 / 0.8,
                                           0.0175 + 0.0325 * 0.45 / 0.8])


def test_substeps_equal_single_steps_bit_for_bit() -> None:
    p = VehicleParams()
    a, b = VehicleModel(p), VehicleModel(p)
    a.initialize()
    b.initialize()
    inputs = _planing_inputs(p)
    a.advance(1e-3, inputs)
    for _ in range(10):
        b.advance(1e-4, inputs)
    assert a.wetted_sections > 0
    assert np.array_equal(a.get_state()["y"], b.get_state()["y"])
    assert a.time == b.time == pytest.approx(1e-3, rel=1e-15)


def test_repeated_inputs_give_the_same_run() -> None:
    """Equal inputs reuse the frozen coefficients; the run must not notice."""
    p = VehicleParams()
    a, b = VehicleModel(p), VehicleModel(p)
    a.initialize()
    b.initialize()
    inputs = _planing_inputs(p)
    for _ in range(5):
        a.advance(1e-4, inputs)
        b.advance(1e-4, _planing_inputs(p))  # equal values, new arrays
        b.evaluate(_planing_inputs(p, t=0.3))
        b.evaluate(_planing_inputs(p))
    assert np.array_equal(a.get_state()["y"], b.get_state()["y"])
    assert a.outputs().keys() == b.outputs().keys()
    assert a.section_force_y == pytest.approx(b.section_force_y, rel=0, abs=0)
    assert a.total_force == pytest.approx(b.total_force, rel=0, abs=0)


def test_time_is_counted_not_accumulated() -> None:
    m = VehicleModel(VehicleParams(initial_time=2.0))
    m.initialize()
    inputs = VehicleInputs.no_contact(m.params)
    for _ in range(1000):
        m.advance(3e-4, inputs)
    assert m.time == 2.0 + 3000 * 1e-4


def test_state_save_and_restore_reproduce_the_run() -> None:
    p = VehicleParams()
    m = VehicleModel(p)
    m.initialize()
    _run(m, 20)
    saved = m.get_state()
    outputs_then = m.outputs()
    first = _run(m, 30)
    m.set_state(saved)
    assert m.outputs()["section_force_y"] == pytest.approx(outputs_then["section_force_y"],
                                                            rel=0, abs=0)
    again = _run(m, 30)
    assert all(np.array_equal(u, v) for u, v in zip(first, again, strict=True))
    # into a fresh model, through the FMU base's JSON encoding
    other = VehicleModel(p)
    other.set_state(decode_state(encode_state(saved)))
    third = _run(other, 30)
    assert all(np.array_equal(u, v) for u, v in zip(first, third, strict=True))
    assert sum(float(np.abs(u - first[0]).max()) for u in first) > 0.0


def test_state_of_another_layout_is_rejected() -> None:
    m = VehicleModel(VehicleParams(station_s=section_centres(10)))
    m.initialize()
    with pytest.raises(ModelInputError, match="shapes"):
        VehicleModel().set_state(m.get_state())


def test_packed_inputs_are_the_same_inputs() -> None:
    p = VehicleParams()
    plain = _planing_inputs(p)
    block = np.stack([getattr(plain, name) for name in STATION_FIELDS])
    packed = VehicleInputs.from_stations(plain.delta_h, plain.delta_v, plain.sigma, block)
    assert packed.packed_stations() is block
    a, b = VehicleModel(p), VehicleModel(p)
    a.initialize()
    b.initialize()
    a.advance(1e-3, plain)
    b.advance(1e-3, packed)
    assert np.array_equal(a.get_state()["y"], b.get_state()["y"])
    packed.station_radius = plain.station_radius + 1.0  # reassigned: the block is stale
    assert packed.packed_stations() is None


@pytest.mark.parametrize("field, index", [("station_offset_z", 3), ("station_radius", 0),
                                          ("station_axis_velocity_y", 19)])
def test_non_finite_station_input_is_named(field: str, index: int) -> None:
    p = VehicleParams()
    m = VehicleModel(p)
    m.initialize()
    inputs = _planing_inputs(p)
    getattr(inputs, field)[index] = math.nan
    before = m.get_state()
    with pytest.raises(ModelInputError, match=rf"{field}\[{index + 1}\] = nan"):
        m.advance(1e-4, inputs)
    after = m.get_state()
    assert all(np.array_equal(before[k], after[k]) for k in before)


@pytest.mark.parametrize("field", ["delta_h", "delta_v", "sigma", "thrust"])
def test_non_finite_scalar_input_is_named(field: str) -> None:
    m = VehicleModel()
    m.initialize()
    inputs = _planing_inputs(m.params)
    setattr(inputs, field, math.inf)
    with pytest.raises(ModelInputError, match=rf"{field} = inf"):
        m.advance(1e-4, inputs)


def test_bad_shapes_and_values() -> None:
    m = VehicleModel()
    m.initialize()
    inputs = _planing_inputs(m.params)
    inputs.station_offset_y = inputs.station_offset_y[:-1]
    with pytest.raises(ModelInputError, match=r"station_offset_y has shape \(19,\)"):
        m.advance(1e-4, inputs)
    inputs = _planing_inputs(m.params)
    inputs.station_radius[4] = -0.01
    with pytest.raises(ModelInputError, match=r"station_radius\[5\] = -0.01"):
        m.advance(1e-4, inputs)
    inputs = _planing_inputs(m.params)
    inputs.sigma = -1.5
    with pytest.raises(ModelInputError, match="sigma"):
        m.advance(1e-4, inputs)


@pytest.mark.parametrize("duration", [0.0, -1e-4, 1.5e-4, math.nan, 1e-4 * (1 + 1e-8)])
def test_duration_must_be_a_multiple_of_dt(duration: float) -> None:
    m = VehicleModel()
    m.initialize()
    with pytest.raises(ModelInputError, match="duration"):
        m.advance(duration, VehicleInputs.no_contact(m.params))


def test_duration_tolerance() -> None:
    m = VehicleModel()
    m.initialize()
    m.advance(3e-4 * (1 + 1e-11), VehicleInputs.no_contact(m.params))
    assert m.time == pytest.approx(3e-4, rel=1e-15)


def test_cavity_narrower_than_the_body_is_outside_validity() -> None:
    p = VehicleParams()
    m = VehicleModel(p)
    m.initialize()
    inputs = _planing_inputs(p)
    m.advance(1e-4, inputs)
    before = m.get_state()
    inputs.station_radius[17] = 0.045
    with pytest.raises(ModelValidityError, match=r"station 18 \(s = 0\.7375 m\).*0\.045 m.*"
                                                 r"body radius 0\.05 m"):
        m.advance(1e-4, inputs)
    after = m.get_state()
    assert all(np.array_equal(before[k], after[k]) for k in before)  # inputs too
    with pytest.raises(ModelValidityError, match="station 18"):
        VehicleModel(p).initialize(inputs)


def test_blow_up_is_reported() -> None:
    p = VehicleParams(initial_velocity=(1e160, 0.0, 0.0))
    m = VehicleModel(p)
    m.initialize()
    with pytest.raises(ModelValidityError, match=r"integration blew up at t = 0\.0001"):
        m.advance(1e-3, VehicleInputs.no_contact(p))
    assert m.time == 0.0
    assert np.all(np.isfinite(m.get_state()["y"]))


def test_use_before_initialize() -> None:
    m = VehicleModel()
    with pytest.raises(RuntimeError, match="initialize"):
        m.advance(1e-4, VehicleInputs.no_contact(m.params))


@pytest.mark.parametrize("change", [dict(mass=0.0), dict(planing_law="wagner"),
                                    dict(station_s=(0.5, 0.4)), dict(inertia=(1.0, 2.0)),
                                    dict(dt=math.inf), dict(station_s=(0.3, 0.5, 0.6)),
                                    dict(initial_velocity=(70.0, math.nan, 0.0))])
def test_bad_parameters(change: dict) -> None:
    with pytest.raises(ModelInputError):
        replace(VehicleParams(), **change)


def test_outputs_are_consistent() -> None:
    p = VehicleParams(initial_attitude=(0.1, 0.05, 0.2), initial_omega=(0.1, 0.2, 0.3))
    m = VehicleModel(p)
    m.initialize()
    m.advance(1e-3, _planing_inputs(p))
    assert m.wetted_sections == int(np.count_nonzero(m.section_immersion))
    assert m.outside_sections == 0
    assert m.velocity_launch == pytest.approx(m.rotation @ m.velocity_body)
    assert m.cavitator_position == pytest.approx(m.position + m.rotation[:, 0] * 0.5)
    v = m.velocity_body
    assert m.alpha == pytest.approx(math.atan2(-v[1], v[0]))
    assert m.total_force == pytest.approx(m.gravity_force + m.cavitator_force
                                          + m.planing_force + [m.thrust, 0.0, 0.0])
    assert m.planing_moment[2] == pytest.approx(float(m.section_moment_z.sum()), rel=1e-12)
    assert m.planing_moment[1] == pytest.approx(float(m.section_moment_y.sum()), rel=1e-12)
    # the force of a section acts within it: its centre of pressure lies in the section
    wet = m.section_force_y != 0.0
    centre = 0.5 - m.section_moment_z[wet] / m.section_force_y[wet]
    half = 0.5 * (p.station_s[1] - p.station_s[0])
    assert np.all(np.abs(centre - np.asarray(p.station_s)[wet]) <= half + 1e-12)
    assert m.depth == -m.position[1]


def test_state_derivative_is_the_kernels_right_hand_side() -> None:
    p = VehicleParams(initial_attitude=(0.1, 0.05, 0.2), initial_omega=(0.1, 0.2, 0.3))
    m = VehicleModel(p)
    m.initialize(_planing_inputs(p))
    d = m.state_derivative()
    assert d[0:3] == pytest.approx(m.velocity_launch, rel=1e-14)
    assert d[3:6] == pytest.approx(m.acceleration, rel=1e-14)
    assert d[10:13] == pytest.approx(m.angular_acceleration, rel=1e-14)
    state = m.get_state()
    # the quaternion moves at d[6:10]: Richardson's difference of one and two steps
    fine = VehicleModel(replace(p, dt=1e-6))
    fine.initialize(_planing_inputs(p))
    fine.advance(1e-6, _planing_inputs(p))
    one = (fine.quaternion - m.quaternion) / 1e-6
    fine.advance(1e-6, _planing_inputs(p))
    two = (fine.quaternion - m.quaternion) / 2e-6
    assert 2.0 * one - two == pytest.approx(d[6:10], rel=1e-7)
    m.advance(1e-4, _planing_inputs(p))
    m.set_state(state)
    m.evaluate(_planing_inputs(p))
    assert np.array_equal(m.state_derivative(), d)  # a function of (state, inputs)


def test_initialize_resets_the_outputs() -> None:
    p = VehicleParams()
    m = VehicleModel(p)
    inputs = _planing_inputs(p)
    m.initialize(inputs)
    first = m.outputs()
    m.advance(1e-2, inputs)
    assert m.outputs()["position"][0] > 0.5
    m.initialize(inputs)
    again = m.outputs()
    assert all(np.array_equal(np.asarray(first[k]), np.asarray(again[k])) for k in first)


def test_sections_outside_the_cavity_are_counted() -> None:
    p = VehicleParams()
    m = VehicleModel(p)
    k = p.n_stations
    z = np.zeros(k)
    off = np.linspace(0.035, 0.14, k)  # the last stations lie below the whole cavity
    m.initialize(VehicleInputs(0.0, 0.0, 0.0, np.full(k, 0.08), z, off, z, z, z))
    assert m.outside_sections == int(np.count_nonzero(off >= 0.13)) > 0
    assert m.wetted_sections == k
