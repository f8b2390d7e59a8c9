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


GEOMETRY_FIELDS = ("radius", "radius_rate", "offset_y", "offset_z", "axis_velocity_y",
                   "axis_velocity_z")
"""StationGeometry's array fields but `inside`, in order: the rows of station_geometry_into."""


def empty_geometry(k: int) -> StationGeometry:
    z = np.zeros(k)
    return StationGeometry(z, z.copy(), z.copy(), z.copy(), z.copy(), z.copy(),
                           np.zeros(k, dtype=bool))


def station_geometry(store: st.SliceStore, params: CavityParams, u: tuple[float, ...],
                     x_closure: float) -> StationGeometry:
    """Geometry at the stations for the slices in `store` and the pose in `u` (the checked
    inputs from inputs.unpack); x_closure is the launch x of the closure point."""
    out = np.empty((len(GEOMETRY_FIELDS), params.station_array.size))
    inside = station_geometry_into(store, params, u, x_closure, out)
    radius, radius_rate, offset_y, offset_z, axis_velocity_y, axis_velocity_z = out
    return StationGeometry(radius, radius_rate, offset_y, offset_z, axis_velocity_y,
                           axis_velocity_z, inside=inside)


def station_geometry_into(store: st.SliceStore, params: CavityParams, u: tuple[float, ...],
                          x_closure: float, out: np.ndarray) -> np.ndarray:
    """station_geometry written into the rows of `out` (6, K), in the order of
    StationGeometry's fields (zero behind the closure); returns `inside`. The numpy
    reference of csrc/cavity.c's station_geometry (docs/cavity.md "Station geometry")."""
    s_k = params.station_array
    lo, hi = store.lo, store.hi
    if hi - lo < 2:
        out[:] = 0.0
        return np.zeros(s_k.size, dtype=bool)
    x_cav, vx, dt = u[0], u[3], params.dt
    r = rotation_body_to_launch(u[6], u[7], u[8])
    # station k at cavitator_position + R_LB [-s_k, 0, 0]
    pos = np.asarray(u[0:3])[:, None] - s_k * r[:, 0:1]
    xk = pos[0]
    _check_order(store, lo, hi)
    # Only the slices around the stations enter (two more on each side than the
    # interpolation needs), so the cost hardly grows with the cavity's length.
    x_oldest_first = store.birth[st.X, lo:hi][::-1]
    n = hi - lo
    j0 = max(int(x_oldest_first.searchsorted(xk.min())) - 2, 0)
    j1 = min(int(x_oldest_first.searchsorted(xk.max())) + 2, n)
    if j1 - j0 < 2:
        j0, j1 = (0, 2) if j0 == 0 else (j1 - 2, j1)
    window = slice(hi - j1, hi - j0)
    # per slice, oldest first (ascending x): radius, centre y and z (the rows with a
    # spatial slope), radius rate, the drift's half-step increments
    b = store.birth[:, window][:, ::-1]
    z = store.state[:, window][:, ::-1]
    xs = b[st.X]
    radius = np.sqrt(np.maximum(z[st.S], 0.0) / math.pi)
    centre = b[st.Y:st.Z + 1] + z[st.HY:st.HZ + 1]
    # dR/dt = dS/dt / (2 pi R), with R >= Rn so that a closing slice's rate stays bounded
    radius_rate = z[st.D] / (np.maximum(radius, params.cavitator_radius) * 2.0 * math.pi * dt)
    rows = np.vstack((radius, centre, radius_rate, z[st.UYD:st.UZD + 1]))
    at = np.array([np.interp(xk, xs, row) for row in rows])
    # Chord slopes are second-order accurate at the chord midpoints; interpolating those
    # keeps the spatial derivative second order at the station.
    dx = np.diff(xs)
    dx[dx == 0.0] = np.inf  # slices born at one point (a held position): no slope there
    chords = np.diff(rows[0:3], axis=1) / dx
    x_mid = 0.5 * (xs[1:] + xs[:-1])
    slope_dt = np.array([np.interp(xk, x_mid, row) for row in chords]) * vx  # v_x d/dx
    out[0] = at[0]
    out[1] = at[3] + slope_dt[0]
    # launch vectors into the body frame (R_LB^T): the offset [0, dy, dz] of the cavity
    # centre, the centre line's velocity [v_x, dh/dt + v_x dc/dx] (h advances by 2 u dt/2)
    offset = at[1:3] - pos[1:3]
    axis_velocity = at[4:6] * (2.0 / dt) + slope_dt[1:3]
    out[2:4] = r[1:3, 1:3].T @ offset
    out[4:6] = r[0, 1:3, None] * vx + r[1:3, 1:3].T @ axis_velocity
    inside = (xk >= x_closure) & (xk <= x_cav)
    out[:, ~inside] = 0.0
    return inside


def _check_order(store: st.SliceStore, lo: int, hi: int) -> None:
    """Raise unless the live slices' launch x never increases from the youngest (store
    order): what the station lookup needs."""
    x = store.birth[st.X, lo:hi]
    if (x[:-1] < x[1:]).any():
        raise ModelValidityError(
            "slice positions are not ordered in launch x (the station lookup needs a "
            "cavitator path monotone in x: forward flight and cavitator positions that follow "
            "the velocity)"
        )
