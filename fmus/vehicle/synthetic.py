"""Station geometry of a straight, cylindrical cavity: a stand-in for the cavity model in
tests and benchmarks.

The cavity centre line is the launch-frame line p0 + lambda d (d a unit vector), moving
rigidly with velocity u_c; its radius is R(t) = radius now, changing at radius_rate. The
quantities follow the cavity model's contract (fmus/cavity/stations.py): at station k the
cavity-centre point is where the line crosses the station's cross-section plane (normal to
the body axis); offsets and velocities are body-frame y/z components, and the rates follow
the station as the body moves.
"""

from __future__ import annotations

import numpy as np

from .params import VehicleInputs, VehicleParams


def straight_cavity_inputs(params: VehicleParams, position: np.ndarray, r_lb: np.ndarray,
                           v_body: np.ndarray, omega: np.ndarray, radius: float,
                           p0: np.ndarray, d: np.ndarray, u_c: np.ndarray | None = None,
                           radius_rate: float = 0.0, delta_h: float = 0.0,
                           delta_v: float = 0.0, sigma: float = 0.0) -> VehicleInputs:
    """VehicleInputs for the body pose (position of the centre of mass, R_LB, body velocity
    and angular velocity) inside the cavity described above."""
    s = np.asarray(params.station_s, dtype=float)
    x = params.cg_s - s
    r = np.asarray(r_lb, dtype=float)
    v = np.asarray(v_body, dtype=float)
    w = np.asarray(omega, dtype=float)
    d = np.asarray(d, dtype=float) / np.linalg.norm(d)
    p0 = np.asarray(p0, dtype=float)
    u_c = np.zeros(3) if u_c is None else np.asarray(u_c, dtype=float)
    e = r[:, 0]
    e_dot = r @ np.array([0.0, w[2], -w[1]])  # d/dt of the body x axis, R (w x e_x)
    b = np.asarray(position, dtype=float)[None, :] + x[:, None] * e[None, :]
    v_sec = np.stack([np.full_like(x, v[0]), v[1] + x * w[2], v[2] - x * w[1]], axis=1)
    b_dot = v_sec @ r.T
    de = float(d @ e)
    num = (b - p0) @ e
    lam = num / de
    c = p0[None, :] + lam[:, None] * d[None, :]
    num_dot = (b_dot - u_c) @ e + (b - p0) @ e_dot
    lam_dot = (num_dot * de - num * float(d @ e_dot)) / de**2
    c_dot = u_c[None, :] + lam_dot[:, None] * d[None, :]
    off = (c - b) @ r
    vel = c_dot @ r
    k = s.size
    return VehicleInputs(delta_h, delta_v, sigma, np.full(k, float(radius)),
                         np.full(k, float(radius_rate)), off[:, 1].copy(), off[:, 2].copy(),
                         vel[:, 1].copy(), vel[:, 2].copy())
