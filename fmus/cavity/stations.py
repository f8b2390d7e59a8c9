"""Cavity geometry at the body's stations, for the vehicle's planing-force model.

A station k sits s_k aft of the cavitator on the body axis: launch position
cavitator_position + R_LB @ [-s_k, 0, 0]. It is located among the slices by its launch x
coordinate, which assumes the cavitator path is monotone in x (forward flight; the model
rejects vx <= 0) and that each slice's section is the plane x = const (small path angle).
Slice quantities are linearly interpolated in x between the two bracketing slices
(searchsorted plus linear weights); spatial slopes are chord slopes interpolated between
chord midpoints, which keeps them second-order accurate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..common.errors import ModelValidityError
from ..common.frames import rotation_body_to_launch
from . import store as st
from .params import CavityParams


@dataclass
class StationGeometry:
    """Arrays of shape (K,), one entry per station (CavityParams.station_s).

    radius: cavity radius at the station, m (0 behind the closure).
    radius_rate: d(radius)/dt following the station as it moves with the cavitator
        velocity: dR/dt of the slices there + v_x dR/dx, m/s.
    offset_y, offset_z: cavity centre minus the body-axis point at the station, body-frame
        y/z components, m.
    axis_velocity_y, axis_velocity_z: velocity of the cavity-centre-line point at the
        station, the launch vector [v_x, dc_y/dt + v_x dc_y/dx, dc_z/dt + v_x dc_z/dx]
        rotated into the body frame, y/z components, m/s (dc/dt is the slices' drift rate).
        Subtract it from the station's own body-frame velocity to get the relative velocity.
    inside: the station lies within the cavity length (between closure and cavitator).
    """

    radius: np.ndarray
    radius_rate: np.ndarray
    offset_y: np.ndarray
    offset_z: np.ndarray
    axis_velocity_y: np.ndarray
    axis_velocity_z: np.ndarray
    inside: np.ndarray


_FIELDS = ("radius", "radius_rate", "offset_y", "offset_z", "axis_velocity_y",
           "axis_velocity_z")


def empty_geometry(k: int) -> StationGeometry:
    z = np.zeros(k)
    return StationGeometry(z, z.copy(), z.copy(), z.copy(), z.copy(), z.copy(),
                           np.zeros(k, dtype=bool))


def station_geometry(store: st.SliceStore, params: CavityParams, u: tuple[float, ...],
                     x_closure: float) -> StationGeometry:
    """Geometry at the stations for the slices in `store` and the pose in `u` (the checked
    inputs from inputs.unpack); x_closure is the launch x of the closure point.

    Only the slices spanned by the stations enter, so the cost hardly grows with the
    cavity's slice count.
    """
    s_k = params.station_array
    n_k = s_k.size
    lo, hi = store.lo, store.hi
    n = hi - lo
    if n < 2:
        return empty_geometry(n_k)
    rlb = rotation_body_to_launch(u[6], u[7], u[8])
    x_cav, vx = u[0], u[3]
    xk = x_cav - s_k * rlb[0, 0]
    yk = u[1] - s_k * rlb[1, 0]
    zk = u[2] - s_k * rlb[2, 0]
    dt = params.dt
    xs = store.birth[st.X, lo:hi][::-1]  # oldest first: ascending x
    if (xs[1:] < xs[:-1]).any():
        raise ModelValidityError(
            "slice positions are not ordered in launch x (the station lookup needs a "
            "cavitator path monotone in x: forward flight and cavitator positions that follow "
            "the velocity)"
        )
    # Work on the slices around the stations only (plus two on each side for the slopes).
    j0 = max(int(np.searchsorted(xs, xk.min())) - 2, 0)
    j1 = min(int(np.searchsorted(xs, xk.max())) + 2, n)
    if j1 - j0 < 2:
        j0, j1 = (0, 2) if j0 == 0 else (j1 - 2, j1)
    xs = xs[j0:j1]
    sub = slice(hi - j1, hi - j0)  # the same slices in store order (youngest first)
    b = store.birth[:, sub][:, ::-1]
    z = store.state[:, sub][:, ::-1]
    rs = np.sqrt(np.maximum(z[st.S], 0.0) * (1.0 / math.pi))
    # dR/dt = dS/dt / (2 pi R), with R >= Rn so a closing slice's rate stays bounded.
    rdot = z[st.D] / (np.maximum(rs, params.cavitator_radius) * (2.0 * math.pi * dt))
    cy = b[st.Y] + z[st.HY]
    cz = b[st.Z] + z[st.HZ]
    dx = xs[1:] - xs[:-1]
    xm = 0.5 * (xs[1:] + xs[:-1])
    dx[dx == 0.0] = np.inf  # slices born at one point (a held position): no slope there

    # np.interp per row is cheaper here than gathering all rows with fancy indexing.
    def at(row: np.ndarray) -> np.ndarray:
        return np.interp(xk, xs, row)

    def slope(row: np.ndarray) -> np.ndarray:
        # Chord slopes are second-order accurate at the chord midpoints; interpolating
        # those keeps the spatial derivative second order at the station.
        return np.interp(xk, xm, (row[1:] - row[:-1]) / dx)

    radius = at(rs)
    radius_rate = at(rdot) + vx * slope(rs)
    oy, oz = at(cy) - yk, at(cz) - zk
    wy = at(z[st.UYD]) * (2.0 / dt) + vx * slope(cy)
    wz = at(z[st.UZD]) * (2.0 / dt) + vx * slope(cz)
    inside = (xk >= x_closure) & (xk <= x_cav)
    # Launch to body is R_LB^T: body components are dot products with R_LB's columns; the
    # launch offset has no x part, the axis point's velocity has x part v_x.
    geo = StationGeometry(
        radius=radius,
        radius_rate=radius_rate,
        offset_y=rlb[1, 1] * oy + rlb[2, 1] * oz,
        offset_z=rlb[1, 2] * oy + rlb[2, 2] * oz,
        axis_velocity_y=rlb[0, 1] * vx + rlb[1, 1] * wy + rlb[2, 1] * wz,
        axis_velocity_z=rlb[0, 2] * vx + rlb[1, 2] * wy + rlb[2, 2] * wz,
        inside=inside,
    )
    if not inside.all():
        outside = ~inside
        for name in _FIELDS:
            getattr(geo, name)[outside] = 0.0
    return geo
