"""Attitude as a unit quaternion, with the project's y-z-x Euler angles as its outputs
(docs/physics.md §8, §11).

The quaternion q = (q0, q1, q2, q3), scalar first, rotates body vectors into the launch
frame: v_launch = R(q) v_body, R(q) = R_LB of fmus/common/frames.py. Integrating q instead
of (phi, theta, psi) keeps the attitude regular at theta = +-90 deg, where the y-z-x Euler
rates are singular; only the Euler outputs degenerate there (phi and psi are then not
separately defined).
"""

from __future__ import annotations

import math

import numpy as np


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return np.array([
        a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
        a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
        a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
        a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
    ])


def quat_from_euler(phi: float, theta: float, psi: float) -> np.ndarray:
    """Quaternion of R_LB = Ry(psi) Rz(theta) Rx(phi)."""
    qy = np.array([math.cos(psi / 2), 0.0, math.sin(psi / 2), 0.0])
    qz = np.array([math.cos(theta / 2), 0.0, 0.0, math.sin(theta / 2)])
    qx = np.array([math.cos(phi / 2), math.sin(phi / 2), 0.0, 0.0])
    q = quat_multiply(quat_multiply(qy, qz), qx)
    if q[0] < 0.0:  # same rotation; a positive scalar part keeps the state canonical
        q = -q
    return q


def quat_to_rotation(q: np.ndarray) -> np.ndarray:
    """R_LB (3, 3) of a unit quaternion."""
    q0, q1, q2, q3 = (float(v) for v in q)
    return np.array([
        [q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2)],
        [2 * (q1 * q2 + q0 * q3), q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3, 2 * (q2 * q3 - q0 * q1)],
        [2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3],
    ])


def euler_from_rotation(r: np.ndarray) -> tuple[float, float, float]:
    """(phi, theta, psi) of R_LB = Ry(psi) Rz(theta) Rx(phi), theta in [-pi/2, pi/2].

    From R[1, 0] = sin(theta), R[1, 1] = cos(theta) cos(phi), R[1, 2] = -cos(theta) sin(phi),
    R[0, 0] = cos(psi) cos(theta), R[2, 0] = -sin(psi) cos(theta).
    """
    st = min(1.0, max(-1.0, float(r[1, 0])))
    theta = math.asin(st)
    phi = math.atan2(-float(r[1, 2]), float(r[1, 1]))
    psi = math.atan2(-float(r[2, 0]), float(r[0, 0]))
    return phi, theta, psi


def quat_rate(q: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """dq/dt = q (x) (0, omega) / 2 for body angular velocity omega."""
    return 0.5 * quat_multiply(q, np.array([0.0, omega[0], omega[1], omega[2]]))
