"""Station geometry handed to the vehicle: radius, its rate, axis offset and its rate."""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import cumulative_trapezoid

from fmus.cavity.model import CavityModel, CavityParams
from fmus.common.frames import rotation_body_to_launch

from .helpers import follow, inputs

SIGMA, V = 0.03, 70.0
P_INF = 2450.0 + SIGMA * 0.5 * 1000.0 * V**2
SN = math.pi * 0.0175**2
RATE = math.pi * math.sqrt(0.82 * (1 + SIGMA)) * 0.0175 * V
ACC = math.pi * SIGMA * 0.5 * 1000.0 * V**2 / 1000.0


def _steady(force: tuple[float, float, float] = (-2000.0, 0.0, 0.0), **kw: object):
    model = CavityModel(CavityParams(**kw))
    inp = inputs(speed=V, ambient_pressure_override=P_INF, use_pressure_override=True,
                 cavitator_force=np.array(force))
    model.initialize(inp)
    return model, inp


def _profile(force_y: float, force_z: float):
    """Closed-form steady slice profile vs age: area, and drift h_y, h_z by quadrature."""
    tau = np.linspace(0.0, 0.8 / V, 40001)
    area = SN + RATE * tau - ACC * tau**2 / 2
    vol_ahead = V * cumulative_trapezoid(area, tau, initial=0.0)
    uy = (9.81 * vol_ahead - force_y / 1000.0) / (V * area)
    uz = -force_z / 1000.0 / (V * area)
    return (tau, area, cumulative_trapezoid(uy, tau, initial=0.0),
            cumulative_trapezoid(uz, tau, initial=0.0))


def test_default_stations() -> None:
    s = np.array(CavityParams().station_s)
    assert s.shape == (20,)
    np.testing.assert_allclose(s, 0.3 + 0.025 * (np.arange(20) + 0.5), atol=1e-15)


def test_radius_matches_the_steady_slice_profile_and_is_steady() -> None:
    model, inp = _steady()
    geo = model.station_geometry(inp)
    tau, area, _, _ = _profile(0.0, 0.0)
    ages = np.array(model.params.station_s) / V
    expected = np.sqrt(np.interp(ages, tau, area) / math.pi)
    assert geo.inside.all()
    np.testing.assert_allclose(geo.radius, expected, rtol=1e-4)
    # Following the body, a steady cavity does not change: |dR/dt| << dR/dt of a slice (~5 m/s).
    assert np.abs(geo.radius_rate).max() < 5e-4
    assert np.abs(geo.axis_velocity_y).max() < 1e-5
    assert np.abs(geo.axis_velocity_z).max() < 1e-5


def test_offsets_from_gravity_and_cavitator_side_force() -> None:
    fy, fz = 50.0, -25.0
    model, inp = _steady((-2000.0, fy, fz))
    geo = model.station_geometry(inp)
    tau, _, hy, hz = _profile(fy, fz)
    ages = np.array(model.params.station_s) / V
    np.testing.assert_allclose(geo.offset_y, np.interp(ages, tau, hy), rtol=1e-2)
    np.testing.assert_allclose(geo.offset_z, np.interp(ages, tau, hz), rtol=1e-2)
    # An upward force on the cavitator throws the cavity down; gravity alone floats it up.
    assert (geo.offset_y < 0).all() and (geo.offset_z > 0).all()
    model, inp = _steady()
    geo = model.station_geometry(inp)
    assert (geo.offset_y > 0).all() and np.all(np.diff(geo.offset_y) > 0)
    np.testing.assert_allclose(geo.offset_y, np.interp(ages, tau, _profile(0, 0)[2]), rtol=1e-3)


def test_pose_rotates_offsets_into_the_body_frame() -> None:
    theta = 0.02
    model, inp = _steady((-2000.0, 50.0, -25.0))
    s = np.array(model.params.station_s)
    # Same cavity, level stations placed at the pitched stations' launch x.
    twin = CavityModel(CavityParams(station_s=tuple(s * math.cos(theta))))
    twin.set_state(model.get_state())
    level = twin.station_geometry(inp)
    inp.attitude = np.array([0.0, theta, 0.0])
    pitched = model.station_geometry(inp)
    rlb = rotation_body_to_launch(0.0, theta, 0.0)
    # Launch offset of the centre from the pitched station, which sits s sin(theta) lower.
    off_launch = np.stack([np.zeros_like(s), level.offset_y + s * math.sin(theta),
                           level.offset_z], axis=1)
    body = off_launch @ rlb
    np.testing.assert_allclose(pitched.offset_y, body[:, 1], atol=1e-12)
    np.testing.assert_allclose(pitched.offset_z, body[:, 2], atol=1e-12)
    # The axis point moves at v_x along launch x: in the body frame mostly -v_x sin(theta).
    vel_launch = np.stack([np.full_like(s, V), level.axis_velocity_y, level.axis_velocity_z], 1)
    np.testing.assert_allclose(pitched.axis_velocity_y, (vel_launch @ rlb)[:, 1], atol=1e-9)
    np.testing.assert_allclose(pitched.axis_velocity_y, -V * math.sin(theta), atol=1e-4)
    np.testing.assert_allclose(pitched.radius, level.radius, rtol=1e-12)


def test_radius_rate_is_the_rate_seen_by_the_moving_station() -> None:
    model, inp = _steady()
    # Slow down: the stations now move through slices laid at 70 m/s, and new slices are
    # born with a smaller initial rate (slices keep the ambient pressure of their birth, so
    # a pressure step alone would not disturb this natural cavity).
    inp.cavitator_velocity = np.array([60.0, 0.0, 0.0])
    follow(model, inp, 0.004)
    geo = model.station_geometry(inp)
    before = geo.radius.copy()
    h = 1e-4
    follow(model, inp, h)
    after = model.station_geometry(inp).radius
    finite_difference = (after - before) / h
    assert np.abs(finite_difference).max() > 0.5  # something is happening
    np.testing.assert_allclose(geo.radius_rate, finite_difference, rtol=0.02, atol=5e-3)


def test_stations_behind_the_closure_are_outside() -> None:
    model = CavityModel()
    inp = inputs(depth=20.0)  # natural cavity at 20 m: 0.558 m, shorter than the body
    model.initialize(inp)
    assert model.collapsed
    geo = model.station_geometry(inp)
    s = np.array(model.params.station_s)
    np.testing.assert_array_equal(geo.inside, s <= model.length)
    out = ~geo.inside
    assert out.any() and geo.inside.any()
    for name in ("radius", "radius_rate", "offset_y", "offset_z", "axis_velocity_y",
                 "axis_velocity_z"):
        assert (getattr(geo, name)[out] == 0.0).all()
    assert (geo.radius[geo.inside] > 0.0175).all()


def test_long_cavity_is_not_collapsed_and_empty_model_has_no_geometry() -> None:
    model, inp = _steady()
    assert not model.collapsed
    empty = CavityModel(CavityParams(initial_state="empty"))
    empty.initialize(inp)
    geo = empty.station_geometry(inp)
    assert not geo.inside.any() and (geo.radius == 0).all()
    assert empty.collapsed
