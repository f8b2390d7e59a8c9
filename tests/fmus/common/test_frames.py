"""Body/launch rotation: composition order, orthonormality, sign conventions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmus.common.frames import rotation_body_to_launch, rotation_launch_to_body


def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


ANGLES = [(0.0, 0.0, 0.0), (0.3, -0.2, 0.1), (-1.1, 0.7, 2.5), (0.05, 0.4, -0.9)]


@pytest.mark.parametrize("phi,theta,psi", ANGLES)
def test_is_yaw_then_pitch_then_roll(phi: float, theta: float, psi: float) -> None:
    expected = _ry(psi) @ _rz(theta) @ _rx(phi)
    np.testing.assert_allclose(rotation_body_to_launch(phi, theta, psi), expected, atol=1e-15)


@pytest.mark.parametrize("phi,theta,psi", ANGLES)
def test_orthonormal_and_inverse(phi: float, theta: float, psi: float) -> None:
    r = rotation_body_to_launch(phi, theta, psi)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-14)
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-14)
    np.testing.assert_allclose(rotation_launch_to_body(phi, theta, psi), r.T, atol=0)


def test_pitch_up_lifts_nose() -> None:
    nose = rotation_body_to_launch(0.0, 0.1, 0.0) @ np.array([1.0, 0.0, 0.0])
    assert nose[1] == pytest.approx(math.sin(0.1))
    assert nose[0] == pytest.approx(math.cos(0.1))


def test_gravity_in_body_frame_matches_paper_eq5() -> None:
    # Paper Eq. 5 (signs restored): G_B = G [-sin theta, -cos theta cos phi, cos theta sin phi]
    phi, theta, psi = 0.3, 0.2, -0.4
    g_body = rotation_launch_to_body(phi, theta, psi) @ np.array([0.0, -1.0, 0.0])
    expected = [
        -math.sin(theta),
        -math.cos(theta) * math.cos(phi),
        math.cos(theta) * math.sin(phi),
    ]
    np.testing.assert_allclose(g_body, expected, atol=1e-15)
