"""Rigid-body equations, attitude and RK4: analytic motions and conservation laws."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmus.common.frames import rotation_body_to_launch
from fmus.vehicle.attitude import (
    euler_from_rotation,
    quat_from_euler,
    quat_rate,
    quat_to_rotation,
)
from fmus.vehicle.model import VehicleModel
from fmus.vehicle.params import VehicleInputs, VehicleParams
from fmus.vehicle.rigid_body import inverse4, rk4_step, state_derivative


def _run(params: VehicleParams, duration: float) -> VehicleModel:
    m = VehicleModel(params)
    m.initialize()
    m.advance(duration, VehicleInputs.no_contact(params))
    return m


@pytest.mark.parametrize("angles", [(0.0, 0.0, 0.0), (0.7, -0.4, 2.0), (0.1, 1.5, -0.3)])
def test_quaternion_matches_the_frames_module(angles: tuple[float, float, float]) -> None:
    r = quat_to_rotation(quat_from_euler(*angles))
    assert r == pytest.approx(rotation_body_to_launch(*angles), abs=1e-14)
    assert euler_from_rotation(r) == pytest.approx(angles, abs=1e-12)


def test_ballistic_flight_is_a_parabola() -> None:
    """No cavitator force and no contact: the weight alone. Launched 0.3 rad nose up, the
    attitude stays put and the path is x = V cos(t) t, y = V sin(t) t - g t^2 / 2."""
    theta, v0, g = 0.3, 70.0, 9.81
    p = VehicleParams(cx0=0.0, initial_attitude=(0.0, theta, 0.0), initial_position=(1.0, 2.0,
                                                                                     3.0))
    m = _run(p, 1.0)
    want = np.array([1.0 + v0 * math.cos(theta), 2.0 + v0 * math.sin(theta) - g / 2, 3.0])
    assert m.time == pytest.approx(1.0, rel=1e-15)
    assert m.position == pytest.approx(want, rel=1e-9)
    assert m.velocity_launch == pytest.approx(
        [v0 * math.cos(theta), v0 * math.sin(theta) - g, 0.0], rel=1e-9, abs=1e-9)
    assert m.attitude == pytest.approx([0.0, theta, 0.0], abs=1e-12)
    assert m.omega == pytest.approx([0.0, 0.0, 0.0], abs=1e-15)
    assert m.depth == pytest.approx(-want[1], rel=1e-9)


def test_force_free_flight_is_straight() -> None:
    """Tumbling without loads: the centre of mass keeps its launch-frame velocity."""
    p = VehicleParams(cx0=0.0, gravity=0.0, initial_omega=(1.0, 0.5, -0.3),
                      initial_velocity=(70.0, 2.0, -1.0), initial_attitude=(0.2, 0.1, -0.4))
    v_l = rotation_body_to_launch(0.2, 0.1, -0.4) @ np.array([70.0, 2.0, -1.0])
    m = _run(p, 1.0)
    assert m.position == pytest.approx(v_l * 1.0, rel=1e-9)
    assert m.velocity_launch == pytest.approx(v_l, rel=1e-9)


def test_torque_free_body_conserves_momentum_and_energy() -> None:
    """Asymmetric body spinning near its unstable middle axis (a strong test of w x J w):
    over 1 s at dt = 1e-4 RK4 keeps the launch-frame angular momentum and the kinetic
    energy to 1e-10 (local error ~ (w dt)^5)."""
    j = np.array([1.0, 2.0, 3.0])
    w0 = np.array([0.2, 3.0, 0.3])
    p = VehicleParams(cx0=0.0, gravity=0.0, inertia=tuple(j), initial_omega=tuple(w0))
    r0 = rotation_body_to_launch(*p.initial_attitude)
    h0 = r0 @ (j * w0)
    e0 = 0.5 * float(w0 @ (j * w0))
    m = _run(p, 1.0)
    w = m.omega
    assert m.rotation @ (j * w) == pytest.approx(h0, rel=1e-10, abs=1e-10)
    assert 0.5 * float(w @ (j * w)) == pytest.approx(e0, rel=1e-10)
    assert not np.allclose(w, w0, atol=0.05)  # it did tumble
    assert float(np.linalg.norm(m.quaternion)) == pytest.approx(1.0, abs=1e-15)


def test_attitude_through_vertical() -> None:
    """A steady pitch rate of 1 rad/s carries the nose through theta = 90 deg; the
    quaternion does not notice, the body axis follows (cos t, sin t, 0)."""
    p = VehicleParams(cx0=0.0, gravity=0.0, initial_omega=(0.0, 0.0, 1.0))
    m = VehicleModel(p)
    m.initialize()
    inputs = VehicleInputs.no_contact(p)
    m.advance(1.0, inputs)
    assert m.attitude == pytest.approx([0.0, 1.0, 0.0], abs=1e-10)
    m.advance(1.0, inputs)
    t = 2.0
    assert m.rotation[:, 0] == pytest.approx([math.cos(t), math.sin(t), 0.0], abs=1e-10)
    # past vertical, the y-z-x angles flip to (pi, pi - t, pi): the same attitude
    phi, theta, psi = m.attitude
    assert theta == pytest.approx(math.pi - t, abs=1e-10)
    assert abs(phi) == pytest.approx(math.pi, abs=1e-10)
    assert abs(psi) == pytest.approx(math.pi, abs=1e-10)


def test_rk4_is_fourth_order() -> None:
    """Halving dt divides the error of the reference RK4 by ~16 on a tumbling body."""
    j = np.array([1.0, 2.0, 3.0])

    def loads(y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros(3), np.array([0.0, 0.0, 0.5])

    def f(y: np.ndarray) -> np.ndarray:
        return state_derivative(y, 1.0, j, loads)

    y0 = np.concatenate([np.zeros(3), [1.0, 0.0, 0.0], quat_from_euler(0, 0, 0),
                         [0.5, 2.0, 0.4]])

    def run(h: float, n: int) -> np.ndarray:
        y = y0.copy()
        for _ in range(n):
            y = rk4_step(f, y, h)
        return y

    ref = run(0.0025, 400)
    e1 = np.abs(run(0.02, 50) - ref).max()
    e2 = np.abs(run(0.01, 100) - ref).max()
    assert 12.0 < e1 / e2 < 20.0


def test_model_kernel_matches_reference_derivative() -> None:
    """The model's derivative equals rigid_body.state_derivative with the loads of
    forces.py (no planing, so no added mass)."""
    p = VehicleParams(initial_velocity=(69.0, 1.2, -0.8), initial_omega=(0.4, -0.6, 1.1),
                      initial_attitude=(0.3, 0.2, -0.5), thrust_mode="input")
    m = VehicleModel(p)
    inputs = VehicleInputs.no_contact(p, delta_h=0.05, delta_v=-0.03, sigma=0.04)
    inputs.thrust = 500.0
    m.initialize(inputs)
    y = np.concatenate([m.position, m.velocity_body, m.quaternion, m.omega])
    f_total, m_total = m.total_force, m.total_moment
    ref = state_derivative(y, p.mass, np.asarray(p.inertia), lambda _: (f_total, m_total))
    got = m.state_derivative()
    assert got == pytest.approx(ref, rel=1e-12, abs=1e-12)
    assert ref[6:10] == pytest.approx(quat_rate(y[6:10], y[10:13]), rel=1e-15)


def test_inverse4() -> None:
    rng = np.random.default_rng(0)
    a = rng.normal(size=(4, 4))
    spd = a @ a.T + 4 * np.eye(4)
    got = np.array(inverse4(spd.tolist()))
    assert got == pytest.approx(np.linalg.inv(spd), rel=1e-12, abs=1e-14)
