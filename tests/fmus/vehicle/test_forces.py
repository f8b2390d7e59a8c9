"""Gravity (Eqs. 5-6) and the cavitator (Eqs. 7-10): forms, signs, the ADRC gain b0."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fmus.common.constants import CAVITATOR_AREA
from fmus.common.frames import rotation_body_to_launch
from fmus.vehicle import forces
from fmus.vehicle.model import VehicleModel
from fmus.vehicle.params import VehicleInputs, VehicleParams


@pytest.mark.parametrize("phi, theta, psi", [(0.0, 0.0, 0.0), (0.3, -0.4, 1.2),
                                             (-1.0, 1.3, -2.0)])
def test_gravity_in_body_frame(phi: float, theta: float, psi: float) -> None:
    r = rotation_body_to_launch(phi, theta, psi)
    g = forces.gravity_body(2.0, 9.81, r)
    assert g == pytest.approx(r.T @ np.array([0.0, -2.0 * 9.81, 0.0]), rel=1e-14, abs=1e-14)
    assert g == pytest.approx(forces.gravity_body_euler(2.0, 9.81, phi, theta), rel=1e-13,
                              abs=1e-13)


def test_nose_up_pitch_puts_weight_aft() -> None:
    g = forces.gravity_body_euler(1.0, 10.0, 0.0, 0.2)
    assert g[0] < 0.0 and g[1] < 0.0 and g[2] == 0.0


def test_gravity_moment_about_geometric_centre() -> None:
    # g 0.1 m aft of f, level: the weight pitches the nose up about f
    m = forces.gravity_moment(np.array([-0.1, 0.0, 0.0]), np.array([0.0, -10.0, 0.0]))
    assert m == pytest.approx([0.0, 0.0, 1.0])
    model = VehicleModel()
    model.initialize()
    assert model.gravity_moment_gc == pytest.approx([0.0, 0.0, 0.1 * 7.599 * 9.81])


def test_cavitator_normal_and_drag() -> None:
    assert forces.cavitator_normal(0.0, 0.0) == pytest.approx([1.0, 0.0, 0.0])
    n = forces.cavitator_normal(0.1, -0.2)
    assert float(np.linalg.norm(n)) == pytest.approx(1.0, rel=1e-15)
    f = forces.cavitator_force(np.array([70.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), 0.82,
                               1000.0, CAVITATOR_AREA)
    assert f == pytest.approx([-0.82 * 0.5 * 1000.0 * 70.0**2 * CAVITATOR_AREA, 0.0, 0.0])


def test_cavitator_velocity_includes_rotation() -> None:
    v = forces.point_velocity(np.array([70.0, 1.0, -2.0]), np.array([0.3, 0.4, 0.5]), 0.5)
    assert v == pytest.approx(np.array([70.0, 1.0, -2.0]) + np.cross([0.3, 0.4, 0.5],
                                                                     [0.5, 0.0, 0.0]))


def _response(delta_h: float, delta_v: float = 0.0,
              params: VehicleParams | None = None) -> VehicleModel:
    m = VehicleModel(params)
    m.initialize(VehicleInputs.no_contact(m.params, delta_h=delta_h, delta_v=delta_v))
    return m


def test_positive_delta_h_is_nose_up() -> None:
    m = _response(0.02)
    assert m.cavitator_force[1] > 0.0  # up at the nose
    assert m.cavitator_moment[2] > 0.0
    assert m.angular_acceleration[2] > 0.0
    m.advance(0.01, VehicleInputs.no_contact(m.params, delta_h=0.02))
    assert m.omega[2] > 0.0 and m.attitude[1] > 0.0


def test_positive_delta_v_yaws_toward_positive_psi() -> None:
    m = _response(0.0, 0.02)
    assert m.cavitator_force[2] < 0.0  # toward port at the nose
    assert m.angular_acceleration[1] > 0.0
    m.advance(0.01, VehicleInputs.no_contact(m.params, delta_v=0.02))
    assert m.attitude[2] > 0.0


def _b0(params: VehicleParams) -> float:
    d = 1e-6
    return (_response(d, params=params).angular_acceleration[2]
            - _response(-d, params=params).angular_acceleration[2]) / (2 * d)


def test_b0_matches_the_formula() -> None:
    p = VehicleParams()
    q = 0.5 * 1000.0 * 70.0**2
    want = q * CAVITATOR_AREA * 0.82 * 0.5 / 2.058
    assert _b0(p) == pytest.approx(want, rel=1e-9)
    # sigma enters Cx: the rudder gain grows with the cavitation number
    m = VehicleModel(p)
    m.initialize(VehicleInputs.no_contact(p, delta_h=1e-6, sigma=0.05))
    assert m.angular_acceleration[2] / 1e-6 == pytest.approx(want * 1.05, rel=1e-6)


def test_b0_of_the_paper() -> None:
    """The paper's b0 = 468.7 is q S_n Cx l / Jzz with l = 0.499 m; the specified
    cavitator-to-centre-of-mass distance 0.5 m gives 469.6 (0.19 % more)."""
    assert _b0(replace(VehicleParams(), cg_s=0.499)) == pytest.approx(468.7, abs=0.05)
    assert _b0(VehicleParams()) == pytest.approx(469.60, abs=0.01)


def test_thrust_modes() -> None:
    p = VehicleParams(gravity=0.0)
    m = VehicleModel(p)
    m.initialize()
    m.advance(0.01, VehicleInputs.no_contact(p))
    assert m.velocity_body[0] == 70.0  # the thrust cancels the drag exactly
    assert m.thrust == pytest.approx(-m.cavitator_force[0])
    coast = VehicleModel(replace(p, thrust_mode="input"))
    coast.initialize()
    drag = -coast.cavitator_force[0]
    assert coast.acceleration[0] == pytest.approx(-drag / p.mass, rel=1e-12)
    inputs = VehicleInputs.no_contact(p)
    inputs.thrust = drag
    coast.evaluate(inputs)
    assert coast.acceleration[0] == pytest.approx(0.0, abs=1e-12)
