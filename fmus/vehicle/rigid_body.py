"""6-DOF rigid-body equations (paper Eqs. 16-17) about the centre of mass, and RK4
(docs/physics.md §8).

The paper writes the momentum equations about the geometric centre f with the offset r_gf
to the centre of mass g (K = J_f w + r_gf x m v_f). Taking the reference point at g makes
r_gf = 0 and leaves the Newton-Euler form, in body components,

    m (dv/dt + w x v) = F,        J dw/dt + w x (J w) = M,

with J principal about g. The two forms describe the same motion (J_f = J_g + parallel-axis
terms); ours needs no off-diagonal terms. Added mass from the planing sections joins the
left-hand side (see planing.py), so the solve for the accelerations uses
diag(m, m, m, Jx, Jy, Jz) + M_added, where M_added lives on (vy, vz, wy, wz).

State y (13): position (launch, 3), body velocity of g (3), quaternion R_LB (4), body
angular velocity (3). Kinematics: dp/dt = R(q) v, dq/dt = q (x) (0, w) / 2.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from .attitude import quat_rate, quat_to_rotation

N_STATE = 13
POS, VEL, QUAT, OMEGA = slice(0, 3), slice(3, 6), slice(6, 10), slice(10, 13)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of two 3-vectors (np.cross costs tens of microseconds on them)."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def newton_euler_rhs(mass: float, inertia: np.ndarray, v: np.ndarray, omega: np.ndarray,
                     force: np.ndarray, moment: np.ndarray) -> np.ndarray:
    """Right-hand side [F - m w x v, M - w x J w] (6,) of the equations above."""
    jw = inertia * omega
    return np.concatenate([force - mass * cross(omega, v), moment - cross(omega, jw)])


def mass_matrix(mass: float, inertia: np.ndarray,
                mass4: np.ndarray | None = None) -> np.ndarray:
    """diag(m, m, m, Jx, Jy, Jz) plus the 4x4 added mass on (vy, vz, wy, wz), (6, 6)."""
    m6 = np.diag([mass, mass, mass, *inertia])
    if mass4 is not None:
        idx = np.array([1, 2, 4, 5])
        m6[np.ix_(idx, idx)] += np.asarray(mass4)
    return m6


def solve_accelerations(mass: float, inertia: np.ndarray, rhs: np.ndarray,
                        mass4: np.ndarray | None = None) -> np.ndarray:
    """[dv/dt, dw/dt] (6,) from the rigid mass matrix plus the 4x4 added mass on
    (vy, vz, wy, wz)."""
    return np.linalg.solve(mass_matrix(mass, inertia, mass4), rhs)


def state_derivative(y: np.ndarray, mass: float, inertia: np.ndarray,
                     loads: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """dy/dt for loads(y) -> (F, M) in the body frame (reference form, no added mass)."""
    v, q, w = y[VEL], y[QUAT], y[OMEGA]
    f, m = loads(y)
    acc = solve_accelerations(mass, inertia, newton_euler_rhs(mass, inertia, v, w, f, m))
    out = np.empty(N_STATE)
    out[POS] = quat_to_rotation(q) @ v
    out[VEL] = acc[:3]
    out[QUAT] = quat_rate(q, w)
    out[OMEGA] = acc[3:]
    return out


def rk4_step(f: Callable[[np.ndarray], np.ndarray], y: np.ndarray, h: float) -> np.ndarray:
    """One classical RK4 step (the model's integrator; docs/physics.md §8)."""
    k1 = f(y)
    k2 = f(y + 0.5 * h * k1)
    k3 = f(y + 0.5 * h * k2)
    k4 = f(y + h * k3)
    return y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def normalized_quaternion(y: np.ndarray) -> np.ndarray:
    """y with its quaternion scaled back to unit norm (RK4 does not conserve it), or
    ValueError when the state is not finite (the step blew up)."""
    norm = float(np.sqrt(y[QUAT] @ y[QUAT]))
    if not (np.isfinite(y).all() and norm > 0.0):
        raise ValueError("non-finite state")
    out = y.copy()
    out[QUAT] /= norm
    return out


def inverse4(m: Sequence[Sequence[float]]) -> tuple[tuple[float, ...], ...]:
    """Inverse of a symmetric positive definite 4x4 matrix by 2x2 blocks (Schur
    complement), on Python floats: cheaper than numpy's solver at this size."""
    a00, a01, b00, b01 = m[0]
    _, a11, b10, b11 = m[1]
    _, _, d00, d01 = m[2]
    d11 = m[3][3]
    det_a = a00 * a11 - a01 * a01
    ia00, ia01, ia11 = a11 / det_a, -a01 / det_a, a00 / det_a
    # X = A^-1 B
    x00 = ia00 * b00 + ia01 * b10
    x01 = ia00 * b01 + ia01 * b11
    x10 = ia01 * b00 + ia11 * b10
    x11 = ia01 * b01 + ia11 * b11
    # S = D - B^T A^-1 B
    s00 = d00 - (b00 * x00 + b10 * x10)
    s01 = d01 - (b00 * x01 + b10 * x11)
    s11 = d11 - (b01 * x01 + b11 * x11)
    det_s = s00 * s11 - s01 * s01
    is00, is01, is11 = s11 / det_s, -s01 / det_s, s00 / det_s
    # top-right block -X S^-1, top-left A^-1 + X S^-1 X^T
    t00 = -(x00 * is00 + x01 * is01)
    t01 = -(x00 * is01 + x01 * is11)
    t10 = -(x10 * is00 + x11 * is01)
    t11 = -(x10 * is01 + x11 * is11)
    p00 = ia00 - (t00 * x00 + t01 * x01)
    p01 = ia01 - (t00 * x10 + t01 * x11)
    p11 = ia11 - (t10 * x10 + t11 * x11)
    return ((p00, p01, t00, t01),
            (p01, p11, t10, t11),
            (t00, t10, is00, is01),
            (t01, t11, is01, is11))
