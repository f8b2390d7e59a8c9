"""The steady level turn: trim with sideslip and vertical rudder, and its linear model."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fmus.common.errors import ModelInputError
from fmus.vehicle.linearize import STATES, linearize
from fmus.vehicle.params import VehicleInputs
from fmus.vehicle.trim import (
    ACCELERATION_TOL,
    TrimCondition,
    _Evaluator,
    solve_trim,
    steady_cavity_for,
    turning_cavity_for,
)

ONE_G = 9.81


@pytest.fixture(scope="module")
def level():
    return solve_trim(TrimCondition(70.0, 5.0, 1.8))


@pytest.fixture(scope="module")
def port_turn():
    return solve_trim(TrimCondition.for_lateral_acceleration(70.0, 5.0, ONE_G,
                                                             cavity_length=1.8))


def test_zero_turn_rate_with_the_lateral_unknowns_is_the_level_trim(level) -> None:
    lateral = solve_trim(TrimCondition(70.0, 5.0, 1.8, turn_rate=0.0), lateral=True)
    assert abs(lateral.theta - level.theta) < 1e-8
    assert abs(lateral.delta_h - level.delta_h) < 1e-8
    assert abs(lateral.thrust - level.thrust) < 1e-5
    assert abs(lateral.yaw) < 1e-8 and abs(lateral.delta_v) < 1e-8
    np.testing.assert_array_equal(lateral.omega, 0.0)


def test_turn_trim_zeroes_every_body_acceleration(port_turn) -> None:
    assert np.max(np.abs(port_turn.acceleration)) <= ACCELERATION_TOL
    assert np.max(np.abs(port_turn.angular_acceleration)) <= ACCELERATION_TOL
    c = port_turn.condition
    assert c.turn_rate == pytest.approx(ONE_G / 70.0)
    assert c.turn_radius == pytest.approx(70.0 ** 2 / ONE_G)
    # the body rotates with the turn about the launch vertical: omega = R^T (0, r, 0)
    theta = port_turn.theta
    np.testing.assert_allclose(port_turn.omega,
                               c.turn_rate * np.array([math.sin(theta), math.cos(theta), 0.0]))


def test_a_port_turn_yaws_the_nose_and_the_vertical_rudder_to_port(port_turn) -> None:
    # docs/conventions.md: delta_v > 0 turns the cavitator's force to port (F_cz < 0)
    assert port_turn.delta_v > 0.0
    assert port_turn.yaw > 0.0 and port_turn.beta > 0.0
    assert port_turn.cavitator_force[2] < 0.0 and port_turn.planing_force[2] < 0.0


def test_the_side_loads_are_the_centripetal_force(port_turn) -> None:
    m = port_turn.vehicle_params.mass
    v, w = port_turn.body_velocity, port_turn.omega
    centripetal = m * np.cross(w, v)  # m dv/dt + m w x v = F with dv/dt = 0
    side = (port_turn.cavitator_force[2] + port_turn.planing_force[2]
            + port_turn.gravity_force[2])
    assert side == pytest.approx(centripetal[2], rel=1e-3)
    assert abs(centripetal[2]) == pytest.approx(m * ONE_G, rel=1e-3)


def test_a_starboard_turn_is_the_mirror_image(port_turn) -> None:
    starboard = solve_trim(dataclasses.replace(port_turn.condition,
                                               turn_rate=-port_turn.condition.turn_rate))
    assert starboard.theta == pytest.approx(port_turn.theta, abs=1e-7)
    assert starboard.delta_h == pytest.approx(port_turn.delta_h, abs=1e-7)
    assert starboard.yaw == pytest.approx(-port_turn.yaw, abs=1e-7)
    assert starboard.delta_v == pytest.approx(-port_turn.delta_v, abs=1e-7)


def test_the_tail_contact_leans_into_the_turn(level, port_turn) -> None:
    """The load (weight and centripetal force) leans 45 deg in a 1 g turn, and so does the
    incidence that makes the tail plane against the cavity wall: less pitch than in level
    flight, as much yaw, about the same total incidence (a little more for the larger
    load)."""
    incidence = math.hypot(port_turn.alpha, port_turn.beta)
    lean = math.atan2(port_turn.beta, port_turn.alpha)
    assert port_turn.theta < level.theta - 0.01
    assert lean == pytest.approx(math.pi / 4, abs=0.05)
    assert level.theta < incidence < 1.1 * level.theta
    load = math.hypot(*port_turn.planing_force[1:])
    assert load > math.hypot(level.planing_force[1], level.planing_force[2])


def test_a_turn_needs_a_finite_rate() -> None:
    with pytest.raises(ModelInputError, match="turn_rate"):
        TrimCondition(70.0, 5.0, 1.8, turn_rate=math.nan)


def test_linear_model_about_the_turn(port_turn) -> None:
    model = linearize(port_turn, cavity="frozen")
    np.testing.assert_allclose(model.x0[6:9], port_turn.attitude)
    np.testing.assert_allclose(model.x0[9:12], port_turn.omega)
    assert model.u0[1] == port_turn.delta_v
    # the vertical rudder's yaw-acceleration gain is the pitch rudder's b0 (J_yy = J_zz)
    i_q, i_r = STATES.index("q"), STATES.index("r")
    assert model.b[i_q, 1] == pytest.approx(model.b[i_r, 0], rel=0.05)
    assert model.b[i_q, 1] > 400.0
    text = model.table()
    assert "steady turn at 0.140143 rad/s" in text
    modes = model.modes()
    assert len(modes) >= 5 and not any(m["unstable"] for m in modes)


def test_the_cavity_flown_round_the_circle_is_the_straight_one_bent_by_the_sagitta(
        port_turn) -> None:
    """The Cavity model advanced along the turn's circle lays its slices on the circle: at
    a station s behind the cavitator the axis lies s^2 / 2R further toward the centre (port,
    -z) than in the straight steady cavity, R the cavitator's radius; radius and vertical
    offset stay (what the trim's default straight cavity leaves out, docs/vehicle.md)."""
    t = port_turn
    ev = _Evaluator(t.condition, t.vehicle_params, t.cavity_params)
    m = ev._set(t.theta, t.yaw, VehicleInputs.no_contact(ev.vehicle_params, t.delta_h,
                                                         t.delta_v, sigma=ev.sigma_c))
    straight, _, _ = steady_cavity_for(m, ev.cavity_params, np.array(t.attitude), t.mass_flow)
    bent, cav, inside = turning_cavity_for(m, ev.cavity_params, np.array(t.attitude),
                                           t.mass_flow, t.condition.turn_rate, t.position)
    assert np.all(inside) and cav.length == pytest.approx(1.8, abs=1e-3)
    s = np.asarray(t.vehicle_params.station_s) - t.vehicle_params.cavitator_s
    radius = np.linalg.norm(m.cavitator_velocity) / t.condition.turn_rate
    np.testing.assert_allclose(bent[3] - straight[3], -s ** 2 / (2.0 * radius), rtol=0.02)
    np.testing.assert_allclose(bent[0], straight[0], atol=1e-7)
    np.testing.assert_allclose(bent[2], straight[2], atol=1e-6)


def test_the_shipped_turn_schedule_is_the_turn_trim_of_todays_models(level, port_turn) -> None:
    """The turn block of fmus/controllers/data/trim_schedule.json (`supercav trim
    --schedule`) against the solver: at one of its points, and interpolated at 1 g."""
    from fmus.controllers.trim_schedule import TrimSchedule, scheduled_turn_pitch
    from fmus.vehicle.trim import SCHEDULE_DEPTH

    from .test_trim import SHIPPED_SCHEDULE

    schedule = TrimSchedule.load(SHIPPED_SCHEDULE)
    assert schedule.turn is not None
    accelerations, change = schedule.turn.profile(70.0, 1.8)
    k = int(np.flatnonzero(accelerations == 10.0)[0])
    point = solve_trim(TrimCondition.for_lateral_acceleration(70.0, SCHEDULE_DEPTH, 10.0,
                                                              cavity_length=1.8))
    assert change[k] == pytest.approx(point.theta - level.theta, abs=2e-6)
    accelerations, pitch = scheduled_turn_pitch(SHIPPED_SCHEDULE, 70.0, 1.8)
    assert pitch[0] == pytest.approx(level.theta, abs=2e-6)
    assert float(np.interp(ONE_G, accelerations, pitch)) == pytest.approx(port_turn.theta,
                                                                          abs=3e-4)
