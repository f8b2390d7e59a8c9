"""Gravity (paper Eqs. 5-6) and the cavitator force (Eqs. 7-10), in the body frame
(docs/physics.md §6).

Body frame: origin at the centre of mass, x forward along the axis, y up, z starboard
(docs/conventions.md). Points on the axis are given by their body x coordinate,
x = cg_s - s (positive ahead of the centre of mass).

These are the reference forms model.py calls in every RK4 stage; csrc/dynamics.c repeats
them for the compiled step (tests/fmus/vehicle/test_kernel.py holds the two together).
"""

from __future__ import annotations

import math

import numpy as np


def gravity_body(mass: float, gravity: float, r_lb: np.ndarray) -> np.ndarray:
    """Weight in the body frame, R_LB^T [0, -m g, 0] (Eq. 5).

    With R_LB = Ry(psi) Rz(theta) Rx(phi) this is m g [-sin(theta), -cos(theta) cos(phi),
    cos(theta) sin(phi)]: the paper's G [sin, cos cos, cos sin] with the signs of our frames.
    """
    return -mass * gravity * np.asarray(r_lb)[1, :]


def gravity_body_euler(mass: float, gravity: float, phi: float, theta: float) -> np.ndarray:
    """Eq. 5 written with the angles (yaw does not enter)."""
    mg = mass * gravity
    return mg * np.array([-math.sin(theta), -math.cos(theta) * math.cos(phi),
                          math.cos(theta) * math.sin(phi)])


def gravity_moment(r_gf: np.ndarray, weight_body: np.ndarray) -> np.ndarray:
    """Moment of the weight about a body point f, r_gf x G (Eq. 6); r_gf runs from f to the
    centre of mass g. Zero about the centre of mass itself, which is our reference point."""
    return np.cross(np.asarray(r_gf, dtype=float), np.asarray(weight_body, dtype=float))


def cavitator_normal(delta_h: float, delta_v: float) -> np.ndarray:
    """Unit normal of the disk, n_c = [cos dh cos dv, -sin dh, cos dh sin dv] (Eq. 8 with the
    sign of docs/conventions.md: delta_h > 0 gives a nose-up force)."""
    ch = math.cos(delta_h)
    return np.array([ch * math.cos(delta_v), -math.sin(delta_h), ch * math.sin(delta_v)])


def point_velocity(v_body: np.ndarray, omega: np.ndarray, x: float) -> np.ndarray:
    """Velocity of the axis point at body x: v + omega x [x, 0, 0] (Eq. 7)."""
    v = np.asarray(v_body, dtype=float)
    w = np.asarray(omega, dtype=float)
    return np.array([v[0], v[1] + w[2] * x, v[2] - w[1] * x])


def cavitator_drag_coefficient(cx0: float, sigma: float) -> float:
    """Disk drag coefficient Cx = Cx0 (1 + sigma)."""
    return cx0 * (1.0 + sigma)


def cavitator_force(v_c: np.ndarray, n_c: np.ndarray, cx: float, rho: float,
                    area: float) -> np.ndarray:
    """Force on the disk, -Cx (rho/2) v_n |v_c| S_n n_c with v_n = v_c . n_c (Eqs. 9-10).

    The disk meets the flow face on when v_c is along n_c, so v_n > 0 in forward flight
    and the force is a drag along -n_c; tilting n_c tilts the force with it, which is what
    makes the disk a rudder.
    """
    v_c = np.asarray(v_c, dtype=float)
    v_n = float(v_c @ n_c)
    return -cx * 0.5 * rho * v_n * float(np.linalg.norm(v_c)) * area * np.asarray(n_c)


def axis_point_moment(x: float, force: np.ndarray) -> np.ndarray:
    """Moment about the centre of mass of a force applied on the axis at body x:
    [x, 0, 0] x F = [0, -x F_z, x F_y] (Eq. 11)."""
    f = np.asarray(force, dtype=float)
    return np.array([0.0, -x * f[2], x * f[1]])
